"""Looking at one port as the robot does: rig poses in front of the nominal tab tip, a stereo
pair from each, each pair detected on its own, the found ones merged.

The robot's cameras are a ``capture`` callable: ``capture(T_world_rig) -> views``, the views
of the rig at that pose (each with ``rgb``, (H, W, 3) uint8, and ``camera``, a
:class:`tabgrasp.Camera`). On a robot it moves the gantry and grabs the pair; in simulation
:meth:`tabgrasp.sim.SimulatedRobot.capture` renders it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ...rig import gantry_pose
from .config import GOAL_KEYPOINTS, DetectionConfig, PullTab
from .detect import detect_pulltab
from .triangulate import merge_detections

__all__ = [
    "MAX_POSES",
    "NOMINAL_TIP",
    "Look",
    "LookConfig",
    "check_offsets",
    "is_unsure",
    "look_and_detect",
    "look_poses",
    "merge_looks",
]

NOMINAL_TIP = np.array([0.0, -0.0375, 0.0])  # hinge -> tip of a mid-length (37.5 mm) tab, m
MAX_POSES = 16  # rig poses of one look: each is a capture and a detection


@dataclass(frozen=True)
class LookConfig:
    """How the robot looks at a port's tab.

    Attributes
    ----------
    distance : float
        Working distance of the rig from the nominal tip, m (default 0.2).
    height : float
        Rig above the nominal tip, m (default 0.03; the rig looks straight in, so from above
        it sees the tab's upper face).
    extra_heights : tuple of float
        More rig poses at the same distance and these heights (m), each pair detected on its
        own and merged with the first: a vertical baseline beside the rig's horizontal one.
    second_look_below : float or None
        Take the ``extra_heights`` poses only when the first pose's detection is unsure
        (:func:`is_unsure`: no tab, or a k1, k2 or k5 confidence below this); None: always.
    detection : DetectionConfig
    """

    distance: float = 0.2
    height: float = 0.03
    extra_heights: tuple[float, ...] = ()
    second_look_below: float | None = None
    detection: DetectionConfig = field(default_factory=DetectionConfig)

    def __post_init__(self) -> None:
        if not 0.1 <= self.distance <= 0.5:
            raise ValueError("LookConfig.distance must be in [0.1, 0.5] m")
        try:
            extra = tuple(float(h) for h in self.extra_heights)
        except (TypeError, ValueError):
            raise ValueError("LookConfig.extra_heights must be numbers (m)") from None
        if not all(np.isfinite(h) and abs(h) <= 0.1 for h in (self.height, *extra)):
            raise ValueError("LookConfig.height and extra_heights must be within 0.1 m")
        if 1 + len(extra) > MAX_POSES:
            raise ValueError(f"LookConfig takes at most {MAX_POSES} poses")
        object.__setattr__(self, "extra_heights", extra)  # frozen: a list given becomes a tuple
        if self.second_look_below is not None and not 0.0 < self.second_look_below <= 1.0:
            raise ValueError("LookConfig.second_look_below must be in (0, 1] or None")
        if self.second_look_below is not None and not extra:
            raise ValueError(
                "LookConfig.second_look_below needs extra_heights: the poses to look from"
            )


@dataclass
class Look:
    """What :func:`look_and_detect` saw: the views used, the detection, the poses taken and
    the wall and process time of the detections (s; capturing excluded)."""

    views: list
    detection: PullTab
    poses: int
    seconds: float
    cpu_seconds: float


def is_unsure(detection: PullTab, below: float) -> bool:
    """No tab found, or the confidence of k1, k2 or k5 (the planner's goals) below ``below``."""
    if isinstance(below, bool) or not isinstance(below, (int, float)) or not 0 < below <= 1:
        raise ValueError(f"below must be a confidence in (0, 1], got {below!r}")
    return not detection.found or float(np.min(detection.confidence[GOAL_KEYPOINTS])) < below


def check_offsets(offsets: Sequence[tuple[float, float]]) -> tuple[tuple[float, float], ...]:
    """Rig pose offsets as a tuple of ``(sideways, height)`` pairs (m).

    Parameters
    ----------
    offsets : sequence of (sideways, height)
        Shifts of the rig from its pose in front of the nominal tip, m.

    Returns
    -------
    tuple of (float, float)

    Raises
    ------
    ValueError
        If there are none, more than :data:`MAX_POSES`, one is not two finite numbers, or
        one is more than 0.1 m from the nominal tip either way.
    """
    try:
        array = np.asarray(offsets, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"rig offsets must be (sideways, height) pairs: {error}") from None
    if array.ndim != 2 or array.shape[1] != 2 or not 1 <= len(array) <= MAX_POSES:
        raise ValueError(
            f"rig offsets must be 1 to {MAX_POSES} (sideways, height) pairs, got shape "
            f"{array.shape}"
        )
    if not np.isfinite(array).all() or np.abs(array).max() > 0.1:
        raise ValueError("rig offsets must be finite and within 0.1 m of the nominal tip")
    return tuple((float(x), float(z)) for x, z in array)


def look_poses(hinge, distance: float, offsets: Sequence[tuple[float, float]]) -> list:
    """The rig poses (4, 4) ``T_world_rig`` in front of a port's nominal tip, shifted by each
    ``(sideways, height)`` offset (m) and looking straight in (:func:`tabgrasp.rig.gantry_pose`)."""
    hinge = np.asarray(hinge, dtype=float)
    return [
        gantry_pose(hinge + NOMINAL_TIP, distance, (float(x), float(z)))
        for x, z in check_offsets(offsets)
    ]


def merge_looks(looks: list, config: DetectionConfig) -> tuple[PullTab, list]:
    """One detection from several looks at a tab, each ``(views, detection)``.

    Returns
    -------
    detection : PullTab
        The found looks triangulated together (:func:`tabgrasp.perception.merge_detections`).
    views : list
        Those of the merged looks, in order (the first look's when none was found).
    """
    detection, used = merge_detections(
        [tab for _, tab in looks],
        [[view.camera for view in views] for views, _ in looks],
        config,
    )
    return detection, [view for i in used or [0] for view in looks[i][0]]


def look_and_detect(
    capture: Callable[[np.ndarray], list],
    hinge,
    config: LookConfig,
    models,
    before_detection: Callable[[list], None] | None = None,
    offsets: Sequence[tuple[float, float]] | None = None,
) -> Look:
    """Look at one port and detect its tab.

    From ``config.height`` first; the pair of each of ``config.extra_heights`` is taken
    always, or, with ``config.second_look_below``, only when that first detection
    :func:`is_unsure`. With ``offsets`` the rig takes exactly those poses instead. Each
    pose's pair is detected on its own and the found ones merged (one robust triangulation of
    all their views).

    Parameters
    ----------
    capture : callable
        ``capture(T_world_rig (4, 4)) -> views`` (see the module docstring).
    hinge : (3,) array
        The port's hinge, m, world (:func:`tabgrasp.switch.port_hinge`).
    config : LookConfig
    models : tuple
        ``(segmenter, keypoint_model)`` (:func:`tabgrasp.perception.load_pulltab_models`).
    before_detection : callable, optional
        Called with the views before each detection (a benchmark's truth-mask hook).
    offsets : sequence of (sideways, height), optional
        Rig poses (m from the nominal tip, at ``config.distance``), every one taken.

    Returns
    -------
    Look
        ``views`` are those of the merged poses; ``poses`` counts every pose taken.
    """
    segmenter, keypoint_model = models
    hinge = np.asarray(hinge, dtype=float)
    spent = np.zeros(2)  # wall, process seconds
    looks: list = []

    def timed(function, *args):
        started = np.array([time.perf_counter(), time.process_time()])
        result = function(*args)
        spent[:] += np.array([time.perf_counter(), time.process_time()]) - started
        return result

    def take(poses) -> None:
        for pose in look_poses(hinge, config.distance, poses):  # each pair detected alone
            views = capture(pose)
            if before_detection is not None:
                before_detection(views)
            images = np.stack([view.rgb for view in views])
            cameras = [view.camera for view in views]
            found = timed(
                detect_pulltab, images, cameras, hinge, segmenter, keypoint_model, config.detection
            )
            looks.append((views, found))

    if offsets is not None:
        take(offsets)
    else:
        take([(0.0, config.height)])
        below = config.second_look_below
        if config.extra_heights and (
            below is None or is_unsure(timed(merge_looks, looks, config.detection)[0], below)
        ):
            take([(0.0, height) for height in config.extra_heights])
    detection, used_views = timed(merge_looks, looks, config.detection)
    return Look(used_views, detection, len(looks), float(spent[0]), float(spent[1]))
