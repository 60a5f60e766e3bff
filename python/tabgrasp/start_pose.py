"""The gripper's start pose p_0: in front of every cable it could meet on its way to p_p.

One rule for both sides of the simulator: the scene chooses p_0 from its true cables, and
the robot (the integrated run) from the cables it perceived, with the same code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .polylines import resample_polyline, segments_inside_box

__all__ = ["StartRule", "choose_start", "gripper_box"]

#: y step of the search for the frontmost free start, m.
SEARCH_STEP = 0.0005
#: z step when the start is raised because no y works, m.
RAISE_STEP = 0.004
#: Sideways shifts tried without the lane rule, m (nearest first, both sides).
_SIDE_SHIFTS = (0.0,) + tuple(s * sign for s in np.arange(0.002, 0.0101, 0.002) for sign in (1, -1))
#: Spacing the cable polylines are resampled to for the lane test, m.
_LANE_STEP = 0.001


def gripper_box(tip: np.ndarray, gripper_size) -> tuple[np.ndarray, np.ndarray]:
    """Corners (min, max), each (3,), of the gripper box with its tip at ``tip``, m.

    The tip is the centre of the box's front face (+y); the box extends ``length`` back
    along -y.
    """
    width, length, height = gripper_size
    low = tip + np.array([-0.5 * width, -length, -0.5 * height])
    high = tip + np.array([0.5 * width, 0.0, 0.5 * height])
    return low, high


@dataclass(frozen=True)
class StartRule:
    """What the start pose depends on besides the goal and the cables (all m).

    Attributes
    ----------
    gripper_size : (3,) tuple
        Full box extents (width x, length y, height z).
    cable_radius : float
    start_height : float
        p_0 is this far above p_p first.
    start_clearance_x : float
        Widening of the gripper's footprint (each side) for the lane test.
    """

    gripper_size: tuple[float, float, float]
    cable_radius: float
    start_height: float
    start_clearance_x: float

    @classmethod
    def from_config(cls, config) -> StartRule:
        """The rule of a scene configuration (``SceneConfig`` or anything with its fields)."""
        return cls(
            gripper_size=tuple(float(v) for v in config.gripper_size),
            cable_radius=float(config.cable_radius),
            start_height=float(config.start_height),
            start_clearance_x=float(config.start_clearance_x),
        )


def choose_start(
    pp: np.ndarray,
    crop_center: np.ndarray,
    crop_size: np.ndarray,
    polylines: list[np.ndarray],
    rule: StartRule,
    points: np.ndarray | None = None,
) -> tuple[np.ndarray, bool]:
    """p_0 = (pp.x, y0, pp.z + start_height) with y0 the frontmost free y, and fallbacks.

    y0 is the largest y (0.5 mm steps) between the crop's front bound + 2 mm and pp.y such
    that the gripper box at p_0 overlaps no cable segment (inflated by the cable radius) and
    every cable point (1 mm resampled) inside the crop, with |x - pp.x| < width / 2 +
    start_clearance_x and z between the box bottom at p_p and the box top at p_0, lies more
    than a cable radius beyond y0: the gripper starts in front of every cable it could meet
    on its way down and in to p_p. If no y0 works, the search is repeated 4, 8, ... mm higher
    while the box stays inside the crop, then without the lane rule (only no overlap), first
    at x = pp.x and then shifted sideways by up to 1 cm; if that fails too, p_0 = (pp.x, crop
    front + 2 mm, pp.z + start_height), reported not free.

    Parameters
    ----------
    pp : (3,) array
        The pre-grasp goal, m.
    crop_center, crop_size : (3,) arrays
        The planner's crop box, m.
    polylines : list of (M_i, 3) arrays
        The cables, as ordered points along each, m.
    rule : StartRule
    points : (K, 3) array, optional
        Unordered obstacle points (perception's untraced points), m: each is in the lane
        test and must lie outside the inflated box.

    Returns
    -------
    p0 : (3,) array
    free : bool
        Whether a start free of the cables was found (with no cable at all, the first
        candidate, straight above p_p).

    Raises
    ------
    ValueError
        If p_p or a cable point is not finite, or p_p is not (3,).
    """
    pp = np.asarray(pp, dtype=float)
    if pp.shape != (3,) or not np.isfinite(pp).all():
        raise ValueError(f"choose_start needs a finite (3,) p_p, got {pp!r}")
    lines = [np.asarray(line, dtype=float).reshape(-1, 3) for line in polylines]
    lines = [line for line in lines if len(line)]
    loose = np.zeros((0, 3)) if points is None else np.asarray(points, dtype=float).reshape(-1, 3)
    if not all(np.isfinite(line).all() for line in lines) or not np.isfinite(loose).all():
        raise ValueError("choose_start needs finite cable points")
    if not lines and not len(loose):
        return np.array([pp[0], pp[1], pp[2] + rule.start_height]), True
    lane = [resample_polyline(line, _LANE_STEP) for line in lines]
    points = np.vstack([*lane, loose])
    # A one-point line or a loose point is a zero-length segment: the box test then asks
    # whether it lies inside.
    starts = np.vstack([*(line[:-1] if len(line) > 1 else line for line in lines), loose])
    ends = np.vstack([*(line[1:] if len(line) > 1 else line for line in lines), loose])
    crop_low = np.asarray(crop_center, dtype=float) - 0.5 * np.asarray(crop_size, dtype=float)
    crop_high = np.asarray(crop_center, dtype=float) + 0.5 * np.asarray(crop_size, dtype=float)
    height = rule.gripper_size[2]
    heights = np.arange(pp[2] + rule.start_height, crop_high[2] - 0.5 * height + 1e-9, RAISE_STEP)
    heights = heights if heights.size else np.array([pp[2] + rule.start_height])
    passes = [(True, 0.0)] + [(False, shift) for shift in _SIDE_SHIFTS]
    for use_lane, shift in passes:
        for z0 in heights:
            tip = _start_at_height(
                pp, z0, shift, points, starts, ends, use_lane, crop_low, crop_high, rule
            )
            if tip is not None:
                return tip, True
    y_front = crop_low[1] + 0.002
    return np.array([pp[0], y_front, pp[2] + rule.start_height]), False


def _start_at_height(pp, z0, shift, points, starts, ends, use_lane, crop_low, crop_high, rule):
    """Largest free y0 at x = pp.x + shift, height z0 (0.5 mm steps, pp.y to front)."""
    width, _, height = rule.gripper_size
    r = rule.cable_radius
    # The lane: cable points the gripper could meet on its way from p0 down and in to pp (x
    # within the widened footprint, z between the box bottom at pp and the box top at p0);
    # the gripper must start in front of all of them.
    in_lane = (
        np.all((points >= crop_low) & (points <= crop_high), axis=1)
        & (np.abs(points[:, 0] - pp[0]) < 0.5 * width + rule.start_clearance_x)
        & (points[:, 2] >= pp[2] - 0.5 * height)
        & (points[:, 2] <= z0 + 0.5 * height)
    )
    lane_front = points[in_lane, 1].min() if use_lane and in_lane.any() else np.inf
    y_front = crop_low[1] + 0.002
    n_candidates = int(np.floor((pp[1] - y_front) / SEARCH_STEP)) + 1
    for k in range(max(n_candidates, 0)):  # bounded by the crop's depth
        tip = np.array([pp[0] + shift, pp[1] - k * SEARCH_STEP, z0])
        if lane_front <= tip[1] + r:
            continue
        low, high = gripper_box(tip, rule.gripper_size)
        if not segments_inside_box(starts, ends, low - r, high + r).any():
            return tip
    return None
