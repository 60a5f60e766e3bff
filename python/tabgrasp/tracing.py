"""Cable tracing: tube points by local PCA, segments, spline-linked cables (paper III-A-3).

Local PCA within ``radius`` (15 mm) marks the points with lambda1 / lambda2 > ``ratio`` (2.5)
as tube points; tube points whose cable directions agree grow into segments; segments are
ordered into centre lines and linked end to end across the gaps that crossings leave; one
cubic spline is fitted per cable. The remaining points are generic obstacles. See
``include/tabgrasp/tracing.hpp`` for the method and for why each default is what it is.

Beyond the paper, a tube point's direction is the mode of its neighbourhood's chords (not
the PCA average, which points along the bisector of two cables crossing at a shallow angle),
and a tube point through which a second line of points passes is a crossing (an obstacle).

Limits: cables crossing at under ~35 degrees, or parallel and closer than ``group_radius``
surface to surface, merge; crossings closer together than ``max_gap`` along a cable can leave
a gap too long to bridge, and the cable comes out in pieces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._validation import as_points
from .spline import CubicSpline3

#: Names of the per-point ``kinds`` codes of :class:`Tracing`.
POINT_KINDS = ("sparse", "spread", "crossing", "tube")


@dataclass(frozen=True)
class TracedCable:
    """One traced cable.

    Attributes
    ----------
    points : numpy.ndarray, shape (M, 3)
        Ordered centre line, evenly spaced at about ``spacing``; the gaps between linked
        segments are bridged by cubic Hermite curves. Oriented so that the first point is
        lexicographically (x, y, z) below the last.
    spline : CubicSpline3
        Least-squares cubic spline through ``points`` (parameter 0 at ``points[0]``).
    indices : numpy.ndarray of int64, shape (K,)
        Input points assigned to this cable, ascending.
    segments : int
        Number of tube segments linked into the cable.
    """

    points: np.ndarray
    spline: CubicSpline3
    indices: np.ndarray
    segments: int


@dataclass(frozen=True)
class Tracing:
    """Result of :func:`trace_cables`.

    Attributes
    ----------
    cables : list of TracedCable
        By decreasing number of points.
    obstacles : numpy.ndarray, shape (M, 3)
        Points on no cable: not tube-like, at crossings, or in segments too small to keep.
    obstacle_indices : numpy.ndarray of int64, shape (M,)
        Their input indices, ascending.
    labels : numpy.ndarray of int64, shape (N,)
        Cable index of every input point, -1 for obstacles.
    eigenvalues : numpy.ndarray, shape (N, 3)
        Eigenvalues of each point's local covariance (within ``radius``), descending.
    linearity : numpy.ndarray, shape (N,)
        lambda1 / lambda2 (inf where lambda2 = 0 < lambda1).
    directions : numpy.ndarray, shape (N, 3)
        Unit cable direction of each tube point; the PCA major axis elsewhere.
    kinds : numpy.ndarray of int8, shape (N,)
        Index into :data:`POINT_KINDS`: too few neighbours, not linear (spread), a crossing,
        or a tube point.
    """

    cables: list[TracedCable]
    obstacles: np.ndarray
    obstacle_indices: np.ndarray
    labels: np.ndarray
    eigenvalues: np.ndarray
    linearity: np.ndarray
    directions: np.ndarray
    kinds: np.ndarray

    @property
    def tube(self) -> np.ndarray:
        """(N,) bool: the paper's tube test (enough neighbours and linearity > ratio)."""
        return self.kinds >= POINT_KINDS.index("crossing")


def _integer(value: object, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    return int(value)


def _number(value: object, name: str) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None


def trace_cables(
    points: ArrayLike,
    radius: float = 0.015,
    ratio: float = 2.5,
    *,
    min_neighbours: int = 10,
    core_radius: float = 0.003,
    cone_angle: float = np.deg2rad(25.0),
    crossing_cone_angle: float = np.deg2rad(15.0),
    crossing_share: float = 0.25,
    group_radius: float = 0.003,
    direction_agreement: float = 0.9,
    min_segment_points: int = 10,
    max_gap: float = 0.03,
    max_link_angle: float = np.deg2rad(35.0),
    tangent_window: float = 0.01,
    spacing: float = 0.002,
    min_cable_length: float = 0.01,
    max_points: int = 1_000_000,
) -> Tracing:
    """Trace the cables of a cable point cloud.

    Deterministic and independent of the order of the points (up to floating-point ties).

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Cable points (e.g. from :func:`tabgrasp.perception.reconstruct_local`), metres.
    radius : float
        Local PCA neighbourhood radius, metres (the paper: 15 mm).
    ratio : float
        lambda1 / lambda2 above which a point is a tube point (the paper: 2.5), > 1.
    min_neighbours : int
        Points with fewer neighbours within ``radius`` (themselves included) are obstacles.
    core_radius : float
        Cable cross-section scale, metres: a tube point's direction is measured from the
        centroid of its cross-section slab of this radius, over chords longer than it.
    cone_angle : float
        Half-angle (radians) of the chord cone that estimates a tube point's direction.
    crossing_cone_angle : float
        Half-angle (radians) of the cones that count points on a point's own line and on a
        second line through it.
    crossing_share : float
        A second line through a tube point holding, on each of its sides, this share of the
        own line's points (counted both sides together, halved) makes the point a crossing.
    group_radius : float
        Tube points this close with agreeing directions belong to one segment, metres.
    direction_agreement : float
        Minimum ``|cos|`` of the angle between two neighbours' directions to join, in [0, 1].
    min_segment_points : int
        Segments with fewer points are obstacles.
    max_gap : float
        Longest bridge between two segment ends, metres (0 disables linking).
    max_link_angle : float
        Largest angle (radians) between an end tangent and the bridge, or between the two end
        tangents, for a link.
    tangent_window : float
        Length of centre line (metres) whose major axis is an end's tangent.
    spacing : float
        Centre-line point spacing, metres.
    min_cable_length : float
        Cables with a shorter centre line (metres), or one of fewer than 4 points (too few for
        a cubic fit), are dropped: their points become obstacles, so every cable has a spline.
    max_points : int
        Largest accepted N (and centre-line length in points).

    Returns
    -------
    Tracing

    Raises
    ------
    ValueError
        For points that are not a finite, non-empty (N, 3) array, N > ``max_points``, or a
        setting out of range.
    """
    points = as_points(points)
    options = _core.TracingOptions()
    for name, value in (
        ("radius", radius),
        ("ratio", ratio),
        ("core_radius", core_radius),
        ("cone_angle", cone_angle),
        ("crossing_cone_angle", crossing_cone_angle),
        ("crossing_share", crossing_share),
        ("group_radius", group_radius),
        ("direction_agreement", direction_agreement),
        ("max_gap", max_gap),
        ("max_link_angle", max_link_angle),
        ("tangent_window", tangent_window),
        ("spacing", spacing),
        ("min_cable_length", min_cable_length),
    ):
        setattr(options, name, _number(value, name))
    for name, value in (
        ("min_neighbours", min_neighbours),
        ("min_segment_points", min_segment_points),
        ("max_points", max_points),
    ):
        try:
            setattr(options, name, _integer(value, name))
        except TypeError:  # beyond the C++ integer's range
            raise ValueError(f"{name} is out of range, got {value!r}") from None
    # Ranges are checked once, in C++ (std::invalid_argument arrives as ValueError).
    native = _core.trace_cables(points, options)
    cables = [
        TracedCable(
            points=centerline,
            spline=CubicSpline3(np.asarray(spline.knots), spline.control_points),
            indices=indices,
            segments=int(segments),
        )
        for centerline, spline, indices, segments in native["cables"]
    ]
    obstacle_indices = native["obstacle_indices"]
    return Tracing(
        cables=cables,
        obstacles=points[obstacle_indices],
        obstacle_indices=obstacle_indices,
        labels=native["labels"].astype(np.int64),
        eigenvalues=native["eigenvalues"],
        linearity=native["linearity"],
        directions=native["directions"],
        kinds=native["kinds"],
    )
