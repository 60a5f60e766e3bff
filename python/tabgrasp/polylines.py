"""Polylines and axis-aligned boxes: resampling, and which segments enter a box.

Plain numpy, shared by the simulator (its success and harm checks) and the robot's side
(the start pose, :mod:`tabgrasp.start_pose`), which must not depend on each other.
"""

from __future__ import annotations

import numpy as np

__all__ = ["resample_polyline", "segments_above_box_top", "segments_inside_box"]


def _clip_segments(
    starts: np.ndarray,
    ends: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    axes: tuple[int, ...],
) -> tuple[np.ndarray, np.ndarray]:
    """Liang-Barsky clipping of segments to an axis-aligned slab box.

    Returns the parameter interval [t0, t1] of each segment inside the box (on the given
    axes only); the segment misses the box where t0 > t1.
    """
    t0 = np.zeros(len(starts))
    t1 = np.ones(len(starts))
    for axis in axes:
        p, d = starts[:, axis], ends[:, axis] - starts[:, axis]
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (lower[axis] - p) / d
            tb = (upper[axis] - p) / d
        moving = d != 0.0
        enter = np.where(moving, np.minimum(ta, tb), -np.inf)
        leave = np.where(moving, np.maximum(ta, tb), np.inf)
        inside_still = (p >= lower[axis]) & (p <= upper[axis])
        enter = np.where(~moving & ~inside_still, np.inf, enter)
        t0 = np.maximum(t0, enter)
        t1 = np.minimum(t1, leave)
    return t0, t1


def segments_above_box_top(
    starts: np.ndarray, ends: np.ndarray, radius: float, box_min: np.ndarray, box_max: np.ndarray
) -> np.ndarray:
    """Which capsules lie above the top face of a box, inside its footprint.

    A capsule (segment ``starts[i]``-``ends[i]`` of radius ``radius``) counts as above when
    some centre-line point with (x, y) inside the box footprint has z > top - radius,
    i.e. part of the capsule reaches above the top face plane there. Capsules entirely
    below that level (pushed under or beside the gripper) do not count.

    Parameters
    ----------
    starts, ends : (S, 3) arrays
    radius : float
    box_min, box_max : (3,) arrays
        Opposite corners of the axis-aligned box.

    Returns
    -------
    (S,) bool array
    """
    t0, t1 = _clip_segments(starts, ends, box_min, box_max, axes=(0, 1))
    hit = t0 <= t1
    t0, t1 = np.where(hit, t0, 0.0), np.where(hit, t1, 0.0)  # no inf * 0 for misses
    z0 = starts[:, 2] + t0 * (ends[:, 2] - starts[:, 2])
    z1 = starts[:, 2] + t1 * (ends[:, 2] - starts[:, 2])
    # z is linear along a segment, so its maximum over the clipped piece is at an end.
    return hit & (np.maximum(z0, z1) > box_max[2] - radius)


def segments_inside_box(
    starts: np.ndarray,
    ends: np.ndarray,
    box_min: np.ndarray,
    box_max: np.ndarray,
    tolerance: float = 0.0,
) -> np.ndarray:
    """Which segments pass through the box shrunk by ``tolerance`` on every side.

    A capsule whose centre line enters the box penetrates it by more than its radius.

    Parameters
    ----------
    starts, ends : (S, 3) arrays
    box_min, box_max : (3,) arrays
    tolerance : float

    Returns
    -------
    (S,) bool array
    """
    t0, t1 = _clip_segments(starts, ends, box_min + tolerance, box_max - tolerance, axes=(0, 1, 2))
    return t0 <= t1


def resample_polyline(points: np.ndarray, step: float) -> np.ndarray:
    """Points along a polyline at constant arc-length spacing.

    Parameters
    ----------
    points : (T, 3) array
    step : float
        Arc length between consecutive output points (> 0).

    Returns
    -------
    (K, 3) array
        ``K = ceil(length / step) + 1`` points from ``points[0]`` to ``points[-1]``; the
        last step is shorter. A polyline of zero length gives its single point.
    """
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(lengths)])
    total = float(arc[-1])
    if total <= 0.0:
        return points[:1].copy()
    n_steps = int(np.ceil(total / step))
    samples = np.minimum(np.arange(n_steps + 1) * step, total)
    return np.column_stack([np.interp(samples, arc, points[:, axis]) for axis in range(3)])
