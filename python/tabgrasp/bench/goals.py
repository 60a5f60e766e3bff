"""Gripper goals from the detected pull tab (``tabgrasp bench planning --goals detected``).

In ground-truth mode the planners get ``p_p`` and ``p_f`` from the simulator's key points.
In detected mode the robot looks at the target port first, as the pull tab benchmark does
(:mod:`tabgrasp.bench.pulltabs`: the gantry in front of the port's hinge, a stereo pair,
:func:`tabgrasp.perception.detect_pulltab`), and the planners get

* ``p_p = k5 - (0, 0, pregrasp_drop)`` and ``p_f`` from the detected k1, k2 (the rule of
  ``Scene``), the crop centred on that ``p_p``;
* the detected k5 for the paper's choice of the target cable.

``--goals detected-two-poses`` adds a second stereo pair 2 cm above the first rig pose (5 cm
above the nominal tip) to every detection, ``--goals detected-second-look`` only when the
first detection is unsure (:func:`tabgrasp.bench.pulltabs.look_and_detect`).

The success check still reads the truth: the tip must end within 1 mm of the *true* ``p_p``
with no obstacle cable above the gripper, so a key point error counts against the run. The
start ``p_0`` stays the scene's (a free pose in front of the cables by the scene's rule).
Only scenes with parametric tabs (``SceneConfig(tab_model="parametric")``) look like the
tabs the detector was trained on, so detected goals require them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..data.pulltabs import port_hinge
from ..perception.pulltab import GOAL_KEYPOINTS
from ..sim import random_appearance
from .pulltabs import PullTabBenchConfig, look_and_detect

__all__ = [
    "DetectedGoals",
    "GoalEstimate",
    "SceneWithGoals",
    "detect_goals",
    "goals_from_keypoints",
]

_APPEARANCE_TAG = 0x676F616C  # "goal": its own stream, not the pull tab benchmark's


@dataclass(frozen=True)
class GoalEstimate:
    """What the robot believes about the target tab.

    Attributes
    ----------
    found : bool
        False when the detector found no tab or rejected k1, k2 or k5.
    keypoints : (5, 3) array
        Detected k1..k5 (m, world); NaN when not found.
    pp, pf : (3,) arrays
        The goals computed from them (NaN when not found).
    keypoint_error_m : (5,) array
        Distance of each detected key point to the truth (for the record only).
    seconds : float
        Detection wall time (networks and triangulation, no rendering).
    poses : int
        Rig poses the look took (2 when a second look was taken).
    """

    found: bool
    keypoints: np.ndarray
    pp: np.ndarray
    pf: np.ndarray
    keypoint_error_m: np.ndarray
    seconds: float
    poses: int = 1

    def to_record(self) -> dict:
        """JSON-ready fields for ``scenes.jsonl`` (mm)."""
        error = self.keypoint_error_m * 1e3
        return {
            "goals_found": self.found,
            "keypoint_error_mm": [None if not np.isfinite(e) else float(e) for e in error],
            "goal_detection_s": self.seconds,
            "goal_poses": self.poses,
        }


def goals_from_keypoints(
    keypoints: np.ndarray, pregrasp_drop: float
) -> tuple[np.ndarray, np.ndarray]:
    """``p_p`` and ``p_f`` from k1..k5 by the scene's rule (see :class:`tabgrasp.sim.Scene`).

    Parameters
    ----------
    keypoints : (5, 3) array
    pregrasp_drop : float
        m below k5.

    Returns
    -------
    pp, pf : (3,) arrays
    """
    keypoints = np.asarray(keypoints, dtype=float)
    if keypoints.shape != (5, 3):
        raise ValueError(f"keypoints must be (5, 3), got {keypoints.shape}")
    pp = keypoints[4] - np.array([0.0, 0.0, pregrasp_drop])
    k1, k2 = keypoints[0], keypoints[1]
    pf = np.array([0.5 * (k1[0] + k2[0]), 0.5 * (k1[1] + k2[1]), pp[2]])
    return pp, pf


def detect_goals(scene, models, config: PullTabBenchConfig | None = None) -> GoalEstimate:
    """Look at the scene's target port and turn the detected tab into goals.

    Parameters
    ----------
    scene : Scene
        With parametric tabs.
    models : tuple
        ``(segmenter, keypoint_model)`` from :func:`tabgrasp.perception.load_pulltab_models`.
    config : PullTabBenchConfig, optional
        Rig pose and detection settings (those of the pull tab benchmark).
    """
    if scene.tab_params is None:
        raise ValueError(
            "detected goals need a scene with parametric tabs (tab_model='parametric')"
        )
    config = config or PullTabBenchConfig()
    hinge = port_hinge(scene, scene.target_port)
    appearance = dataclasses.replace(
        random_appearance(
            int(np.random.SeedSequence([_APPEARANCE_TAG, scene.seed]).generate_state(1)[0] >> 1),
            scene.n_cables,
            keep_target_red=False,
        ),
        tab_rgb=np.array([tab.rgb for tab in scene.tab_params]),
    )
    look = look_and_detect(scene, hinge, config, appearance, models)
    detection, seconds = look.detection, look.seconds
    truth = scene.keypoints[scene.target_cable]
    needed = detection.found and bool(detection.ok[GOAL_KEYPOINTS].all())
    if not needed:
        nan = np.full(3, np.nan)
        error = np.full(5, np.nan)
        return GoalEstimate(False, np.full((5, 3), np.nan), nan, nan, error, seconds, look.poses)
    keypoints = np.asarray(detection.keypoints, dtype=float)
    pp, pf = goals_from_keypoints(keypoints, scene.config.pregrasp_drop)
    error = np.linalg.norm(keypoints - truth, axis=1)
    return GoalEstimate(True, keypoints, pp, pf, error, seconds, look.poses)


class SceneWithGoals:
    """A scene seen through detected goals: ``pp``, ``pf``, the target's key points and
    the crop centre are the robot's estimates; everything else, the success check
    included (against the true ``p_p``), is the scene's."""

    def __init__(self, scene, estimate: GoalEstimate) -> None:
        if not estimate.found:
            raise ValueError("SceneWithGoals needs a found GoalEstimate")
        self._scene = scene
        self.pp = estimate.pp
        self.pf = estimate.pf
        keypoints = np.array(scene.keypoints, dtype=float)
        keypoints[scene.target_cable] = estimate.keypoints
        self.keypoints = keypoints
        self.crop_center = estimate.pp + np.asarray(scene.config.crop_center_offset, dtype=float)

    def __getattr__(self, name: str):
        return getattr(self._scene, name)


class DetectedGoals:
    """Goal source of the planning benchmark in detected mode: loads the pull tab models
    once per process (before the process's first render, see
    :func:`tabgrasp.perception.load_pulltab_models`) and detects each scene's target tab."""

    def __init__(self, config: PullTabBenchConfig | None = None) -> None:
        import torch

        from ..perception.pulltab import load_pulltab_models

        self.config = config or PullTabBenchConfig()
        self.models = load_pulltab_models()
        # One thread per benchmark worker: the networks see batches of two crops, and two
        # workers with OpenMP pools each oversubscribe the cores (7 s per tab measured with
        # torch's default threads and 2 workers, against ~50 ms with one).
        torch.set_num_threads(1)

    def __call__(self, scene) -> GoalEstimate:
        return detect_goals(scene, self.models, self.config)
