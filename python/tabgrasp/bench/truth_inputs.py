"""One perceived input of the integrated run replaced by the simulator's truth.

``tabgrasp run --truth NAME`` swaps one input at a time to find the stage that loses the
most; the run's summary records which (``truth_inputs``). The names:

* ``cameras``: the rig file a perfect calibration would write (the simulated cameras' own K,
  distortion and mounting, and the true switch pose,
  :func:`tabgrasp.sim.calibration_run.true_rig`); the images are still rendered through the
  lens and undistorted.
* ``cables``: the planner gets the simulated cables' joint points instead of the scan's
  traced clouds (the robot's start is chosen from them too).
* ``keypoints``: the target tab's true key points instead of the first look's, and no final
  look (the truth needs no second look).

Everything not swapped stays perceived, through the truth guard.
"""

from __future__ import annotations

import numpy as np

from ..planning.goals import GoalEstimate

__all__ = ["TRUTH_INPUTS", "TrueCables", "check_truth_inputs", "true_goal_estimate"]

TRUTH_INPUTS = ("cameras", "cables", "keypoints")


def check_truth_inputs(names) -> tuple[str, ...]:
    """The names as a sorted tuple without repeats.

    Raises
    ------
    ValueError
        For a name not in :data:`TRUTH_INPUTS`.
    """
    names = tuple(sorted(set(names or ())))
    unknown = [name for name in names if name not in TRUTH_INPUTS]
    if unknown:
        raise ValueError(f"truth inputs must be among {TRUTH_INPUTS}, got {unknown}")
    return names


def true_goal_estimate(scene) -> GoalEstimate:
    """The goals from the target tab's true key points (an unguarded scene) at the true
    hinge: the scene's own ``pp``, ``pf``."""
    keypoints = np.array(scene.keypoints[scene.target_cable], dtype=float)
    return GoalEstimate(True, keypoints, scene.pp.copy(), scene.pf.copy(), 0.0, poses=0)


class TrueCables:
    """The planner's observer with the simulator's cables (the ``cables`` swap).

    Called with the scene the loop plans on, it returns the wrapped *unguarded* scene's
    joint points; ``first`` is ``(clouds, owners)`` of the first call, as the scored
    perception observer gives it (each cloud is its own cable).
    """

    def __init__(self, truth) -> None:
        self._truth = truth
        self.first = None
        self.timings_s: dict[str, float] = {}

    def __call__(self, _scene) -> tuple[list[np.ndarray], np.ndarray]:
        clouds = self._truth.cable_points()
        if self.first is None:
            self.first = (clouds, list(range(len(clouds))))
        return clouds, np.zeros((0, 3))
