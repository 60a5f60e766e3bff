"""The gripper's goals from the detected pull tab: the first look and the final look.

The robot looks at the target port before it plans (:meth:`DetectedGoals.first_look`: the
rig in front of the port's hinge, a stereo pair, a second pair 2 cm higher when the first is
unsure) and plans to

* ``p_p`` below the detected k5 and ``p_f`` below the detected k1, k2, under the ceiling of
  the target cable's boot at the estimated hinge (:func:`tabgrasp.grasp_goals.grasp_goals`),
  the crop centred on that ``p_p``;
* the target cable chosen by the detected k5.

Once the gripper has pushed the other cables down and arrived under the tab, the cables no
longer hide the tip as often: it looks once more (:meth:`DetectedGoals.final_look`, from
:data:`FINAL_LOOK_POSES`), merges that with the first look's views and moves to the merged
``p_p``; a correction longer than :data:`PLANNED_CORRECTION_ABOVE` is planned over the cables
instead of a straight move (:func:`tabgrasp.planning.loop.run_strategy`). History of these
choices: ``docs/decisions/``.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .._runtime import one_torch_thread
from ..grasp_goals import GoalRule, grasp_goals
from ..perception.pulltab import GOAL_KEYPOINTS, describe_model, load_pulltab_models
from ..perception.pulltab.look import Look, LookConfig, check_offsets, look_and_detect, merge_looks

__all__ = [
    "FINAL_LOOK_POSES",
    "FIRST_LOOK",
    "GOAL_SOURCES",
    "PLANNED_CORRECTION_ABOVE",
    "DetectedGoals",
    "GoalEstimate",
    "SceneWithGoals",
]

#: Where the goals come from: the simulator's key points, or the detected pull tab.
GOAL_SOURCES = ("truth", "detected")
#: The first look: one pose 3 cm above the nominal tip, a second 5 cm above it when k1, k2 or
#: k5 is less sure than 0.2.
FIRST_LOOK = LookConfig(extra_heights=(0.05,), second_look_below=0.2)
#: The final look's rig poses, (sideways, height) m from the nominal tip: the first pose
#: shifted 1 cm to either side, both always taken.
FINAL_LOOK_POSES = ((-0.01, 0.03), (0.01, 0.03))
#: A final correction longer than this (m) is planned over the cables, not a straight move.
PLANNED_CORRECTION_ABOVE = 0.001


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
        The goals computed from them, m (NaN when not found).
    seconds : float
        Detection wall time (networks and triangulation, no capture).
    poses : int
        Rig poses the looks took.
    look : Look or None
        The look itself (views and detection), which a later look merges with.
    """

    found: bool
    keypoints: np.ndarray
    pp: np.ndarray
    pf: np.ndarray
    seconds: float
    poses: int = 1
    look: Look | None = field(default=None, repr=False, compare=False)

    @classmethod
    def from_look(cls, look: Look, rule: GoalRule, hinge) -> GoalEstimate:
        """The goals of a look's detection (not found unless k1, k2 and k5 were triangulated),
        by ``rule`` at the port's ``hinge`` (3,), m."""
        detection = look.detection
        if not (detection.found and bool(detection.ok[GOAL_KEYPOINTS].all())):
            nan = np.full(3, np.nan)
            return cls(False, np.full((5, 3), np.nan), nan, nan, look.seconds, look.poses, look)
        keypoints = np.asarray(detection.keypoints, dtype=float)
        pp, pf = grasp_goals(keypoints, rule, hinge)
        return cls(True, keypoints, pp, pf, look.seconds, look.poses, look)


class DetectedGoals:
    """The pull tab models and the looks that turn a port into goals.

    Loads the models once and gives the process one torch thread: the networks
    see batches of two crops, and several workers with OpenMP pools each oversubscribe the
    cores.

    Parameters
    ----------
    segmenter_weights : path, optional
        A trained segmenter (None: the shipped one).
    keypoint_weights : path or sequence of paths, optional
        Trained key point networks (None or empty: the shipped pair).
    first : LookConfig
        The first look (default :data:`FIRST_LOOK`).
    final_poses : sequence of (sideways, height)
        The final look's rig poses (default :data:`FINAL_LOOK_POSES`).
    """

    def __init__(
        self,
        segmenter_weights=None,
        keypoint_weights=None,
        first: LookConfig = FIRST_LOOK,
        final_poses: Sequence[tuple[float, float]] = FINAL_LOOK_POSES,
    ) -> None:
        self.first = first
        self.final_poses = check_offsets(final_poses)
        self.models = load_pulltab_models(segmenter_weights, keypoint_weights)
        one_torch_thread()

    def first_look(
        self, capture: Callable[[np.ndarray], list], hinge, rule: GoalRule
    ) -> GoalEstimate:
        """Look at the port of ``hinge`` (3,) and turn the detected tab into goals.

        Parameters
        ----------
        capture : callable
            ``capture(T_world_rig) -> views`` (:mod:`tabgrasp.perception.pulltab.look`).
        hinge : (3,) array
            The target port's hinge, m (:func:`tabgrasp.switch.port_hinge`).
        rule : GoalRule
            How the goals follow from the key points (``GoalRule.from_config``).
        """
        look = look_and_detect(capture, hinge, self.first, self.models)
        return GoalEstimate.from_look(look, rule, hinge)

    def final_look(
        self,
        capture: Callable[[np.ndarray], list],
        hinge,
        first: GoalEstimate,
        rule: GoalRule,
    ) -> tuple[GoalEstimate, bool]:
        """Look again from :attr:`final_poses` and merge with the first look's views.

        Returns
        -------
        estimate : GoalEstimate
            The merged estimate, or ``first`` (its time and poses grown by this look's) when
            the merge loses k1, k2 or k5.
        merged : bool
            Whether the merged detection gave the goals.

        Raises
        ------
        ValueError
            If ``first`` was not found or does not keep its look.
        """
        if not first.found or first.look is None:
            raise ValueError("final_look needs a found GoalEstimate that keeps its look")
        again = look_and_detect(capture, hinge, self.first, self.models, offsets=self.final_poses)
        earlier = first.look
        started = np.array([time.perf_counter(), time.process_time()])
        looks = [(earlier.views, earlier.detection), (again.views, again.detection)]
        detection, views = merge_looks(looks, self.first.detection)
        spent = np.array([time.perf_counter(), time.process_time()]) - started
        seconds = first.seconds + again.seconds + float(spent[0])
        cpu_seconds = earlier.cpu_seconds + again.cpu_seconds + float(spent[1])
        poses = first.poses + again.poses
        merged = GoalEstimate.from_look(
            Look(views, detection, poses, seconds, cpu_seconds), rule, hinge
        )
        if not merged.found:
            return dataclasses.replace(first, seconds=seconds, poses=poses), False
        return merged, True

    def final_goal_hook(
        self, capture: Callable[[np.ndarray], list], hinge, rule: GoalRule
    ) -> Callable:
        """The ``final_goal`` hook of :func:`tabgrasp.planning.loop.run_strategy`: once the
        gripper has arrived, :meth:`final_look`; the :class:`SceneWithGoals` the run plans on
        takes the final estimate.

        Returns
        -------
        callable
            ``hook(planned: SceneWithGoals) -> (p_p (3,), fields)``; ``fields`` for the
            run's record: ``final_look_correction_mm``, ``final_look_merged``,
            ``final_look_poses``, ``final_look_s`` (detection time, no capture).
        """

        def final_goal(planned: SceneWithGoals) -> tuple[np.ndarray, dict]:
            first = planned.estimate
            again, merged = self.final_look(capture, hinge, first, rule)
            planned.use(again)
            fields = {
                "final_look_correction_mm": float(np.linalg.norm(again.pp - first.pp) * 1e3),
                "final_look_merged": merged,
                "final_look_poses": again.poses - first.poses,
                "final_look_s": again.seconds - first.seconds,
            }
            return again.pp, fields

        return final_goal

    def describe(self) -> dict:
        """Each model's class, architecture, training command, payload hash and inference
        runtime (compiled now, so the record names the runtime that serves the calls)."""
        for model in self.models:
            if hasattr(model, "compile_for_inference"):
                model.compile_for_inference()
        segmenter, keypoint_model = self.models
        return {"segmenter": describe_model(segmenter), "keypoints": describe_model(keypoint_model)}

    def record(self) -> dict:
        """The looks' settings, for a run's summary."""
        return {
            "first_look": dataclasses.asdict(self.first),
            "final_look_poses_m": [list(p) for p in self.final_poses],
            "planned_correction_above_m": PLANNED_CORRECTION_ABOVE,
        }


class SceneWithGoals:
    """A scene seen through detected goals: ``pp``, ``pf``, the target's tip ``target_tip``
    (the scan's centre and the target cable's choice) and the crop centre are the robot's
    estimates; everything else is the scene's (a
    :class:`tabgrasp.sim.truth_guard.TruthGuardedScene` refuses the truth)."""

    def __init__(self, scene, estimate: GoalEstimate) -> None:
        self._scene = scene
        self.use(estimate)

    @property
    def truth(self):
        """The scene itself."""
        return self._scene

    def use(self, estimate: GoalEstimate) -> None:
        """Plan on ``estimate`` from now on (a later look's).

        Raises
        ------
        ValueError
            If ``estimate`` was not found (the goals stay as they were).
        """
        if not estimate.found:
            raise ValueError("SceneWithGoals needs a found GoalEstimate")
        self.estimate = estimate
        self.pp = estimate.pp
        self.pf = estimate.pf
        self.target_tip = np.asarray(estimate.keypoints[4], dtype=float)
        offset = np.asarray(self._scene.config.crop_center_offset, dtype=float)
        self.crop_center = estimate.pp + offset

    @property
    def keypoints(self) -> np.ndarray:
        """(C, 5, 3) the scene's key points with the target's replaced by the estimate, m
        (a record's; the loop reads ``target_tip``, and a guarded scene refuses this)."""
        keypoints = np.array(self._scene.keypoints, dtype=float)
        keypoints[self._scene.target_cable] = self.estimate.keypoints
        return keypoints

    def __getattr__(self, name: str):
        # Only called for names not found on self; before __init__ (a copy, an unpickling)
        # there is no _scene to ask, and asking for it here would recurse.
        scene = self.__dict__.get("_scene")
        if scene is None:
            raise AttributeError(name)
        return getattr(scene, name)
