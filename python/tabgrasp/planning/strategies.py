"""The planners the benchmark compares, and the named improvements that build ours.

A planner name is a base (``paper``, ``straight``, ``avoid``) optionally followed by
improvements joined with ``+``, e.g. ``paper+densify+closed_loop``; ``tabgrasp`` is the
combination that measured best (docs/decisions/0001), the C++ recipe
:meth:`PlannerConfig.shipped`. Every strategy sees only what a robot would see: the cable
point clouds, the pull tab's key points, ``p_0`` and the gripper; the success check alone
reads the simulator's truth.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .pregrasp import Plan, PlannerConfig, plan_approach, plan_over_cables


@dataclass(frozen=True)
class Strategy:
    """How one planner turns a scene's observations into an executed gripper path.

    Attributes
    ----------
    name : str
    kind : str
        ``astar`` (the lattice planner) or ``straight`` (a line from p_0 to p_p).
    config : PlannerConfig
        The planner and its improvements (crop growth, goal handling, ...), planned in C++.
    densify : float or None
        Resample each observed cable polyline at this spacing (m) before planning.
    closed_loop : bool
        Execute ``replan_every`` metres of the plan, observe the cables again and replan
        from where the gripper is, until the remaining path is shorter than that.
    replan_every : float
    max_replans : int
    recoveries : int
        Closed-loop goal check: after reaching p_p, observe the cables again and, while one
        lies over the gripper, go over it and push it down (at most this many times).
    """

    name: str
    kind: str = "astar"
    config: PlannerConfig = PlannerConfig()
    densify: float | None = None
    closed_loop: bool = False
    replan_every: float = 0.01
    max_replans: int = 12
    recoveries: int = 0

    def scene_config(self, scene) -> PlannerConfig:
        """The config with the scene's crop (``crop_center``, ``crop_size``), so that p_0 is
        inside it by construction; the C++ grows it by ``crop_growth``."""
        return replace(
            self.config,
            crop_size=tuple(scene.crop_size),
            crop_offset=tuple(scene.crop_center - scene.pp),
        )

    def plan(
        self, scene, target_points: np.ndarray, obstacle_points: np.ndarray, start: np.ndarray
    ) -> Plan:
        """Plan from ``start`` (3,) to the scene's p_p, then p_f, around the observed target
        (T, 3) and obstacle (O, 3) points."""
        return plan_approach(
            target_points,
            obstacle_points,
            start,
            scene.pp,
            scene.gripper_size,
            self.scene_config(scene),
            cable_radius=scene.config.cable_radius,
            final_goal=scene.pf,
        )

    def plan_recovery(
        self, scene, target_points: np.ndarray, obstacle_points: np.ndarray, start: np.ndarray
    ) -> Plan | None:
        """From the tip at ``start`` (3,), near p_p: go over the cables seen over the gripper
        and push them down straight onto p_p (no setback). None when none is over it."""
        return plan_over_cables(
            target_points,
            obstacle_points,
            start,
            scene.pp,
            scene.gripper_size,
            replace(self.scene_config(scene), rear_margin=0.0),
            cable_radius=scene.config.cable_radius,
            final_goal=scene.pf,
        )


def _configure(strategy_: Strategy, **settings) -> Strategy:
    return replace(strategy_, config=replace(strategy_.config, **settings))


# The shipped recipe owns the values of the improvements it combines.
_SHIPPED = PlannerConfig.shipped()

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
    "inflate": lambda s: _configure(s, point_inflation=_SHIPPED.point_inflation),
    # Execute the smoothed path only if it keeps the rules (smoothing cuts corners).
    "validate": lambda s: _configure(s, validate_smoothing=True),
    # Refuse any horizontal move that slides the gripper under an obstacle (the paper's rule 2
    # looks only ahead, so sideways moves slipped under cables).
    "no_slide_under": lambda s: _configure(s, refuse_slide_under=True),
    # A larger workspace (3 cm further out, 2 cm higher) to back out from under a cable and
    # come over it.
    "wide_crop": lambda s: _configure(s, crop_growth=_SHIPPED.crop_growth),
    # Go over cables that would end above the gripper and push them down onto the goal.
    "clear_above": lambda s: _configure(s, clear_above=True),
    # Descend behind the cables that lie over the rear edge of the goal footprint, then
    # advance: pushed down there they stay under the gripper instead of rolling off its rear
    # edge and springing back over it (docs/decisions/0002).
    "push_under": lambda s: _configure(s, clear_above=True, rear_margin=_SHIPPED.rear_margin),
    # After arriving, look again and re-push a cable seen over the gripper (up to twice).
    "recover": lambda s: replace(s, recoveries=2),
    # Prefer paths that push fewer cable points.
    "contact": lambda s: _configure(s, contact_weight=0.05),
    # Replan from the simulator-updated cable clouds after every centimetre pushed.
    "closed_loop": lambda s: replace(s, closed_loop=True),
}

#: The improvements that make up ``tabgrasp`` (its config is PlannerConfig.shipped()).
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
        result = Strategy(base, config=_SHIPPED)
    elif base in BASES:
        result = BASES[base]
    else:
        raise ValueError(f"unknown planner {name!r}: bases are {sorted(BASES)} and 'tabgrasp'")
    for extra in extras:
        if extra not in IMPROVEMENTS:
            raise ValueError(f"unknown improvement {extra!r} in {name!r}: {sorted(IMPROVEMENTS)}")
        result = IMPROVEMENTS[extra](result)
    return replace(result, name=name)
