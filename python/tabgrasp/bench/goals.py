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

``--goals detected-final-look`` is the second look when unsure and, once the gripper has
arrived under the tab, one look more (:func:`look_again`): two stereo pairs, the first rig
pose shifted 1 cm to either side (:data:`tabgrasp.bench.planning.FINAL_LOOK_POSES`), merged
with the first look's views. At the edge ports the other ports' cables run across the tab on
their way to their bundle, and the plan has just pushed them down below the gripper, so the
tip is hidden less often then than before the plan; the gripper then moves to the ``p_p`` of
the final estimate (a move over 1 mm planned over the cables:
:data:`tabgrasp.bench.planning.PLANNED_CORRECTION_ABOVE`).

The success check still reads the truth: the tip must end within 1 mm of the *true* ``p_p``
with no obstacle cable above the gripper, so a key point error counts against the run. The
start ``p_0`` stays the scene's (a free pose in front of the cables by the scene's rule).
Only scenes with parametric tabs (``SceneConfig(tab_model="parametric")``) look like the
tabs the detector was trained on, so detected goals require them.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..perception.pulltab import GOAL_KEYPOINTS
from ..sim import random_appearance
from ..switch import port_hinge
from .planning import FINAL_LOOK_POSES
from .pulltabs import (
    Look,
    PullTabBenchConfig,
    check_offsets,
    describe_model,
    look_and_detect,
    merge_looks,
)

__all__ = [
    "FINAL_LOOK_POSES",
    "DetectedGoals",
    "GoalEstimate",
    "SceneWithGoals",
    "detect_goals",
    "goals_from_keypoints",
    "look_again",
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
    look : Look or None
        The look itself (views and detection), which a later look merges with
        (:func:`look_again`); not part of the record.
    """

    found: bool
    keypoints: np.ndarray
    pp: np.ndarray
    pf: np.ndarray
    keypoint_error_m: np.ndarray
    seconds: float
    poses: int = 1
    look: Look | None = field(default=None, repr=False, compare=False)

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


def goal_appearance(scene):
    """The appearance of the loop's looks at a scene's target (its own random stream, the
    tabs' own colours); every look at the scene renders with it."""
    stream = np.random.SeedSequence([_APPEARANCE_TAG, scene.seed]).generate_state(1)[0] >> 1
    return dataclasses.replace(
        random_appearance(int(stream), scene.n_cables, keep_target_red=False),
        tab_rgb=np.array([tab.rgb for tab in scene.tab_params]),
    )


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
    look = look_and_detect(scene, hinge, config, goal_appearance(scene), models)
    return _estimate(scene, look)


def _estimate(scene, look: Look) -> GoalEstimate:
    """The goals of a look's detection (not found unless k1, k2 and k5 were triangulated)."""
    detection, seconds, poses = look.detection, look.seconds, look.poses
    if not (detection.found and bool(detection.ok[GOAL_KEYPOINTS].all())):
        nan = np.full(3, np.nan)
        error = np.full(5, np.nan)
        return GoalEstimate(False, np.full((5, 3), np.nan), nan, nan, error, seconds, poses, look)
    keypoints = np.asarray(detection.keypoints, dtype=float)
    pp, pf = goals_from_keypoints(keypoints, scene.config.pregrasp_drop)
    error = np.linalg.norm(keypoints - scene.keypoints[scene.target_cable], axis=1)
    return GoalEstimate(True, keypoints, pp, pf, error, seconds, poses, look)


def look_again(
    scene,
    models,
    first: GoalEstimate,
    config: PullTabBenchConfig | None = None,
    second_look: bool = True,
    poses: Sequence[tuple[float, float]] | None = None,
) -> tuple[GoalEstimate, bool]:
    """Look at the target once more in the scene's current state and merge with ``first``.

    Meant for the moment the gripper has arrived under the tab: the cables it pushed down
    no longer hide the tip as often. The rig renders the gripper too and takes ``poses``
    (the loop's :data:`FINAL_LOOK_POSES`: its first pose shifted 1 cm to either side), each
    pair detected on its own. Without ``poses`` it takes its first pose
    (``config.height``) and, when that pair is unsure (``config.second_look_below``), the
    higher poses, as in the first look (the rule of the runs before 2026-12-18's sixth
    session). The final detection is merged with the first estimate's views
    (:func:`tabgrasp.bench.pulltabs.merge_looks`). If the merge loses k1, k2 or k5, the
    first estimate stands.

    Parameters
    ----------
    scene : Scene
        In the state to look at (the true scene, not a :class:`SceneWithGoals`).
    models : tuple
        ``(segmenter, keypoint_model)``.
    first : GoalEstimate
        A found estimate with its ``look``.
    config : PullTabBenchConfig, optional
        The rig pose and detection settings of the first look.
    second_look : bool, default True
        Without ``poses``: whether the final look follows ``config``'s higher poses as the
        first look does (taken when the final pair is unsure, or always when
        ``second_look_below`` is None); False: the first pose alone, the final look of the
        runs before 2026-12-18's fifth session. No effect with ``poses``.
    poses : sequence of (sideways, height), optional
        The final look's rig poses (m from the nominal tip, at ``config.distance``), all
        taken (:func:`tabgrasp.bench.pulltabs.check_offsets`).

    Returns
    -------
    estimate : GoalEstimate
        The merged estimate (or ``first``); ``poses`` and ``seconds`` include the first
        look's.
    merged : bool
        Whether the merged detection gave the goals (False: ``first`` stands).

    Raises
    ------
    ValueError
        If ``first`` was not found or does not keep its look, or ``poses`` are not valid.
    """
    if not first.found or first.look is None:
        raise ValueError("look_again needs a found GoalEstimate that keeps its look")
    config = config or PullTabBenchConfig()
    poses = None if poses is None else check_offsets(poses)
    hinge = port_hinge(scene, scene.target_port)
    final = dataclasses.replace(config, show_gripper=True)
    if not second_look:
        final = dataclasses.replace(final, extra_heights=(), second_look_below=None)
    again = look_and_detect(scene, hinge, final, goal_appearance(scene), models, offsets=poses)
    earlier = first.look
    started = np.array([time.perf_counter(), time.process_time()])
    looks = [(earlier.views, earlier.detection), (again.views, again.detection)]
    detection, views = merge_looks(looks, config.detection)
    spent = np.array([time.perf_counter(), time.process_time()]) - started
    seconds = first.seconds + again.seconds + float(spent[0])
    cpu_seconds = earlier.cpu_seconds + again.cpu_seconds + float(spent[1])
    poses = first.poses + again.poses
    look = Look(views, detection, poses, seconds, cpu_seconds)
    merged = _estimate(scene, look)
    if not merged.found:
        return dataclasses.replace(first, seconds=seconds, poses=poses), False
    return merged, True


class SceneWithGoals:
    """A scene seen through detected goals: ``pp``, ``pf``, the target's key points and
    the crop centre are the robot's estimates; everything else, the success check
    included (against the true ``p_p``), is the scene's."""

    def __init__(self, scene, estimate: GoalEstimate) -> None:
        self._scene = scene
        self.use(estimate)

    @property
    def truth(self):
        """The scene itself (its ``pp``, ``keypoints`` are the simulator's)."""
        return self._scene

    def use(self, estimate: GoalEstimate) -> None:
        """Plan on ``estimate`` from now on (a later look's, after :func:`look_again`).

        Parameters
        ----------
        estimate : GoalEstimate
            A found one.

        Raises
        ------
        ValueError
            If ``estimate`` was not found (the goals stay as they were).
        """
        if not estimate.found:
            raise ValueError("SceneWithGoals needs a found GoalEstimate")
        scene = self._scene
        self.estimate = estimate
        self.pp = estimate.pp
        self.pf = estimate.pf
        keypoints = np.array(scene.keypoints, dtype=float)
        keypoints[scene.target_cable] = estimate.keypoints
        self.keypoints = keypoints
        self.crop_center = estimate.pp + np.asarray(scene.config.crop_center_offset, dtype=float)

    def __getattr__(self, name: str):
        # Only called for names not found on self; before __init__ (a copy, an unpickling)
        # there is no _scene to ask, and asking for it here would recurse.
        scene = self.__dict__.get("_scene")
        if scene is None:
            raise AttributeError(name)
        return getattr(scene, name)


class DetectedGoals:
    """Goal source of the planning benchmark in detected mode: loads the pull tab models
    once per process (before the process's first render, see
    :func:`tabgrasp.perception.load_pulltab_models`) and detects each scene's target tab.

    Parameters
    ----------
    config : PullTabBenchConfig, optional
        Rig poses and detection settings.
    segmenter_weights : path, optional
        A trained segmenter (None: the shipped one).
    keypoint_weights : path or sequence of paths, optional
        Trained key point networks (None or empty: the shipped pair).
    final_second_look : bool, default True
        The final look's ``second_look`` (:func:`look_again`), without ``final_poses``.
    final_poses : sequence of (sideways, height) or None, default FINAL_LOOK_POSES
        The final look's rig poses (:func:`look_again`'s ``poses``); None: the first pose,
        and the higher ones when unsure with ``final_second_look``.
    """

    def __init__(
        self,
        config: PullTabBenchConfig | None = None,
        segmenter_weights=None,
        keypoint_weights=None,
        final_second_look: bool = True,
        final_poses: Sequence[tuple[float, float]] | None = FINAL_LOOK_POSES,
    ) -> None:
        import torch

        from ..perception.pulltab import load_pulltab_models

        self.config = config or PullTabBenchConfig()
        self.final_second_look = bool(final_second_look)
        self.final_poses = None if final_poses is None else check_offsets(final_poses)
        self.models = load_pulltab_models(segmenter_weights, keypoint_weights)
        # One thread per benchmark worker: the networks see batches of two crops, and two
        # workers with OpenMP pools each oversubscribe the cores (7 s per tab measured with
        # torch's default threads and 2 workers, against ~50 ms with one).
        torch.set_num_threads(1)

    def __call__(self, scene) -> GoalEstimate:
        return detect_goals(scene, self.models, self.config)

    def describe(self) -> dict:
        """What each model is (:func:`tabgrasp.bench.pulltabs.describe_model`): class,
        architecture, training command, payload hash, inference runtime (compiled now)."""
        segmenter, keypoint_model = self.models
        for model in self.models:  # so the record names the runtime that will serve the calls
            if hasattr(model, "compile_for_inference"):
                model.compile_for_inference()
        return {"segmenter": describe_model(segmenter), "keypoints": describe_model(keypoint_model)}

    def final_goal(self, planned: SceneWithGoals) -> tuple[np.ndarray, dict]:
        """The ``final_goal`` hook of :func:`tabgrasp.bench.strategies.run_strategy` in
        ``--goals detected-final-look``: :func:`look_again` once the gripper is there.

        Parameters
        ----------
        planned : SceneWithGoals
            The scene the run plans on; it takes the final estimate (:meth:`SceneWithGoals.use`).

        Returns
        -------
        goal : (3,) array
            The final estimate's p_p.
        fields : dict
            For the run's record: the final k5 error (mm, against the truth), how far the
            goal moved (mm), whether the merge gave the goals, the poses of the final look and
            its detection time (s; renders excluded, as in ``goal_detection_s``).
        """
        first = planned.estimate
        again, merged = look_again(
            planned.truth,
            self.models,
            first,
            self.config,
            self.final_second_look,
            self.final_poses,
        )
        planned.use(again)
        fields = {
            "final_look_k5_error_mm": float(again.keypoint_error_m[4] * 1e3),
            "final_look_correction_mm": float(np.linalg.norm(again.pp - first.pp) * 1e3),
            "final_look_merged": merged,
            "final_look_poses": again.poses - first.poses,
            "final_look_s": again.seconds - first.seconds,
        }
        return again.pp, fields
