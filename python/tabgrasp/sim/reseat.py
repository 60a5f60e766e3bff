"""The reseat task after the plan: to p_f, grasp the tab, pull the module out, push it back.

:func:`run_reseat` drives a scene built with ``SceneConfig(reseat=ReseatConfig())`` from
where the planned path left the gripper (at p_p) and reads every stage from the simulated
state:

``reached_pregrasp``
    The paper's check at p_p (:meth:`tabgrasp.sim.Scene.evaluate`): sane, the tip within
    1 mm, no obstacle cable above the gripper (harm is left to ``no_harm``).
``reached_grasp``
    After a straight move to p_f, the tip within 1 mm of the true p_f.
``grasped``
    The pads rise out of the box, open, rise to the tab's height (from the key points the
    robot was given) and close: both pads on the target's tab or module.
``disconnected``
    The gripper pulls along -y until the module is ``pull_distance`` out; the latch must
    have let go. Once it does, the pull restarts from where the tip is (a robot feels the
    force drop), so the servo's stored force does not throw the module to its stop.
``reseated``
    The gripper pushes back until the latch engages (the push then stops the same way):
    out of the connector before, and now within ``seated_tolerance`` of the seat, latched.
``no_harm``
    Over the whole trial (the approach, the grasp, the retreat along the path reversed): no
    obstacle cable over ``cable_force_limit`` or bent under its minimum radius, no other
    module moved, no obstacle cable pinched - touched by a closing or closed pad, or lying in
    the closed grasp or in a pad's mast column (the column from the box top to the pad).

The first stage that fails is the trial's ``first_failure``; the trial succeeds when all hold.
The robot's own goals (``pf``, ``keypoints``) may be estimates; the stages are judged on the
truth.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from .geometry import check_point, segments_inside_box
from .outcome import Outcome

__all__ = ["STAGES", "ReseatOutcome", "run_reseat"]

STAGES = ("reached_pregrasp", "reached_grasp", "grasped", "disconnected", "reseated", "no_harm")
_REACH_TOLERANCE = 1e-3  # m: the paper's 1 mm, at p_f as at p_p
_RAMP_MARGIN = 0.002  # m of extra travel a pull or push may take beyond its bound


@dataclass
class ReseatOutcome:
    """The stages of one reseat trial and what was measured on the way.

    Attributes
    ----------
    stages : dict of str to bool
        Every stage of :data:`STAGES`; a stage after a failed one may still hold (the robot
        cannot tell and goes on), except that no pull follows a failed grasp.
    first_failure : str or None
        The first stage in :data:`STAGES` order that failed (or 'unstable').
    success : bool
    grasp_lift_m : float
        Lift the pads were raised to (from the given key points).
    pull_force_n, push_force_n : float
        Largest servo force along y while pulling and while pushing.
    module_max_out_m, module_final_out_m : float
        How far the target module came out at most, and where it ended.
    latched_final : bool
    other_module_max_out_m : float
        Largest travel of any other module.
    pinched_cables, jaws_touched_cables : list of int
        Obstacle cables pinched (harm), and touched by a pad at any time.
    harm_events : list of str
        What harmed (``force:cable<i>``, ``bend:cable<i>``, ``module``, ``pinched:cable<i>``),
        obstacle cables only.
    target_harm_events : list of str
        The same events on the target's own cable (recorded, not harm: its own tab and
        boot are in the grasp).
    physically_sane : bool
        No NaN, no MuJoCo instability warning, no cable dof over 50 (m|rad)/s, no obstacle
        cable pressed into the gripper or a pad deeper than its radius, none inside the box
        at the end.
    unstable_cause : str or None
        Which of those failed first (:meth:`tabgrasp.sim.Scene.unstable_cause`; at p_p the
        pre-grasp outcome's own).
    target_penetration_m : float
        Deepest the gripper or a pad pressed into the target's own cable (not checked: see
        :func:`_trial_sanity`).
    min_bend_radius_m, max_cable_force_n : list of float
        Per cable, over the whole trial (the plan's push included): the smallest bend radius
        and the largest contact force from one object (as :class:`tabgrasp.sim.Outcome`),
        so that other harm limits can be read from a run.
    stage_time_s : dict of str to float
        Simulated time of each phase.
    """

    stages: dict[str, bool]
    first_failure: str | None
    success: bool
    grasp_lift_m: float = float("nan")
    pull_force_n: float = 0.0
    push_force_n: float = 0.0
    module_max_out_m: float = 0.0
    module_final_out_m: float = 0.0
    latched_final: bool = True
    other_module_max_out_m: float = 0.0
    pinched_cables: list[int] = field(default_factory=list)
    jaws_touched_cables: list[int] = field(default_factory=list)
    harm_events: list[str] = field(default_factory=list)
    target_harm_events: list[str] = field(default_factory=list)
    physically_sane: bool = True
    unstable_cause: str | None = None
    target_penetration_m: float = 0.0
    min_bend_radius_m: list[float] = field(default_factory=list)
    max_cable_force_n: list[float] = field(default_factory=list)
    stage_time_s: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        """Plain-python dict (JSON serialisable) to merge into a planning record: the stages
        as ``stage_<name>``, every other field as ``reseat_<name>``."""
        fields = asdict(self)
        stages = fields.pop("stages")
        record = {f"stage_{name}": bool(value) for name, value in stages.items()}
        record.update({f"reseat_{name}": value for name, value in fields.items()})
        return record


def _tab_height_at(keypoints: np.ndarray, y: float) -> float:
    """z of the tab's centre line at ``y``: the line from the hinge (k1, k2) to the front
    corners (k3, k4), extrapolated linearly."""
    hinge = 0.5 * (keypoints[0] + keypoints[1])
    front = 0.5 * (keypoints[2] + keypoints[3])
    span = front[1] - hinge[1]
    if abs(span) < 1e-6:
        return float(hinge[2])
    return float(hinge[2] + (y - hinge[1]) / span * (front[2] - hinge[2]))


class _Trial:
    """One trial's motions on a scene; the stage functions return what they measured."""

    def __init__(self, scene) -> None:
        self.scene = scene
        self.reseat = scene.config.reseat
        self.dt = float(scene.model.opt.timestep)
        self.step_length = scene.config.gripper_speed * self.dt
        self.times: dict[str, float] = {}
        self._clock = scene._steps

    def mark(self, phase: str) -> None:
        steps = self.scene._steps
        self.times[phase] = (steps - self._clock) * self.dt
        self._clock = steps

    def lift_to(self, lift: float) -> None:
        """Ramp the lift servo's target at the gripper speed."""
        scene = self.scene
        now = float(scene.data.ctrl[scene._lift_ctrl])
        n = max(1, int(np.ceil(abs(lift - now) / self.step_length)))
        for value in np.linspace(now, lift, n + 1)[1:]:
            scene.command_jaws(lift=float(value))
            scene.wait(self.dt)
        scene.wait(0.5 * self.reseat.stage_hold)

    def obstacles_in(self, boxes: list[tuple[np.ndarray, np.ndarray]]) -> set[int]:
        """Obstacle cables with a capsule overlapping any of the boxes."""
        scene = self.scene
        radius = scene.config.cable_radius
        found = set()
        for index, points in enumerate(scene.cable_points()):
            if index == scene.target_cable:
                continue
            for low, high in boxes:
                if segments_inside_box(points[:-1], points[1:], low - radius, high + radius).any():
                    found.add(index)
        return found

    def grasp_volumes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The closed grasp (between the pads) and each pad's mast column, world boxes."""
        scene = self.scene
        (left_low, left_high), (right_low, right_high) = scene.pad_boxes()
        box_top = scene.gripper_tip[2] + 0.5 * scene.config.gripper_height
        between = (
            np.array([left_high[0], left_low[1], left_low[2]]),
            np.array([right_low[0], left_high[1], left_high[2]]),
        )
        masts = [
            (np.array([low[0], low[1], box_top]), np.array([high[0], high[1], low[2]]))
            for low, high in ((left_low, left_high), (right_low, right_high))
        ]
        return [between, *masts]

    def ramp_y(self, sign: float, done, bound: float) -> float:
        """Move the servo target along ``sign`` * y at the gripper speed until ``done()``,
        the servo force passes ``max_pull_force`` or ``bound`` m have been travelled; once the
        latch changes state the target restarts from the tip. Returns the largest y force."""
        scene = self.scene
        latched = bool(scene.module_latched()[scene.target_cable])
        target = scene.data.ctrl[scene._gripper_ctrl].copy()
        largest = 0.0
        for _ in range(int(np.ceil(bound / self.step_length))):
            target[1] += sign * self.step_length
            scene._step_towards(target)
            force = abs(float(scene.data.actuator_force[scene._gripper_ctrl[1]]))
            largest = max(largest, force)
            now = bool(scene.module_latched()[scene.target_cable])
            if now != latched:
                latched = now
                target[1] = scene.gripper_tip[1]
            if done() or force > self.reseat.max_pull_force:
                break
        scene.wait(self.reseat.stage_hold)
        return largest


def _check_goals(scene, pf, keypoints) -> tuple[np.ndarray, np.ndarray]:
    pf = scene.pf if pf is None else check_point(pf, "pf")
    keypoints = scene.keypoints[scene.target_cable] if keypoints is None else keypoints
    keypoints = np.asarray(keypoints, dtype=float)
    if keypoints.shape != (5, 3) or not np.isfinite(keypoints).all():
        raise ValueError(f"keypoints must be a finite (5, 3) array, got shape {keypoints.shape}")
    return pf, keypoints


def run_reseat(
    scene,
    pregrasp: Outcome,
    executed_path: np.ndarray,
    pf: np.ndarray | None = None,
    keypoints: np.ndarray | None = None,
) -> ReseatOutcome:
    """Reseat the target module from where the planned path ended (module docstring).

    Parameters
    ----------
    scene : Scene
        Built with ``SceneConfig(reseat=...)``, the gripper where the plan left it.
    pregrasp : Outcome
        ``scene.evaluate()`` at the end of the plan (the first stage).
    executed_path : (P, 3) array
        The commanded path from p0, m; the retreat follows it back.
    pf : (3,) array, optional
        The robot's final grasp position (default the true ``scene.pf``).
    keypoints : (5, 3) array, optional
        The robot's k1..k5 of the target tab, for the grasp height (default the truth).
    """
    if scene.config.reseat is None:
        raise ValueError("run_reseat needs a scene built with SceneConfig(reseat=...)")
    pf, keypoints = _check_goals(scene, pf, keypoints)
    path = np.asarray(executed_path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 3 or len(path) < 1 or not np.isfinite(path).all():
        raise ValueError("executed_path must be a finite (P, 3) array with P >= 1")
    stages = dict.fromkeys(STAGES, False)
    # the paper's proxy alone: harm (under 'faithful' a failure reason of the pre-grasp
    # outcome, the target's own cable included) is judged once, by no_harm, on obstacles
    stages["reached_pregrasp"] = bool(
        pregrasp.physically_sane
        and pregrasp.tip_error < _REACH_TOLERANCE
        and not pregrasp.obstacles_above
    )
    if not pregrasp.physically_sane:
        cause = pregrasp.unstable_cause
        return ReseatOutcome(stages, "unstable", False, physically_sane=False, unstable_cause=cause)
    trial, reseat, target = _Trial(scene), scene.config.reseat, scene.target_cable
    hold = reseat.stage_hold

    scene.move_gripper(np.vstack([scene.gripper_tip, pf]), hold_time=hold)
    stages["reached_grasp"] = bool(np.linalg.norm(scene.gripper_tip - scene.pf) < _REACH_TOLERANCE)
    trial.mark("to_grasp")

    pad_y = scene.gripper_tip[1] - reseat.pad_setback - 0.5 * reseat.pad_size[1]
    lift = _tab_height_at(keypoints, pad_y) - scene.gripper_tip[2]
    pinched: set[int] = set()
    out_of_reach = not scene.pad_exit_lift() <= lift <= reseat.max_lift
    if not out_of_reach:
        trial.lift_to(scene.pad_exit_lift())
        scene.command_jaws(grip="open")
        scene.wait(reseat.jaw_time)
        trial.lift_to(lift)
        scene.clear_pad_touches()
        touched_before = set(scene.jaws_touched_cables())
        scene.command_jaws(grip="close")
        scene.wait(reseat.jaw_time)
        pinched |= set(scene.jaws_touched_cables()) - touched_before
        pinched |= trial.obstacles_in(trial.grasp_volumes())
        stages["grasped"] = all(scene.pads_on_target())
    trial.mark("grasp")

    pull_force = push_force = 0.0
    if stages["grasped"]:
        before = set(scene.jaws_touched_cables())

        def out_enough() -> bool:
            return scene.module_out()[target] >= reseat.pull_distance

        bound = reseat.pull_distance + reseat.max_pull_force / scene.config.gripper_kp
        pull_force = trial.ramp_y(-1.0, out_enough, bound + _RAMP_MARGIN)
        out = scene.module_out()[target]
        stages["disconnected"] = bool(
            out >= reseat.pull_distance - reseat.seated_tolerance
            and not scene.module_latched()[target]
        )
        trial.mark("pull")

        def latched() -> bool:
            return bool(scene.module_latched()[target])

        bound = out + reseat.max_pull_force / scene.config.gripper_kp
        push_force = trial.ramp_y(1.0, latched, bound + _RAMP_MARGIN)
        # back in: it must have left the connector first (a module that never moved is not
        # reseated, however seated and latched it is)
        stages["reseated"] = bool(
            scene._module_max_out[target] > reseat.connector_travel
            and scene.module_out()[target] <= reseat.seated_tolerance
            and scene.module_latched()[target]
        )
        pinched |= set(scene.jaws_touched_cables()) - before
        trial.mark("push")
    module_max_out = float(scene._module_max_out[target])

    if not out_of_reach:  # let go and stow the pads
        scene.command_jaws(grip="open")
        scene.wait(reseat.jaw_time)
        trial.lift_to(scene.pad_exit_lift())
        scene.command_jaws(grip="stow")
        scene.wait(reseat.jaw_time)
        trial.lift_to(0.0)
    scene.move_gripper(np.vstack([scene.gripper_tip, path[::-1]]), hold_time=hold)
    trial.mark("retreat")

    cause, target_penetration = _trial_sanity(scene)
    sane = cause is None
    events = scene._harm_events() if sane else []
    mine = (f"force:cable{target}", f"bend:cable{target}")
    harm = [e for e in events if e not in mine] + [f"pinched:cable{i}" for i in sorted(pinched)]
    stages["no_harm"] = sane and not harm
    others = np.delete(scene._module_max_out, target)
    failed = [name for name in STAGES if not stages[name]]
    first = "unstable" if not sane else (failed[0] if failed else None)
    return ReseatOutcome(
        stages=stages,
        first_failure=first,
        success=first is None,
        grasp_lift_m=float(lift),
        pull_force_n=float(pull_force),
        push_force_n=float(push_force),
        module_max_out_m=module_max_out,
        module_final_out_m=float(scene.module_out()[target]),
        latched_final=bool(scene.module_latched()[target]),
        other_module_max_out_m=float(others.max(initial=0.0)),
        pinched_cables=sorted(pinched),
        jaws_touched_cables=scene.jaws_touched_cables(),
        harm_events=harm,
        target_harm_events=[e for e in events if e in mine],
        physically_sane=sane,
        unstable_cause=cause,
        target_penetration_m=target_penetration,
        min_bend_radius_m=scene._min_bend_radius.tolist(),
        max_cable_force_n=scene._max_cable_force.tolist(),
        stage_time_s=trial.times,
    )


def _trial_sanity(scene) -> tuple[str | None, float]:
    """Why the trial did not stay physical (None: it did), and how deep the gripper pressed
    into the target's own cable (m).

    :meth:`tabgrasp.sim.Scene.unstable_cause` with the target's cable exempt: sliding to
    p_f under it, the box top presses its first capsules against the rigid boot, and on so
    light a capsule the stiffest usable contact gives a millimetre or two at a few newtons
    (its force is recorded in the harm fields)."""
    target = scene.target_cable
    target_penetration = float(max(-scene.cable_gripper_distance()[target], 0.0))
    return scene.unstable_cause(exempt_cable=target), target_penetration
