"""The result of executing a gripper path (:class:`Outcome`) and the paper's success check.

Success: ``||p_t - p_p|| < 1 mm`` and no obstacle cable above the gripper's top face inside
its footprint (``docs/design.md``); the run must also be physically sane. Harm (tie
tension, contact force on every cable, servo force, bend radii, modules moved) and the
ties (end offset, slide) are measured at every step of every run; under
``SceneConfig(physics="faithful")`` a run that harms is a failure (``harm``) and one whose
tip is held short by a taut cable is ``blocked_by_force``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from .geometry import check_point, segments_above_box_top, segments_inside_box

__all__ = ["Outcome", "SceneEvaluation"]

_SUCCESS_TOLERANCE = 1e-3  # paper: ||p_t - p_p|| < 1 mm
_UNSTABLE_SPEED = 50.0  # m/s or rad/s: no cable dof moves this fast in a sane pushing run
# blocked_by_force ('faithful'): the tip is short of its goal, the servo is what holds it
# there (its force at least half of kp * tip error: pushing, not a path that ended
# elsewhere), and a cable's tie pulls back with at least half the servo force (taut).
_BLOCKED_SERVO_SHARE = 0.5
_BLOCKED_TIE_SHARE = 0.5
_SLIDE_LIMIT_TOLERANCE = 5e-4  # m: the slide's soft limit may be passed by this much
_STATIC_PARTNER, _GRIPPER_PARTNER = 0, 1  # contact partner columns before the cables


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
    unstable_cause : str or None
        The first of those checks that failed (None when sane): ``non_finite``,
        ``bad_qacc`` (MuJoCo's instability warning), ``cable_speed``,
        ``gripper_penetration`` (a contact deeper than a cable's radius) or
        ``cable_in_gripper`` (a centre line inside the box at the end).
    sim_steps : int
        Physics steps since the last reset.
    sim_time_s : float
        Simulated seconds since the last reset.

    The fields below are measured at every step since the last reset (forces in N,
    lengths in m; lists are per cable, indexed like the scene's cables).

    physics : str
        ``SceneConfig.physics`` of the scene.
    tie_tension_n : list of float
        Largest force of each cable's hold (the equality's constraint force, ``efc_force``).
    final_tie_tension_n : float
        Largest hold force of any cable now.
    cable_contact_force_n : list of float
        Largest total normal force on each cable from any one other object (the gripper,
        another cable, or the static panel, modules and tabs together).
    max_servo_force_n, final_servo_force_n : float
        Gripper servo force (norm over the three axes), largest and now.
    min_bend_radius_m : list of float
        Smallest bend radius of each cable: at each joint (the boot's included) the mean
        length of its two capsules over the angle between their axes.
    modules_moved : int
        Modules other than the target that came out of their ports by more than
        ``ReseatConfig.module_move_tolerance`` (0 without ``SceneConfig.reseat``: the
        modules are static).
    max_tie_end_offset_m : float
        Largest distance of a held end from where its tie lets it be: from the line along the
        tie axis through its bundle point ('faithful': the slide along it is free within its
        range), from the bundle point itself ('paper-replication': no slide).
    max_tie_slide_m : float
        Largest slide of a cable through its tie (0 under 'paper-replication').
    tie_end_inside : bool
        Every held end stayed inside its tie cylinder (radius ``bundle_radius``, half length
        ``bundle_half_length`` plus the slide range) at every step.
    cable_slack_m : list of float
        Realised slack of each cable (``Scene.cable_slack_m``).
    harm : bool
        A cable over ``cable_force_limit`` or bent under ``cable_min_bend_radius`` (below the
        smaller of it and the cable's settled bend radius: a routing already that tight is
        the scene's, not the run's), or a module moved.
    harm_events : list of str
        What harmed: ``force:cable<i>``, ``bend:cable<i>``, ``module``.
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
    physics: str = "paper-replication"
    tie_tension_n: list[float] = field(default_factory=list)
    final_tie_tension_n: float = 0.0
    cable_contact_force_n: list[float] = field(default_factory=list)
    max_servo_force_n: float = 0.0
    final_servo_force_n: float = 0.0
    min_bend_radius_m: list[float] = field(default_factory=list)
    modules_moved: int = 0
    max_tie_end_offset_m: float = 0.0
    max_tie_slide_m: float = 0.0
    tie_end_inside: bool = True
    cable_slack_m: list[float] = field(default_factory=list)
    harm: bool = False
    harm_events: list[str] = field(default_factory=list)
    unstable_cause: str | None = None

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
            "unstable_cause": self.unstable_cause,
            "sim_steps": int(self.sim_steps),
            "sim_time_s": float(self.sim_time_s),
            "physics": str(self.physics),
            "tie_tension_n": [float(v) for v in self.tie_tension_n],
            "final_tie_tension_n": float(self.final_tie_tension_n),
            "cable_contact_force_n": [float(v) for v in self.cable_contact_force_n],
            "max_servo_force_n": float(self.max_servo_force_n),
            "final_servo_force_n": float(self.final_servo_force_n),
            "min_bend_radius_m": [float(v) for v in self.min_bend_radius_m],
            "modules_moved": int(self.modules_moved),
            "max_tie_end_offset_m": float(self.max_tie_end_offset_m),
            "max_tie_slide_m": float(self.max_tie_slide_m),
            "tie_end_inside": bool(self.tie_end_inside),
            "cable_slack_m": [float(v) for v in self.cable_slack_m],
            "harm": bool(self.harm),
            "harm_events": [str(e) for e in self.harm_events],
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

    def is_physically_sane(self, exempt_cable: int | None = None) -> bool:
        """See :class:`Outcome` ``physically_sane`` (:meth:`unstable_cause` is None)."""
        return self.unstable_cause(exempt_cable) is None

    def unstable_cause(self, exempt_cable: int | None = None) -> str | None:
        """The first sanity check that fails now (:class:`Outcome` ``unstable_cause``).

        Parameters
        ----------
        exempt_cable : int, optional
            A cable whose penetration by the gripper (box or pads) is not checked (the reseat
            trial's target, :func:`tabgrasp.sim.reseat.run_reseat`); the others are checked
            per cable.
        """
        data = self.data
        if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
            return "non_finite"
        if data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:
            return "bad_qacc"
        if np.abs(data.qvel[self._cable_dofs]).max(initial=0.0) > _UNSTABLE_SPEED:
            return "cable_speed"
        if exempt_cable is None:
            deepest = self._min_gripper_contact_dist
            polylines = self.cable_points()
        else:
            deepest = np.delete(self.cable_gripper_distance(), exempt_cable).min(initial=np.inf)
            polylines = [p for i, p in enumerate(self.cable_points()) if i != exempt_cable]
        if deepest < -self.config.cable_radius:
            return "gripper_penetration"
        if not polylines:  # the exempt cable was the only one
            return None
        starts = np.vstack([p[:-1] for p in polylines])
        ends = np.vstack([p[1:] for p in polylines])
        low, high = self.gripper_box()
        inside = segments_inside_box(starts, ends, low, high, tolerance=1e-6).any()
        return "cable_in_gripper" if inside else None

    def evaluate(self, goal: np.ndarray | None = None) -> Outcome:
        """Success check of the paper on the current simulated state.

        Parameters
        ----------
        goal : (3,) array, optional
            Goal for the tip-error test; p_p by default.
        """
        goal = self.pp if goal is None else check_point(goal, "goal")
        cause = self.unstable_cause()
        sane = cause is None
        finite = bool(np.isfinite(self.data.qpos).all())
        tip = self.gripper_tip
        tip_error = float(np.linalg.norm(tip - goal)) if finite else float("nan")
        above = self.obstacles_above(tip) if finite else []
        harm_events = self._harm_events() if finite else []
        servo_now = self._servo_force()
        tie_now = float(self._tie_tensions().max(initial=0.0))
        faithful = self.config.physics == "faithful"
        if not sane:
            reason = "unstable"
        elif tip_error >= _SUCCESS_TOLERANCE:
            blocked = (
                servo_now >= _BLOCKED_SERVO_SHARE * self.config.gripper_kp * tip_error
                and tie_now >= _BLOCKED_TIE_SHARE * servo_now
            )
            reason = "blocked_by_force" if faithful and blocked else "tip_error"
        elif faithful and harm_events:
            reason = "harm"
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
            physics=self.config.physics,
            tie_tension_n=self._max_tie_tension.tolist(),
            final_tie_tension_n=tie_now,
            cable_contact_force_n=self._max_cable_force.tolist(),
            max_servo_force_n=self._max_servo_force,
            final_servo_force_n=servo_now,
            min_bend_radius_m=self._min_bend_radius.tolist(),
            modules_moved=self._modules_moved(),
            max_tie_end_offset_m=self._max_tie_offset,
            max_tie_slide_m=self._max_tie_slide,
            tie_end_inside=self._tie_end_inside,
            cable_slack_m=self.cable_slack_m.tolist(),
            harm=bool(harm_events),
            harm_events=harm_events,
            unstable_cause=cause,
        )

    # ------------------------------------------------------------------ harm, every step
    def _record_harm(self) -> None:
        """Update the run's tie, force and bend extremes from the current step."""
        np.maximum(self._max_tie_tension, self._tie_tensions(), out=self._max_tie_tension)
        np.maximum(self._max_cable_force, self._cable_forces(), out=self._max_cable_force)
        self._max_servo_force = max(self._max_servo_force, self._servo_force())
        np.minimum(self._min_bend_radius, self._bend_radii(), out=self._min_bend_radius)
        held = self.held_points()
        offset = held - self.cable_ends
        faithful = self.config.physics == "faithful"
        distance = np.linalg.norm(offset[:, 1:] if faithful else offset, axis=1)
        self._max_tie_offset = max(self._max_tie_offset, float(distance.max(initial=0.0)))
        if self._tie_slide_qpos.size:
            slide = float(np.abs(self.data.qpos[self._tie_slide_qpos]).max())
            self._max_tie_slide = max(self._max_tie_slide, slide)
        from_centre = held - self._cable_centers
        reach = self.config.bundle_half_length
        if faithful:
            reach += self.config.tie_slide_range + _SLIDE_LIMIT_TOLERANCE
        inside = (np.linalg.norm(from_centre[:, 1:], axis=1) <= self.config.bundle_radius) & (
            np.abs(from_centre[:, 0]) <= reach
        )
        self._tie_end_inside = self._tie_end_inside and bool(inside.all())

    def _tie_tensions(self) -> np.ndarray:
        """(n_cables,) force of each cable's hold now (norm of its equality's rows)."""
        data = self.data
        rows = data.ne  # MuJoCo puts the equality rows first
        if rows == 0:
            return np.zeros(self.n_cables)
        force = data.efc_force[:rows]
        squared = np.bincount(data.efc_id[:rows], weights=force * force, minlength=self.model.neq)
        return np.sqrt(squared[self._hold_eqs])

    def _cable_forces(self) -> np.ndarray:
        """(n_cables,) largest total normal force on each cable from any one other object."""
        n = self.n_cables
        data = self.data
        if data.ncon == 0:
            return np.zeros(n)
        contact = data.contact
        address = contact.efc_address
        active = address >= 0
        if not active.any():
            return np.zeros(n)
        geoms = contact.geom[active]
        # Pyramidal cone, condim 3: the normal force is the sum of the 4 facet forces.
        force = data.efc_force[address[active][:, None] + np.arange(4)].sum(axis=1)
        cable = self._geom_cable[geoms]
        partner = np.where(
            cable >= 0,
            cable + 2,
            np.where(np.isin(geoms, self._gripper_geoms), _GRIPPER_PARTNER, _STATIC_PARTNER),
        )
        width = n + 2
        totals = np.zeros(n * width)
        for side in (0, 1):
            mine = cable[:, side] >= 0
            keys = cable[mine, side] * width + partner[mine, 1 - side]
            totals += np.bincount(keys, weights=force[mine], minlength=n * width)
        return totals.reshape(n, width).max(axis=1)

    def _servo_force(self) -> float:
        return float(np.linalg.norm(self.data.actuator_force[self._gripper_ctrl]))

    def _bend_radii(self) -> np.ndarray:
        """(n_cables,) smallest bend radius of each cable now (inf: straight)."""
        axes = self.data.xmat[:, [0, 3, 6]]
        first, second = self._bend_pairs
        cosine = np.clip(np.einsum("ij,ij->i", axes[first], axes[second]), -1.0, 1.0)
        angle = np.arccos(cosine)
        with np.errstate(divide="ignore"):
            radius = np.where(angle > 1e-9, self._bend_lengths / angle, np.inf)
        return np.minimum.reduceat(radius, self._bend_starts)

    def _harm_events(self) -> list[str]:
        config = self.config
        events = [
            f"force:cable{i}"
            for i, f in enumerate(self._max_cable_force)
            if f > config.cable_force_limit
        ]
        floor = np.minimum(config.cable_min_bend_radius, self._settled_bend_radius)
        events += [
            f"bend:cable{i}" for i, r in enumerate(self._min_bend_radius) if r < floor[i] - 1e-6
        ]
        if self._modules_moved():
            events.append("module")
        return events

    def _max_end_drift(self) -> float:
        ends = np.array([points[-1] for points in self.cable_points()])
        return float(np.linalg.norm(ends - self.cable_ends, axis=1).max())

    def _max_obstacle_displacement(self) -> float:
        largest = 0.0
        for index, (now, settled) in enumerate(zip(self.cable_points(), self._settled_points)):
            if index != self.target_cable:
                largest = max(largest, float(np.linalg.norm(now - settled, axis=1).max()))
        return largest
