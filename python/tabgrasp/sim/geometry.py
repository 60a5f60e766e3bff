"""Geometry helpers of the simulated scene: cable splines, capsule chains, box tests.

Everything here is plain numpy (no MuJoCo), so it is easy to test on its own.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from ..polylines import resample_polyline, segments_above_box_top, segments_inside_box

__all__ = [
    "frames_along",
    "minimal_rotation",
    "quat_wxyz",
    "rotation_x_to",
    "check_path",
    "check_point",
    "hermite_curve",
    "chord_walk",
    "fit_chain_to_length",
    "fit_chain_exact",
    "nominal_chain_length",
    "segments_above_box_top",
    "segments_inside_box",
    "resample_polyline",
]

# Dense samples per curve when walking 1 cm chords along a cable spline: 2000 samples of a
# <= 0.5 m curve are 0.25 mm apart, and the chord ends are solved exactly on each sample
# interval, so the chain follows the spline to well under 0.1 mm.
_CURVE_SAMPLES = 2000
_MAX_CHORDS = 1000


def hermite_curve(
    start: np.ndarray,
    end: np.ndarray,
    start_tangent: np.ndarray,
    end_tangent: np.ndarray,
    n_samples: int = _CURVE_SAMPLES,
) -> np.ndarray:
    """Sample a cubic Hermite spline.

    Parameters
    ----------
    start, end : (3,) array
        End points.
    start_tangent, end_tangent : (3,) array
        Derivatives dC/du at u = 0 and u = 1 (their length shapes the curve).
    n_samples : int
        Number of samples, uniform in u.

    Returns
    -------
    (n_samples, 3) array
    """
    u = np.linspace(0.0, 1.0, n_samples)[:, None]
    h00 = 2 * u**3 - 3 * u**2 + 1
    h10 = u**3 - 2 * u**2 + u
    h01 = -2 * u**3 + 3 * u**2
    h11 = u**3 - u**2
    return h00 * start + h10 * start_tangent + h01 * end + h11 * end_tangent


def chord_walk(curve: np.ndarray, chord: float) -> tuple[np.ndarray, float]:
    """Walk along a polyline with a compass of fixed opening.

    Starting at ``curve[0]``, each next point is the first point further along the
    polyline at straight-line distance ``chord`` from the previous one.

    Parameters
    ----------
    curve : (N, 3) array
        Densely sampled curve (sample spacing well below ``chord``).
    chord : float
        Step length.

    Returns
    -------
    points : (M, 3) array
        The walk's points, ``points[0] == curve[0]``, consecutive points ``chord`` apart.
    remaining : float
        Straight-line distance from the last point to ``curve[-1]`` (< chord).
    """
    points = [curve[0]]
    index = 0
    for _ in range(_MAX_CHORDS):
        current = points[-1]
        distances = np.linalg.norm(curve[index + 1 :] - current, axis=1)
        beyond = np.nonzero(distances >= chord)[0]
        if beyond.size == 0:
            break
        j = index + 1 + int(beyond[0])
        # Solve |a + t (b - a) - current| = chord on the sample interval [a, b]; t in [0, 1]
        # because |a - current| < chord <= |b - current|.
        a, b = curve[j - 1], curve[j]
        d, e = b - a, a - current
        qa, qb, qc = d @ d, 2.0 * (d @ e), e @ e - chord**2
        t = (-qb + np.sqrt(max(qb * qb - 4 * qa * qc, 0.0))) / (2 * qa) if qa > 0 else 1.0
        points.append(a + min(max(t, 0.0), 1.0) * d)
        index = j - 1
    else:
        raise ValueError("chord_walk: curve too long for the chord (bound hit)")
    points_array = np.asarray(points)
    return points_array, float(np.linalg.norm(curve[-1] - points_array[-1]))


def _chord_count(curve: np.ndarray, chord: float) -> float:
    """Fractional number of chords that fit along a curve (continuous in the curve)."""
    points, remaining = chord_walk(curve, chord)
    return len(points) - 1 + remaining / chord


def _tangent_scale(curve_for, segment_length: float, target: float, xtol: float, name: str):
    """The end-tangent scale whose curve (``curve_for(scale)``) walks ``target`` chords of
    ``segment_length``: a bounded bracket search up from 1 (at most 1.25**40), then Brent."""
    low, high = 1.0, 1.0
    for _ in range(40):
        high *= 1.25
        if _chord_count(curve_for(high), segment_length) >= target:
            break
    else:
        raise ValueError(f"{name}: could not lengthen the spline enough")
    return brentq(
        lambda s: _chord_count(curve_for(s), segment_length) - target,
        low,
        high,
        xtol=xtol,
        maxiter=200,
    )


def fit_chain_to_length(
    start: np.ndarray,
    end: np.ndarray,
    start_direction: np.ndarray,
    end_direction: np.ndarray,
    segment_length: float,
    slack: float,
) -> np.ndarray:
    """Joint positions of a chain of equal segments along a Hermite spline.

    The nominal spline has tangents of length |end - start| along the given directions. The
    number of segments is ``ceil(chord_count * (1 + slack))``; the tangent lengths are then
    scaled (the cable bulges more) until exactly that many chords of ``segment_length`` span
    the spline, so the chain starts at ``start`` and ends at ``end`` with no stretch.

    Parameters
    ----------
    start, end : (3,) array
    start_direction, end_direction : (3,) array
        Unit tangent directions at the two ends.
    segment_length : float
    slack : float
        Extra length fraction (>= 0).

    Returns
    -------
    (n + 1, 3) array
        Joint positions, first == start, last == end (to rounding), consecutive points
        ``segment_length`` apart.
    """
    span = float(np.linalg.norm(end - start))
    if span < 2.0 * segment_length:
        raise ValueError("fit_chain_to_length: end points closer than two segments")

    def curve_for(scale: float) -> np.ndarray:
        return hermite_curve(
            start, end, scale * span * start_direction, scale * span * end_direction
        )

    nominal = _chord_count(curve_for(1.0), segment_length)
    n_segments = int(np.ceil(nominal * (1.0 + slack) - 1e-9))
    scale = _tangent_scale(curve_for, segment_length, n_segments, 1e-10, "fit_chain_to_length")
    points, _ = chord_walk(curve_for(scale), segment_length)
    if len(points) == n_segments:  # the last chord ends at `end` up to the tolerance
        points = np.vstack([points, end])
    points[-1] = end
    return points


def check_point(point: object, name: str) -> np.ndarray:
    array = np.asarray(point, dtype=float)
    if array.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite")
    return array.copy()


def check_path(path: object) -> np.ndarray:
    try:
        array = np.asarray(path, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"path must be a (T, 3) float array: {error}") from None
    if array.ndim != 2 or array.shape[1] != 3 or array.shape[0] < 1:
        raise ValueError(f"path must have shape (T, 3) with T >= 1, got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError("path must be finite (no NaN or inf)")
    return np.ascontiguousarray(array)


def frames_along(points: np.ndarray, first_direction: np.ndarray) -> list[np.ndarray]:
    """Rotation matrices whose x axis follows each segment, parallel-transported (no twist).

    Parameters
    ----------
    points : (n + 1, 3) array
    first_direction : (3,) unit vector the frame before the first segment points along

    Returns
    -------
    list of n (3, 3) arrays
    """
    frame = rotation_x_to(first_direction)
    previous = first_direction
    frames = []
    for direction in np.diff(points, axis=0):
        direction = direction / np.linalg.norm(direction)
        frame = minimal_rotation(previous, direction) @ frame
        frames.append(frame)
        previous = direction
    return frames


def rotation_x_to(direction: np.ndarray) -> np.ndarray:
    return minimal_rotation(np.array([1.0, 0.0, 0.0]), direction)


def minimal_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation taking unit vector a to unit vector b."""
    axis = np.cross(a, b)
    sine, cosine = np.linalg.norm(axis), float(a @ b)
    if sine < 1e-12:
        if cosine > 0.0:
            return np.eye(3)
        # opposite: turn half a turn about any axis normal to a
        normal = np.cross(a, [0.0, 0.0, 1.0])
        if np.linalg.norm(normal) < 1e-6:
            normal = np.cross(a, [0.0, 1.0, 0.0])
        return Rotation.from_rotvec(np.pi * normal / np.linalg.norm(normal)).as_matrix()
    return Rotation.from_rotvec(axis / sine * np.arctan2(sine, cosine)).as_matrix()


def quat_wxyz(matrix: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a rotation matrix."""
    x, y, z, w = Rotation.from_matrix(matrix).as_quat()
    return np.array([w, x, y, z])


def fit_chain_exact(
    start: np.ndarray,
    end: np.ndarray,
    start_direction: np.ndarray,
    end_direction: np.ndarray,
    segment_length: float,
    slack: float,
) -> tuple[np.ndarray, float, float]:
    """Joint positions of a chain whose length from ``start`` to ``end`` is exactly the
    nominal spline's chord length times ``1 + slack``: whole segments and one shorter last one.

    The nominal spline is the one of :func:`fit_chain_to_length`; its tangent lengths are
    scaled until the chord walk of ``segment_length`` spans ``(1 + slack)`` times the
    nominal number of chords (a fractional number); the last, partial chord ends at
    ``end``. No rounding to whole segments: the requested slack is realised exactly.

    Returns
    -------
    points : (n + 2, 3) array
        Joint positions, ``points[0] == start``, ``points[-1] == end``; consecutive points
        ``segment_length`` apart except the last pair (the partial segment, > 0.1 mm).
    nominal_length : float
        Chord length of the nominal spline, m.
    length : float
        Length of the chain, m (``nominal_length * (1 + slack)`` to the solver's tolerance).
    """
    span = float(np.linalg.norm(end - start))
    if span < 2.0 * segment_length:
        raise ValueError("fit_chain_exact: end points closer than two segments")

    def curve_for(scale: float) -> np.ndarray:
        return hermite_curve(
            start, end, scale * span * start_direction, scale * span * end_direction
        )

    nominal = _chord_count(curve_for(1.0), segment_length)
    target = nominal * (1.0 + slack)
    scale = 1.0
    if target > nominal:
        scale = _tangent_scale(curve_for, segment_length, target, 1e-12, "fit_chain_exact")
    points, remaining = chord_walk(curve_for(scale), segment_length)
    if remaining < _MIN_LAST_SEGMENT:  # the walk ended (almost) at `end`: merge
        points[-1] = end
    else:
        points = np.vstack([points, end])
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return points, nominal * segment_length, float(steps.sum())


_MIN_LAST_SEGMENT = 1e-4  # m: a shorter partial segment is merged (0.1 mm off the slack)


def nominal_chain_length(
    start: np.ndarray,
    end: np.ndarray,
    start_direction: np.ndarray,
    end_direction: np.ndarray,
    segment_length: float,
) -> float:
    """Chord length (m) of the nominal spline of :func:`fit_chain_to_length` (the routing the
    slack is measured against)."""
    span = float(np.linalg.norm(end - start))
    curve = hermite_curve(start, end, span * start_direction, span * end_direction)
    return _chord_count(curve, segment_length) * segment_length
