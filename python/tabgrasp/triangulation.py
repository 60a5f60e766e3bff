"""Triangulation of points seen by several calibrated cameras."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._validation import as_array
from .camera import Camera

#: Meaning of the codes in :attr:`Triangulation.status`.
STATUS_NAMES = ("ok", "behind_camera", "parallel_rays", "ill_conditioned")


@dataclass(frozen=True)
class Triangulation:
    """Result of :func:`triangulate`.

    Attributes
    ----------
    points : numpy.ndarray, shape (N, 3)
        Refined world points (Gauss-Newton on the pixel reprojection error).
    reprojection_error : numpy.ndarray, shape (N, V)
        Pixel distance between each observation and the reprojected point.
    ok : numpy.ndarray of bool, shape (N,)
        False where the point is unreliable (see ``status``).
    status : numpy.ndarray of uint8, shape (N,)
        Index into :data:`STATUS_NAMES`.
    linear_points : numpy.ndarray, shape (N, 3)
        The linear (DLT) solution before refinement.
    """

    points: np.ndarray
    reprojection_error: np.ndarray
    ok: np.ndarray
    status: np.ndarray
    linear_points: np.ndarray


def _checked(cameras, pixels, max_iterations, min_ray_angle) -> tuple[list, np.ndarray]:
    """The cameras as a list and the (V * N, 2) view-major pixels, or ValueError."""
    cameras = list(cameras)
    if len(cameras) < 2:
        raise ValueError(f"triangulation needs at least two cameras, got {len(cameras)}")
    if not all(isinstance(camera, Camera) for camera in cameras):
        raise ValueError("cameras must be tabgrasp.Camera objects")
    pixels = as_array(pixels, "pixels", shape=(None, None, 2))
    if pixels.shape[0] != len(cameras):
        raise ValueError(
            f"pixels has {pixels.shape[0]} views but {len(cameras)} cameras were given"
        )
    if int(max_iterations) != max_iterations or max_iterations < 0:
        raise ValueError("max_iterations must be a non-negative integer")
    if not np.isfinite(min_ray_angle) or min_ray_angle < 0:
        raise ValueError("min_ray_angle must be finite and non-negative")
    return cameras, pixels.reshape(-1, 2)


def triangulate(
    cameras: Sequence[Camera],
    pixels: ArrayLike,
    *,
    max_iterations: int = 10,
    min_ray_angle: float = 1e-3,
    strict: bool = False,
) -> Triangulation:
    """Triangulate N points seen in V >= 2 views.

    Parameters
    ----------
    cameras : sequence of Camera, length V
    pixels : array_like, shape (V, N, 2)
        ``pixels[v, i]`` is point i observed in view v, (u, v) in pixels.
    max_iterations : int
        Gauss-Newton iterations after the linear solution (0 keeps the DLT result).
    min_ray_angle : float
        Radians; if every pair of rays is closer than this, depth is unobservable.
    strict : bool
        Raise ValueError instead of flagging points that are behind a camera, have parallel
        rays or an ill-conditioned system.

    Returns
    -------
    Triangulation
    """
    cameras, stacked = _checked(cameras, pixels, max_iterations, min_ray_angle)
    points, errors, status, linear = _core.triangulate(
        [camera._native for camera in cameras], stacked, int(max_iterations), float(min_ray_angle)
    )
    status = np.asarray(status, dtype=np.uint8)
    if strict and np.any(status != 0):
        first = int(np.flatnonzero(status)[0])
        raise ValueError(
            f"point {first} cannot be triangulated: {STATUS_NAMES[status[first]]} "
            f"({int(np.count_nonzero(status))} of {len(status)} points failed)"
        )
    return Triangulation(
        points=points,
        reprojection_error=errors,
        ok=status == 0,
        status=status,
        linear_points=linear,
    )


@dataclass(frozen=True)
class RobustTriangulation(Triangulation):
    """Result of :func:`triangulate_robust`: a :class:`Triangulation` plus the views used.

    Attributes
    ----------
    inliers : numpy.ndarray of bool, shape (N, V)
        The views each point was triangulated from (the consensus set).
    """

    inliers: np.ndarray = None


def triangulate_robust(
    cameras: Sequence[Camera],
    pixels: ArrayLike,
    *,
    inlier_px: float = 3.0,
    max_iterations: int = 10,
    min_ray_angle: float = 1e-3,
    min_pair_angle: float = 0.0,
) -> RobustTriangulation:
    """Triangulate N points seen in V >= 2 views, ignoring the views that disagree.

    Least squares over every view lets one wrong observation (a key point network's miss in
    one image) pull the point. Here each point is first triangulated from every pair of
    views whose own two views agree with that pair's point (reprojection error at most
    ``inlier_px``); of those, the pair whose point all views agree with best (MSAC: the sum
    over all views of the squared reprojection error, each capped at ``inlier_px``) wins, and
    the point is triangulated again from the views within ``inlier_px`` of it (C++:
    ``tabgrasp::triangulateRobust``). With two views this is :func:`triangulate`, the point
    flagged when a view's reprojection error exceeds ``inlier_px``. At most 32 views (every
    pair is solved).

    Parameters
    ----------
    cameras : sequence of Camera, length V
    pixels : array_like, shape (V, N, 2)
        ``pixels[v, i]`` is point i observed in view v.
    inlier_px : float
        Reprojection error (pixels) up to which a view agrees with a point.
    max_iterations, min_ray_angle
        As in :func:`triangulate`.
    min_pair_angle : float
        Radians, in [0, pi): a pair of views whose rays meet at its point at a smaller angle
        proposes nothing (it may still agree with another pair's point). Two nearby cameras
        fit any miss along their short baseline by moving the point along it: a 2 cm baseline
        at 20 cm (6 degrees) turns a 10 px miss into about 5 cm.

    Returns
    -------
    RobustTriangulation
        ``reprojection_error`` is in every view (the outliers' large); ``inliers`` are the
        views within ``inlier_px`` of the final point. A point no two views agree on is
        triangulated from all views, as :func:`triangulate` would, and flagged (``ok``
        False, no ``inliers``).
    """
    cameras, stacked = _checked(cameras, pixels, max_iterations, min_ray_angle)
    try:
        inlier_px = float(inlier_px)
    except (TypeError, ValueError):
        raise ValueError(f"inlier_px must be a number, got {inlier_px!r}") from None
    if not (np.isfinite(inlier_px) and inlier_px > 0):
        raise ValueError("inlier_px must be positive")
    try:
        min_pair_angle = float(min_pair_angle)
    except (TypeError, ValueError):
        raise ValueError(f"min_pair_angle must be a number, got {min_pair_angle!r}") from None
    if not (np.isfinite(min_pair_angle) and 0.0 <= min_pair_angle < np.pi):
        raise ValueError("min_pair_angle must be in [0, pi) radians")
    points, errors, status, linear, inliers = _core.triangulate_robust(
        [camera._native for camera in cameras],
        stacked,
        float(inlier_px),
        int(max_iterations),
        float(min_ray_angle),
        min_pair_angle,
    )
    inliers = np.asarray(inliers, dtype=bool)
    status = np.asarray(status, dtype=np.uint8)
    return RobustTriangulation(
        points=points,
        reprojection_error=errors,
        ok=(status == 0) & (inliers.sum(axis=1) >= 2),
        status=status,
        linear_points=linear,
        inliers=inliers,
    )
