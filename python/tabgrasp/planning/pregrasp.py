"""The pushing planner: target-cable choice and constrained A* to the pre-grasp pose.

See ``include/tabgrasp/planner.hpp`` for the rules; this module validates input, holds the
configuration as a dataclass and returns plain numpy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields

import numpy as np
from numpy.typing import ArrayLike

from .. import _core
from .._validation import as_array, as_point, as_points, positive

PLAN_STATUSES = ("found", "no_path", "budget_exhausted", "invalid_input")


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of :func:`plan_pregrasp`. The defaults are the paper's planner.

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
    """

    resolution: float = 0.002
    connectivity: int = 26
    crop_size: tuple[float, float, float] = (0.08, 0.04, 0.04)
    crop_offset: tuple[float, float, float] = (0.0, -0.015, 0.01)
    rule2_ahead: float = 0.01
    rule2_above: float = 0.015
    rule2_side_margin: float = 0.0
    max_expansions: int = 500_000
    index_cell: float = 0.0005
    point_inflation: float = 0.0
    contact_weight: float = 0.0
    refuse_slide_under: bool = False
    avoid_contact: bool = False
    validate_smoothing: bool = False
    trajectory_step: float = 0.001

    def __post_init__(self) -> None:
        for name in ("resolution", "index_cell", "trajectory_step"):
            positive(getattr(self, name), name)
        for name in (
            "rule2_ahead",
            "rule2_above",
            "rule2_side_margin",
            "point_inflation",
            "contact_weight",
        ):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be finite and non-negative, got {value!r}")
        if self.connectivity not in (6, 26):
            raise ValueError(f"connectivity must be 6 or 26, got {self.connectivity!r}")
        if int(self.max_expansions) != self.max_expansions or self.max_expansions < 1:
            raise ValueError("max_expansions must be a positive integer")
        crop = as_array(self.crop_size, "crop_size", shape=(3,))
        if np.any(crop <= 0):
            raise ValueError("crop_size must be positive")
        as_array(self.crop_offset, "crop_offset", shape=(3,))

    def to_native(self) -> _core.PlannerConfig:
        native = _core.PlannerConfig()
        for item in fields(self):
            value = getattr(self, item.name)
            setattr(
                native,
                item.name,
                np.asarray(value, dtype=float) if item.name.startswith("crop") else value,
            )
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
    """Plan the gripper tip from ``start`` to the pre-grasp ``goal`` by pushing cables.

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
    target = as_points(target_points, "target_points", allow_empty=True)
    obstacles = as_points(obstacle_points, "obstacle_points", allow_empty=True)
    start = as_point(start, "start")
    goal = as_point(goal, "goal")
    final = goal if final_goal is None else as_point(final_goal, "final_goal")
    box = as_point(box, "box")
    if np.any(box <= 0):
        raise ValueError(f"box sizes must be positive, got {box}")
    native = _core.plan_pregrasp(target, obstacles, start, goal, final, box, config.to_native())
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
    if not clouds:
        raise ValueError("clouds is empty")
    index, _ = _core.select_target_cable(clouds, as_point(k5, "k5"))
    return int(index)


def densify_polyline(points: ArrayLike, spacing: float) -> np.ndarray:
    """Resample an ordered polyline (N, 3) so neighbours are at most ``spacing`` apart: (M, 3)."""
    return _core.densify_polyline(as_points(points), positive(spacing, "spacing"))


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
            config.to_native(),
            as_point(goal, "goal"),
        )
    )
