"""The pushing planner: target-cable choice, constrained A* to the pre-grasp pose, the recipe.

See ``include/tabgrasp/planner.hpp`` for the rules and ``include/tabgrasp/recipe.hpp`` for the
goal handling of the shipped planner; the C++ owns the defaults and the checks of every
setting. This module converts input, holds the configuration as a dataclass and returns plain
numpy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields

import numpy as np
from numpy.typing import ArrayLike

from .. import _core
from .._validation import as_array, as_point, as_points

PLAN_STATUSES = ("found", "no_path", "budget_exhausted", "invalid_input")

_PAPER = _core.PlannerConfig.paper()
_VECTORS = ("crop_size", "crop_offset", "crop_growth")


def _native_value(native: _core.PlannerConfig, name: str):
    """A setting of a native config as a Python value (a float tuple for the 3-vectors)."""
    value = getattr(native, name)
    return tuple(float(v) for v in value) if name in _VECTORS else value


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of the planner. The defaults are the paper's planner (every improvement off);
    :meth:`shipped` is the recipe of the ``tabgrasp`` planner. Both come from the C++ header,
    which also checks every value (``ValueError`` on construction).

    Attributes
    ----------
    resolution : float
        Lattice step in metres.
    connectivity : int
        6 (axis moves only) or 26 (diagonal moves too).
    crop_size : tuple of 3 floats
        The crop box around the target (x, y, z), metres; the paper uses 8 x 4 x 4 cm.
        Points outside it are dropped and the lattice lives inside it.
    crop_offset : tuple of 3 floats
        Crop centre minus the goal: the crop reaches further in front of the goal (-y), where
        the start is, than behind it.
    rule2_ahead, rule2_above, rule2_side_margin : float
        The rule-2 region: depth in front of the front face, height above the top face, and
        extra width on each side of the gripper, metres.
    max_expansions : int
        A* expansion budget; reaching it ends the search with status ``budget_exhausted``.
    index_cell : float
        Voxel size of the point index that answers the rules (their spatial resolution).
    point_inflation : float
        Half-size of the cube each cable point stands for (0 in the paper; the cable radius
        makes the rules see the cable's surface, not its centre line).
    contact_weight : float
        Extra cost per obstacle point inside the swept gripper per metre moved (0 in the
        paper): prefers paths that push fewer cables.
    refuse_slide_under : bool
        Rule 2 for every horizontal move (off in the paper): refuse a move that brings an
        obstacle point lying above the top face into the gripper's footprint, e.g. sliding
        sideways under a cable.
    avoid_contact : bool
        Classical motion planning instead of pushing: any cable point inside the swept
        gripper box refuses a move (the ``avoid`` baseline).
    validate_smoothing : bool
        Check the smoothed trajectory against the rules and fall back to the lattice path when
        it breaks one (the paper executes the smoothed path unchecked).
    trajectory_step : float
        Spacing of the executed trajectory's samples, metres.
    crop_growth : tuple of 3 floats
        Enlarge the crop by this much (x, y, z), metres, the extra y in front of the goal and
        the extra z above it, so the gripper can back out and rise over a cable.
    clear_above : bool
        Goal handling of :func:`plan_approach`: when obstacle points lie over the gripper's
        footprint at the goal, first plan to the point above the goal that clears them, then
        descend to the goal, pushing them down (the direct plan when that fails).
    rear_margin : float
        With ``clear_above``: descend this far (m) behind (-y of) the cables over the
        footprint nearest the gripper's rear face, then advance to the goal, so that they end
        under the gripper instead of rolling off its rear edge and springing back over it
        (0: descend straight onto the goal). The setback is a whole number of millimetres,
        capped by ``max_setback`` and shrunk while the advance would push a cable with the
        front face or slide under one.
    max_setback : float
        Metres; at most the crop's depth.
    """

    resolution: float = _native_value(_PAPER, "resolution")
    connectivity: int = _native_value(_PAPER, "connectivity")
    crop_size: tuple[float, float, float] = _native_value(_PAPER, "crop_size")
    crop_offset: tuple[float, float, float] = _native_value(_PAPER, "crop_offset")
    rule2_ahead: float = _native_value(_PAPER, "rule2_ahead")
    rule2_above: float = _native_value(_PAPER, "rule2_above")
    rule2_side_margin: float = _native_value(_PAPER, "rule2_side_margin")
    max_expansions: int = _native_value(_PAPER, "max_expansions")
    index_cell: float = _native_value(_PAPER, "index_cell")
    point_inflation: float = _native_value(_PAPER, "point_inflation")
    contact_weight: float = _native_value(_PAPER, "contact_weight")
    refuse_slide_under: bool = _native_value(_PAPER, "refuse_slide_under")
    avoid_contact: bool = _native_value(_PAPER, "avoid_contact")
    validate_smoothing: bool = _native_value(_PAPER, "validate_smoothing")
    trajectory_step: float = _native_value(_PAPER, "trajectory_step")
    crop_growth: tuple[float, float, float] = _native_value(_PAPER, "crop_growth")
    clear_above: bool = _native_value(_PAPER, "clear_above")
    rear_margin: float = _native_value(_PAPER, "rear_margin")
    max_setback: float = _native_value(_PAPER, "max_setback")

    def __post_init__(self) -> None:
        self.to_native().validate()

    @classmethod
    def paper(cls) -> PlannerConfig:
        """The paper's planner: every improvement off (the defaults)."""
        return cls()

    @classmethod
    def shipped(cls) -> PlannerConfig:
        """The recipe of the ``tabgrasp`` planner."""
        native = _core.PlannerConfig.shipped()
        return cls(**{item.name: _native_value(native, item.name) for item in fields(cls)})

    def to_native(self) -> _core.PlannerConfig:
        native = _core.PlannerConfig()
        for item in fields(self):
            value = getattr(self, item.name)
            if item.name in _VECTORS:
                value = as_array(value, item.name, shape=(3,))
            try:
                setattr(native, item.name, value)
            except TypeError:
                raise ValueError(f"{item.name} has the wrong type: {value!r}") from None
        return native

    def to_dict(self) -> dict:
        return {item.name: getattr(self, item.name) for item in fields(self)}


@dataclass
class Plan:
    """Result of :func:`plan_pregrasp`.

    Attributes
    ----------
    status : str
        One of :data:`PLAN_STATUSES`.
    message : str
        Why, when the status is not ``found``.
    waypoints : numpy.ndarray, shape (W, 3)
        The lattice path from the start to the goal (exact endpoints).
    trajectory : numpy.ndarray, shape (T, 3)
        The smoothed path that is executed (the lattice path if smoothing broke a rule and
        ``validate_smoothing`` is on).
    final_segment : numpy.ndarray, shape (F, 3)
        Straight line from the goal to the final grasp position.
    expansions : int
    cost : float
    planning_time_s : float
    smoothing_kept : bool
    target_points_used, obstacle_points_used : int
        Points inside the crop.
    """

    status: str
    message: str
    waypoints: np.ndarray = field(repr=False)
    trajectory: np.ndarray = field(repr=False)
    final_segment: np.ndarray = field(repr=False)
    expansions: int = 0
    cost: float = 0.0
    planning_time_s: float = 0.0
    smoothing_kept: bool = False
    target_points_used: int = 0
    obstacle_points_used: int = 0

    @property
    def found(self) -> bool:
        return self.status == "found"


def _plan_input(target_points, obstacle_points, start, goal, box, final_goal):
    """The common planner arguments as float64 arrays (shape and NaN checks)."""
    goal = as_point(goal, "goal")
    return (
        as_points(target_points, "target_points", allow_empty=True),
        as_points(obstacle_points, "obstacle_points", allow_empty=True),
        as_point(start, "start"),
        goal,
        goal if final_goal is None else as_point(final_goal, "final_goal"),
        as_point(box, "box"),
    )


def _plan(native: _core.Plan) -> Plan:
    return Plan(
        status=native.status,
        message=native.message,
        waypoints=native.waypoints,
        trajectory=native.trajectory,
        final_segment=native.final_segment,
        expansions=native.expansions,
        cost=native.cost,
        planning_time_s=native.planning_time_s,
        smoothing_kept=native.smoothing_kept,
        target_points_used=native.target_points_used,
        obstacle_points_used=native.obstacle_points_used,
    )


def plan_pregrasp(
    target_points: ArrayLike,
    obstacle_points: ArrayLike,
    start: ArrayLike,
    goal: ArrayLike,
    box: ArrayLike,
    config: PlannerConfig | None = None,
    *,
    final_goal: ArrayLike | None = None,
) -> Plan:
    """Plan the gripper tip from ``start`` to the pre-grasp ``goal`` by pushing cables: the
    A* of the paper with the config's rule settings (``clear_above`` is
    :func:`plan_approach`'s).

    Parameters
    ----------
    target_points : array_like, shape (T, 3)
        Points of the target cable (world frame, metres). May be empty.
    obstacle_points : array_like, shape (O, 3)
        Points of every other cable. May be empty.
    start : array_like, shape (3,)
        ``p_0``; must lie in the crop.
    goal : array_like, shape (3,)
        ``p_p``, below the pull tab tip k5.
    box : array_like, shape (3,)
        Gripper box size (width x, length y, height z); the tip is the centre of its +y face.
    config : PlannerConfig, optional
    final_goal : array_like, shape (3,), optional
        ``p_f``; the plan ends with a straight segment to it (default: the goal itself).

    Returns
    -------
    Plan
    """
    config = config or PlannerConfig()
    arguments = _plan_input(target_points, obstacle_points, start, goal, box, final_goal)
    return _plan(_core.plan_pregrasp(*arguments, config.to_native()))


def plan_approach(
    target_points: ArrayLike,
    obstacle_points: ArrayLike,
    start: ArrayLike,
    goal: ArrayLike,
    box: ArrayLike,
    config: PlannerConfig,
    *,
    cable_radius: float,
    final_goal: ArrayLike | None = None,
) -> Plan:
    """Plan from ``start`` to the pre-grasp ``goal`` with every improvement the config turns
    on: :meth:`PlannerConfig.shipped` is the ``tabgrasp`` planner, the default config the
    paper's (then this is :func:`plan_pregrasp`).

    Parameters
    ----------
    target_points, obstacle_points, start, goal, box, final_goal
        As :func:`plan_pregrasp`.
    config : PlannerConfig
    cable_radius : float
        Metres; the pose above the goal (``clear_above``) keeps this much more clearance.

    Returns
    -------
    Plan
        With ``clear_above`` and cables over the goal footprint, the message says so and the
        trajectory ends with the descent (and the advance after a setback) to the goal.
    """
    arguments = _plan_input(target_points, obstacle_points, start, goal, box, final_goal)
    native = _core.plan_approach(*arguments, config.to_native(), float(cable_radius))
    return _plan(native)


def plan_over_cables(
    target_points: ArrayLike,
    obstacle_points: ArrayLike,
    start: ArrayLike,
    goal: ArrayLike,
    box: ArrayLike,
    config: PlannerConfig,
    *,
    cable_radius: float,
    final_goal: ArrayLike | None = None,
) -> Plan | None:
    """The ``clear_above`` goal handling alone: plan to the pose above ``goal`` that clears the
    obstacle points over the gripper's footprint, descend (after ``config.rear_margin``'s
    setback) and advance to ``goal``. Arguments as :func:`plan_approach`.

    Returns
    -------
    Plan or None
        None when nothing is over the footprint or the pose above it is above the crop; the
        failed plan (``found`` False) when no plan reaches that pose.
    """
    arguments = _plan_input(target_points, obstacle_points, start, goal, box, final_goal)
    native = _core.plan_over_cables(*arguments, config.to_native(), float(cable_radius))
    return None if native is None else _plan(native)


def plan_straight(
    start: ArrayLike, goal: ArrayLike, final_goal: ArrayLike, step: float | None = None
) -> Plan:
    """The ``straight`` baseline: the line from ``start`` to ``goal`` (3,) sampled every
    ``step`` metres (the default config's ``trajectory_step``), then the line to
    ``final_goal``."""
    step = PlannerConfig().trajectory_step if step is None else float(step)
    native = _core.plan_straight(
        as_point(start, "start"), as_point(goal, "goal"), as_point(final_goal, "final_goal"), step
    )
    return _plan(native)


def straight_line(start: ArrayLike, end: ArrayLike, step: float | None = None) -> np.ndarray:
    """Points (K, 3) from ``start`` to ``end`` (3,) at most ``step`` metres apart (the default
    config's ``trajectory_step``), both ends included."""
    step = PlannerConfig().trajectory_step if step is None else float(step)
    return _core.straight_line(as_point(start, "start"), as_point(end, "end"), step)


def select_target_cable(clouds: Sequence[ArrayLike], k5: ArrayLike) -> int:
    """Index of the cable whose fitted spline passes closest to the pull tab tip.

    Parameters
    ----------
    clouds : sequence of array_like, each shape (M_i, 3)
        Ordered points along each cable.
    k5 : array_like, shape (3,)

    Returns
    -------
    int
    """
    clouds = [as_points(cloud, f"clouds[{i}]") for i, cloud in enumerate(clouds)]
    index, _ = _core.select_target_cable(clouds, as_point(k5, "k5"))
    return int(index)


def densify_polyline(points: ArrayLike, spacing: float) -> np.ndarray:
    """Resample an ordered polyline (N, 3) so neighbours are at most ``spacing`` apart: (M, 3)."""
    return _core.densify_polyline(as_points(points), float(spacing))


def move_allowed(
    target_points: ArrayLike,
    obstacle_points: ArrayLike,
    start: ArrayLike,
    end: ArrayLike,
    box: ArrayLike,
    goal: ArrayLike,
    config: PlannerConfig | None = None,
) -> bool:
    """Whether the single tip move ``start -> end`` obeys the three pushing rules.

    The points are cropped around ``goal`` exactly as :func:`plan_pregrasp` crops them.
    """
    config = config or PlannerConfig()
    return bool(
        _core.pushing_rules_allow(
            as_points(target_points, "target_points", allow_empty=True),
            as_points(obstacle_points, "obstacle_points", allow_empty=True),
            as_point(start, "start"),
            as_point(end, "end"),
            as_point(box, "box"),
            as_point(goal, "goal"),
            config.to_native(),
        )
    )
