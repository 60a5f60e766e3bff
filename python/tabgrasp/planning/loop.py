"""The task loop: observe, plan, execute, look again; one record per run."""

from __future__ import annotations

import numpy as np

from ..start_pose import StartRule, choose_start
from .pregrasp import Plan, densify_polyline, plan_straight, select_target_cable, straight_line
from .strategies import Strategy


class SimulatorObserver:
    """The planner's eyes in ground-truth mode: the simulated cables' joint points.

    An observer is called with the scene and returns ``(clouds, extra)``: one (M_i, 3)
    cloud per cable and (K, 3) points of unidentified obstacles; ``true_cable(scene, index)``
    names the simulated cable behind cloud ``index`` (for the record only).
    """

    def __call__(self, scene) -> tuple[list[np.ndarray], np.ndarray]:
        return scene.cable_points(), np.zeros((0, 3))

    def true_cable(self, scene, index: int) -> int:
        return index


SIMULATOR = SimulatorObserver()


class NothingObserved(RuntimeError):
    """Perception found no cable point at all: there is nothing to plan with."""


def observe(
    scene, strategy_: Strategy, observer=SIMULATOR
) -> tuple[np.ndarray, np.ndarray, int | None]:
    """Target and obstacle points from the cable clouds, the target chosen as in the paper:
    the cloud nearest the target tab's tip ``scene.target_tip`` (the detected one on a
    :class:`~tabgrasp.planning.goals.SceneWithGoals`).

    When no cable was traced but points were reconstructed, there is no target cable: every
    point is an obstacle (target index None) and the planner keeps all of them out of the
    gripper's way.

    Raises
    ------
    NothingObserved
        When there is neither a traced cable nor an untraced point.
    """
    clouds, extra = observer(scene)
    if not clouds:
        extra = np.asarray(extra, dtype=float).reshape(-1, 3)
        if not len(extra):
            raise NothingObserved("no cable was observed")
        return np.zeros((0, 3)), extra, None
    target = select_target_cable(clouds, scene.target_tip)
    if strategy_.densify:
        clouds = [densify_polyline(cloud, strategy_.densify) for cloud in clouds]
    obstacles = [cloud for index, cloud in enumerate(clouds) if index != target] + [extra]
    return clouds[target], np.vstack(obstacles), target


def perceived_start(scene, observer=SIMULATOR) -> tuple[np.ndarray, bool]:
    """The start p_0 a robot chooses: :func:`tabgrasp.start_pose.choose_start` on the cables
    it observes (the traced clouds and the untraced points) around the scene's p_p and crop.

    Returns
    -------
    p0 : (3,) array, m
    free : bool
        Whether the observed cables leave a free start (see ``choose_start``).
    """
    clouds, extra = observer(scene)
    rule = StartRule.from_config(scene.config)
    return choose_start(scene.pp, scene.crop_center, scene.crop_size, clouds, rule, points=extra)


def plan_once(
    scene, strategy_: Strategy, start: np.ndarray, observer=SIMULATOR
) -> tuple[Plan, int | None]:
    target_points, obstacle_points, target = observe(scene, strategy_, observer)
    return strategy_.plan(scene, target_points, obstacle_points, start), target


def path_prefix(path: np.ndarray, length: float) -> tuple[np.ndarray, bool]:
    """The first ``length`` metres of a polyline (N, 3); True if that is all of it."""
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    travelled = np.concatenate([[0.0], np.cumsum(steps)])
    if travelled[-1] <= length:
        return path, True
    cut = int(np.searchsorted(travelled, length))
    return path[: cut + 1], False


def _planned_correction(scene, strategy_, goal, observer, plan_above):
    """The strategy's own plan from the tip to a corrected goal further than ``plan_above``
    (m) away: it targets ``scene.pp`` (the hook has moved it there) and so goes over and
    pushes down the cables over the new footprint, which a straight move would slide under.
    None: move straight (a short correction, no plan found, or a goal that is not the
    scene's p_p)."""
    if plan_above is None or np.linalg.norm(goal - scene.gripper_tip) <= plan_above:
        return None
    if strategy_.kind == "straight" or not np.allclose(goal, scene.pp, rtol=0.0, atol=1e-9):
        return None
    try:
        plan, _ = plan_once(scene, strategy_, scene.gripper_tip, observer)
    except NothingObserved:
        return None
    return plan


def run_strategy(
    scene,
    strategy_: Strategy,
    keep_path: bool = False,
    observer=SIMULATOR,
    final_goal=None,
    plan_correction_above: float | None = None,
) -> dict:
    """Plan and execute one strategy on a (reset) scene; returns the record of the run.

    The record holds the outcome (``Outcome.to_dict()``), the planning status, summed
    planning time, expansions, replans and whether the target cable was chosen right; with
    ``keep_path`` also ``executed_path`` (P, 3), the commanded tip path.

    Parameters
    ----------
    scene : Scene or SceneWithGoals
    strategy_ : Strategy
    keep_path : bool
    observer : callable
        The cable observer (the simulator's clouds by default).
    final_goal : callable, optional
        Called with ``scene`` once the gripper has arrived (before any recovery); returns
        ``(goal, fields)``: a corrected p_p, (3,) array, to move to from where the tip is,
        or None to stay, and fields for the record
        (:meth:`tabgrasp.bench.goals.DetectedGoals.final_goal`, ``--goals
        detected-final-look``).
    plan_correction_above : float, optional
        A correction longer than this (m) to a goal the hook has made the scene's p_p is
        planned by the strategy from the tip (``final_correction_planned`` in the record;
        straight when no plan is found); shorter ones, and all when None, are straight moves.
    """
    scene.reset()
    record = {"planner": strategy_.name, "replans": 0, "expansions": 0, "planning_time_s": 0.0}
    if strategy_.kind == "straight":
        # It never chooses a cable.
        plan, chosen = plan_straight(scene.p0, scene.pp, scene.pf), None
    else:
        try:
            plan, chosen = plan_once(scene, strategy_, scene.p0, observer)
        except NothingObserved:
            record.update(success=False, reason="nothing_observed", sim_time_s=0.0)
            record.update(plan_status="nothing_observed", target_chosen_right=False)
            record["first_plan_time_s"] = 0.0
            return record
    # Which simulated cable the chosen one is: only an observer that knows the truth says.
    true_cable = getattr(observer, "true_cable", None)
    chosen_cable = None if chosen is None or true_cable is None else true_cable(scene, chosen)
    record.update(
        plan_status=plan.status,
        target_chosen_right=None if chosen_cable is None else chosen_cable == scene.target_cable,
    )
    record["expansions"] += plan.expansions
    record["planning_time_s"] += plan.planning_time_s
    record["first_plan_time_s"] = plan.planning_time_s
    if not plan.found:
        record.update(success=False, reason=plan.status, sim_time_s=0.0)
        return record
    executed = [plan.trajectory[:1]]
    trajectory = plan.trajectory
    replans_left = strategy_.max_replans if strategy_.closed_loop else 0
    while replans_left > 0:
        prefix, whole = path_prefix(trajectory, strategy_.replan_every)
        if whole:
            break
        scene.move_gripper(prefix)
        executed.append(prefix[1:])
        replans_left -= 1
        replanned, _ = plan_once(scene, strategy_, scene.gripper_tip, observer)
        record["replans"] += 1
        record["expansions"] += replanned.expansions
        record["planning_time_s"] += replanned.planning_time_s
        # A failed replan keeps following the previous plan rather than stopping mid-push.
        trajectory = replanned.trajectory if replanned.found else trajectory[len(prefix) - 1 :]
    scene.move_gripper(trajectory)
    executed.append(trajectory[1:])
    if final_goal is not None:
        goal, fields = final_goal(scene)
        record.update(fields)
        if goal is not None:
            goal = np.asarray(goal, dtype=float)
            if goal.shape != (3,) or not np.isfinite(goal).all():
                raise ValueError(f"final_goal must give a finite (3,) goal, got {goal!r}")
            planned = _planned_correction(scene, strategy_, goal, observer, plan_correction_above)
            record["final_correction_planned"] = planned is not None and planned.found
            if planned is not None:
                record["planning_time_s"] += planned.planning_time_s
                record["expansions"] += planned.expansions
            if record["final_correction_planned"]:
                correction = planned.trajectory
            else:
                correction = straight_line(scene.gripper_tip, goal)
            scene.move_gripper(correction)
            executed.append(correction[1:])
    for _ in range(strategy_.recoveries):
        # Look again: a cable seen over the gripper is gone over and pushed down once more.
        target_points, obstacle_points, _ = observe(scene, strategy_, observer)
        again = strategy_.plan_recovery(scene, target_points, obstacle_points, scene.gripper_tip)
        if again is None or not again.found:
            break
        record["recoveries"] = record.get("recoveries", 0) + 1
        record["expansions"] += again.expansions
        record["planning_time_s"] += again.planning_time_s
        scene.move_gripper(again.trajectory)
        executed.append(again.trajectory[1:])
    record.update(scene.evaluate().to_dict())
    path = np.vstack(executed)
    record["path_length_m"] = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    if keep_path:
        record["executed_path"] = path
    return record
