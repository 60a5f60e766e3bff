"""The planners the benchmark compares, and the named improvements that build ours.

A planner name is a base (``paper``, ``straight``, ``avoid``) optionally followed by
improvements joined with ``+``, e.g. ``paper+densify+closed_loop``; ``tabgrasp`` is the
combination that measured best (see benchmarks/RESULTS.md). Every strategy sees only what a
robot would see: the cable point clouds, the pull tab's key points, ``p_0`` and the gripper;
the success check alone reads the simulator's truth.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from .pregrasp import Plan, PlannerConfig, plan_pregrasp


@dataclass(frozen=True)
class Strategy:
    """How one planner turns a scene's observations into an executed gripper path.

    Attributes
    ----------
    name : str
    kind : str
        ``astar`` (the lattice planner) or ``straight`` (a line from p_0 to p_p).
    config : PlannerConfig
    densify : float or None
        Resample each observed cable polyline at this spacing (m) before planning.
    closed_loop : bool
        Execute ``replan_every`` metres of the plan, observe the cables again and replan
        from where the gripper is, until the remaining path is shorter than that.
    replan_every : float
    max_replans : int
    crop_growth : tuple of 3 floats
        Enlarge the planner's crop by this much (x, y, z), the extra y in front of the goal
        and the extra z above it, so the gripper can back out and rise over a cable.
    clear_above : bool
        Goal handling: when obstacle points lie above the gripper's footprint at the goal,
        first plan to the point straight above the goal that clears them, then descend to
        the goal, pushing them down (falls back to the direct plan when that fails).
    recoveries : int
        Closed-loop goal check: after reaching p_p, observe the cables again and, while one
        lies over the gripper, go over it and push it down (at most this many times).
    rear_margin : float
        With ``clear_above``: descend this far behind (-y of) the cables over the footprint
        nearest the gripper's rear face, then advance to p_p, so that they end under the
        gripper instead of rolling off its rear edge and springing back over it (0: descend
        straight onto p_p). The setback is capped by ``max_setback`` and shrunk while the
        advance would push a cable with the front face or slide under one.
    max_setback : float
    """

    name: str
    kind: str = "astar"
    config: PlannerConfig = PlannerConfig()
    densify: float | None = None
    closed_loop: bool = False
    replan_every: float = 0.01
    max_replans: int = 12
    crop_growth: tuple[float, float, float] = (0.0, 0.0, 0.0)
    clear_above: bool = False
    recoveries: int = 0
    rear_margin: float = 0.0
    max_setback: float = 0.01


BASES = {
    "paper": Strategy("paper"),
    "straight": Strategy("straight", kind="straight"),
    "avoid": Strategy("avoid", config=PlannerConfig(avoid_contact=True)),
}

#: Named improvements over the paper; each is measured alone against ``paper``.
IMPROVEMENTS = {
    # The joints are 1 cm apart but the gripper face is 1 cm wide: resampled clouds stop
    # cables slipping through the rules between two points.
    "densify": lambda s: replace(s, densify=0.002),
    # The rules see the cable surface (1 mm radius), not its centre line.
    "inflate": lambda s: replace(s, config=replace(s.config, point_inflation=0.001)),
    # Execute the smoothed path only if it keeps the rules (smoothing cuts corners).
    "validate": lambda s: replace(s, config=replace(s.config, validate_smoothing=True)),
    # Refuse any horizontal move that slides the gripper under an obstacle (the paper's rule 2
    # looks only ahead, so sideways moves slipped under cables).
    "no_slide_under": lambda s: replace(s, config=replace(s.config, refuse_slide_under=True)),
    # A larger workspace (3 cm further out, 2 cm higher) to back out from under a cable and
    # come over it.
    "wide_crop": lambda s: replace(s, crop_growth=(0.0, 0.03, 0.02)),
    # Go over cables that would end above the gripper and push them down onto the goal.
    "clear_above": lambda s: replace(s, clear_above=True),
    # Descend behind the cables that lie over the rear edge of the goal footprint, then
    # advance: pushed down there they stay under the gripper instead of rolling off its rear
    # edge and springing back over it (every remaining failure of clear_above, see RESULTS).
    "push_under": lambda s: replace(s, clear_above=True, rear_margin=0.005),
    # After arriving, look again and re-push a cable seen over the gripper (up to twice).
    "recover": lambda s: replace(s, recoveries=2),
    # Prefer paths that push fewer cable points.
    "contact": lambda s: replace(s, config=replace(s.config, contact_weight=0.05)),
    # Replan from the simulator-updated cable clouds after every centimetre pushed.
    "closed_loop": lambda s: replace(s, closed_loop=True),
}

TABGRASP_RECIPE = "paper+inflate+no_slide_under+clear_above+wide_crop+push_under"


def strategy(name: str) -> Strategy:
    """The strategy for a planner name such as ``paper``, ``tabgrasp`` or ``paper+densify``.

    Raises
    ------
    ValueError
        For an unknown base or improvement.
    """
    base, *extras = name.split("+")
    if base == "tabgrasp":  # ours, optionally with more improvements: tabgrasp+recover
        base, *recipe = TABGRASP_RECIPE.split("+")
        extras = recipe + extras
    if base not in BASES:
        raise ValueError(f"unknown planner {name!r}: bases are {sorted(BASES)} and 'tabgrasp'")
    result = BASES[base]
    for extra in extras:
        if extra not in IMPROVEMENTS:
            raise ValueError(f"unknown improvement {extra!r} in {name!r}: {sorted(IMPROVEMENTS)}")
        result = IMPROVEMENTS[extra](result)
    return replace(result, name=name)


def scene_planner_config(strategy_: Strategy, scene) -> PlannerConfig:
    """The strategy's config with the scene's crop (so p_0 is inside it by construction),
    grown by the strategy's ``crop_growth`` (the extra y in front, the extra z above)."""
    growth = np.asarray(strategy_.crop_growth, dtype=float)
    offset = scene.crop_center - scene.pp + np.array([0.0, -growth[1], growth[2]]) / 2
    return replace(
        strategy_.config,
        crop_size=tuple(scene.crop_size + growth),
        crop_offset=tuple(offset),
    )


def cables_above_goal(
    obstacle_points: np.ndarray, scene, config: PlannerConfig, goal: np.ndarray | None = None
) -> np.ndarray:
    """Obstacle points (K, 3) over the gripper's footprint and above its top face with the
    tip at ``goal`` (p_p by default)."""
    width, length, height = scene.gripper_size
    margin = config.point_inflation
    goal = scene.pp if goal is None else goal
    over = (
        (np.abs(obstacle_points[:, 0] - goal[0]) <= width / 2 + margin)
        & (obstacle_points[:, 1] >= goal[1] - length - margin)
        & (obstacle_points[:, 1] <= goal[1] + margin)
        & (obstacle_points[:, 2] > goal[2] + height / 2)
    )
    return obstacle_points[over]


def plan_over_cables(
    target_points: np.ndarray,
    obstacle_points: np.ndarray,
    start: np.ndarray,
    scene,
    config: PlannerConfig,
    rear_margin: float = 0.0,
    max_setback: float = 0.01,
) -> Plan | None:
    """Plan to a pose above the goal that clears the cables over the goal footprint, then
    straight down (a push) and, after a setback, straight forward to p_p.

    Parameters
    ----------
    target_points, obstacle_points : (N, 3), (M, 3) arrays
    start : (3,) array
    scene : Scene
        Gives ``pp``, ``pf``, ``gripper_size`` and ``config.cable_radius``.
    config : PlannerConfig
        The crop is kept where it is around p_p.
    rear_margin, max_setback : float
        See :class:`Strategy`; 0 descends straight onto p_p.

    Returns
    -------
    Plan or None
        None when nothing is over the footprint or the pose above it is outside the crop;
        the failed plan (``found`` False) when no plan reaches that pose.
    """
    above = cables_above_goal(obstacle_points, scene, config)
    if len(above) == 0:
        return None
    setback = descent_setback(
        above, target_points, obstacle_points, scene, config, rear_margin, max_setback
    )
    bottom = scene.pp - np.array([0.0, setback, 0.0])
    # Everything over the footprint where the descent happens is pushed down by it.
    pushed = np.vstack([above, cables_above_goal(obstacle_points, scene, config, bottom)])
    clearance = config.point_inflation + scene.config.cable_radius + config.resolution
    via = bottom.copy()
    via[2] = pushed[:, 2].max() + scene.gripper_size[2] / 2 + clearance
    crop_top = scene.pp[2] + config.crop_offset[2] + config.crop_size[2] / 2
    if via[2] > crop_top:
        return None
    # The planner centres its crop on its goal: shift the offset so the crop stays at p_p.
    via_offset = np.asarray(config.crop_offset) - (via - scene.pp)
    via_config = replace(config, crop_offset=tuple(via_offset))
    first = plan_pregrasp(
        target_points,
        obstacle_points,
        start,
        via,
        scene.gripper_size,
        via_config,
        final_goal=scene.pf,
    )
    if not first.found:
        return first  # the caller falls back to the direct plan and counts this one's time
    descent = sampled_line(via, bottom, config.trajectory_step)
    # After a setback, straight forward to p_p (nothing more when there is none).
    advance = sampled_line(bottom, scene.pp, config.trajectory_step)[1:]
    advance = advance if setback > 0 else np.empty((0, 3))
    turns = [bottom, scene.pp] if setback > 0 else [scene.pp]
    final = np.linspace(scene.pp, scene.pf, max(2, len(first.final_segment)))
    return Plan(
        status="found",
        message=f"via the pose above the goal, {setback * 1e3:.0f} mm behind it",
        waypoints=np.vstack([first.waypoints, *turns]),
        trajectory=np.vstack([first.trajectory, descent[1:], advance]),
        final_segment=final,
        expansions=first.expansions,
        cost=first.cost + float(via[2] - bottom[2]) + setback,
        planning_time_s=first.planning_time_s,
        smoothing_kept=first.smoothing_kept,
        target_points_used=first.target_points_used,
        obstacle_points_used=first.obstacle_points_used,
    )


def descent_setback(
    above: np.ndarray,
    target_points: np.ndarray,
    obstacle_points: np.ndarray,
    scene,
    config: PlannerConfig,
    rear_margin: float,
    max_setback: float,
) -> float:
    """How far behind p_p (m, along -y) to descend so that the cables over the footprint
    lie at least ``rear_margin`` in front of the rear face while they are pushed down.

    The largest whole-millimetre setback up to that need (and ``max_setback``) whose final
    advance to p_p neither sweeps the front face through a cable point (rule 1) nor slides
    the gripper under an obstacle point (rule 2's purpose); 0 when none is needed or none
    is clear.
    """
    if rear_margin <= 0.0 or len(above) == 0:
        return 0.0
    rear = scene.pp[1] - scene.gripper_size[1]
    needed = min(rear_margin - (above[:, 1].min() - rear), max_setback)
    every_point = np.vstack([target_points.reshape(-1, 3), obstacle_points.reshape(-1, 3)])
    # Whole millimetres; the epsilon keeps 4.0 mm from flooring to 3 in floating point.
    for setback in np.arange(np.floor(needed * 1e3 + 1e-6), 0.0, -1.0) * 1e-3:
        if advance_is_clear(every_point, obstacle_points, scene, config, setback):
            return float(setback)
    return 0.0


def advance_is_clear(
    every_point: np.ndarray, obstacle_points: np.ndarray, scene, config: PlannerConfig, setback
) -> bool:
    """Whether the straight advance from ``setback`` behind p_p to p_p keeps rules 1 and 2:
    no cable point in the volume the front face sweeps, no obstacle point over the part of
    the footprint that the advance newly brings under it."""
    width, _, height = scene.gripper_size
    margin = config.point_inflation
    goal = scene.pp

    def ahead(points: np.ndarray) -> np.ndarray:
        """Points within the footprint's width and the advance's reach."""
        return (
            (np.abs(points[:, 0] - goal[0]) <= width / 2 + margin)
            & (points[:, 1] >= goal[1] - setback - margin)
            & (points[:, 1] <= goal[1] + margin)
        )

    swept = ahead(every_point) & (np.abs(every_point[:, 2] - goal[2]) <= height / 2 + margin)
    slid_under = ahead(obstacle_points) & (obstacle_points[:, 2] > goal[2] + height / 2)
    return not swept.any() and not slid_under.any()


def sampled_line(start: np.ndarray, end: np.ndarray, step: float = 0.001) -> np.ndarray:
    """Points (K, 3) from ``start`` to ``end`` at most ``step`` apart, both ends included."""
    count = max(2, int(np.ceil(np.linalg.norm(end - start) / step)) + 1)
    return np.linspace(start, end, count)


def straight_plan(scene) -> Plan:
    started = time.perf_counter()
    line = sampled_line(scene.p0, scene.pp)
    final = sampled_line(scene.pp, scene.pf)
    return Plan(
        status="found",
        message="",
        waypoints=line[[0, -1]],
        trajectory=line,
        final_segment=final,
        planning_time_s=time.perf_counter() - started,
        smoothing_kept=True,
    )
