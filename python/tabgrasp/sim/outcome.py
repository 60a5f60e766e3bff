"""The result of executing a gripper path (:class:`Outcome`) and the paper's success check.

Success: ``||p_t - p_p|| < 1 mm`` and no obstacle cable above the gripper's top face inside
its footprint (``docs/design.md``); the run must also be physically sane.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .geometry import check_point, segments_above_box_top, segments_inside_box

__all__ = ["Outcome", "SceneEvaluation"]

_SUCCESS_TOLERANCE = 1e-3  # paper: ||p_t - p_p|| < 1 mm
_UNSTABLE_SPEED = 50.0  # m/s or rad/s: no cable dof moves this fast in a sane pushing run


@dataclass
class Outcome:
    """Result of executing a gripper path in the simulated scene.

    Attributes
    ----------
    success : bool
        ``reason == 'success'``.
    reason : str
        'success' | 'tip_error' | 'obstacle_above' | 'unstable' (checked in this order of
        precedence: unstable, tip_error, obstacle_above).
    tip_error : float
        ||p_t - goal|| in metres (goal = p_p unless given).
    obstacles_above : list of int
        Obstacle cables (indices into the scene's cable lists) with a capsule above the
        gripper's top face inside its footprint.
    peak_contact_force : float
        Largest total normal force (N) of the gripper-obstacle-cable contacts at any step
        since the last reset.
    max_obstacle_displacement : float
        Largest distance (m) of an obstacle-cable joint from its settled position, now.
    max_end_drift : float
        Largest distance (m) of any cable's held end from its bundle point, now: how far the
        pushes dragged the ends through their (soft, see ``bundle_hold_timeconst``) hold.
    physically_sane : bool
        No NaN, no MuJoCo instability warning, no cable dof speed above 50 (m|rad)/s, and no
        capsule ever penetrating the gripper by more than its radius (contacts during the
        motion, and the centre lines in the final state).
    sim_steps : int
        Physics steps since the last reset.
    sim_time_s : float
        Simulated seconds since the last reset.
    """

    success: bool
    reason: str
    tip_error: float
    obstacles_above: list[int]
    peak_contact_force: float
    max_obstacle_displacement: float
    max_end_drift: float
    physically_sane: bool
    sim_steps: int
    sim_time_s: float

    def to_dict(self) -> dict:
        """Plain-python dict (JSON serialisable)."""
        return {
            "success": bool(self.success),
            "reason": str(self.reason),
            "tip_error": float(self.tip_error),
            "obstacles_above": [int(i) for i in self.obstacles_above],
            "peak_contact_force": float(self.peak_contact_force),
            "max_obstacle_displacement": float(self.max_obstacle_displacement),
            "max_end_drift": float(self.max_end_drift),
            "physically_sane": bool(self.physically_sane),
            "sim_steps": int(self.sim_steps),
            "sim_time_s": float(self.sim_time_s),
        }


class SceneEvaluation:
    """The success check of :class:`tabgrasp.sim.Scene` (mixed into it: it reads the scene's
    model, data, cables and statistics)."""

    # ------------------------------------------------------------------ evaluation
    def obstacles_above(self, tip: np.ndarray | None = None) -> list[int]:
        """Obstacle cables with a capsule above the gripper's top face in its footprint."""
        low, high = self.gripper_box(tip)
        above = []
        for index, points in enumerate(self.cable_points()):
            if index == self.target_cable:
                continue
            if segments_above_box_top(
                points[:-1], points[1:], self.config.cable_radius, low, high
            ).any():
                above.append(index)
        return above

    def is_physically_sane(self) -> bool:
        """See :class:`Outcome` ``physically_sane``."""
        data = self.data
        if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
            return False
        if data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:
            return False
        if np.abs(data.qvel[self._cable_dofs]).max(initial=0.0) > _UNSTABLE_SPEED:
            return False
        if self._min_gripper_contact_dist < -self.config.cable_radius:
            return False
        starts, ends = self._all_segments()
        low, high = self.gripper_box()
        return not segments_inside_box(starts, ends, low, high, tolerance=1e-6).any()

    def evaluate(self, goal: np.ndarray | None = None) -> Outcome:
        """Success check of the paper on the current simulated state.

        Parameters
        ----------
        goal : (3,) array, optional
            Goal for the tip-error test; p_p by default.
        """
        goal = self.pp if goal is None else check_point(goal, "goal")
        sane = self.is_physically_sane()
        finite = bool(np.isfinite(self.data.qpos).all())
        tip = self.gripper_tip
        tip_error = float(np.linalg.norm(tip - goal)) if finite else float("nan")
        above = self.obstacles_above(tip) if finite else []
        if not sane:
            reason = "unstable"
        elif tip_error >= _SUCCESS_TOLERANCE:
            reason = "tip_error"
        elif above:
            reason = "obstacle_above"
        else:
            reason = "success"
        return Outcome(
            success=reason == "success",
            reason=reason,
            tip_error=tip_error,
            obstacles_above=above,
            peak_contact_force=self._peak_force,
            max_obstacle_displacement=(
                self._max_obstacle_displacement() if finite else float("nan")
            ),
            max_end_drift=self._max_end_drift() if finite else float("nan"),
            physically_sane=sane,
            sim_steps=self._steps,
            sim_time_s=self._steps * float(self.model.opt.timestep),
        )

    def _max_end_drift(self) -> float:
        ends = np.array([points[-1] for points in self.cable_points()])
        return float(np.linalg.norm(ends - self.cable_ends, axis=1).max())

    def _max_obstacle_displacement(self) -> float:
        largest = 0.0
        for index, (now, settled) in enumerate(zip(self.cable_points(), self._settled_points)):
            if index != self.target_cable:
                largest = max(largest, float(np.linalg.norm(now - settled, axis=1).max()))
        return largest
