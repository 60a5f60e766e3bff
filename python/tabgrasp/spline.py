"""Least-squares cubic B-splines through ordered 3D points (cable centre lines, paths)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._validation import as_array, as_points


class CubicSpline3:
    """A clamped cubic B-spline curve in 3D, parametrised over [0, 1].

    Build one with :meth:`fit`, or from explicit knots and control points.

    Parameters
    ----------
    knots : array_like, shape (C + 4,)
        Non-decreasing; clamped splines repeat the first and last knot four times.
    control_points : array_like, shape (C, 3)
        C >= 4.
    """

    def __init__(self, knots: ArrayLike, control_points: ArrayLike) -> None:
        knots = as_array(knots, "knots", shape=(None,))
        control_points = as_points(control_points, "control_points")
        self._native = _core.CubicSpline3(knots.tolist(), control_points)
        self.parameters: np.ndarray | None = None

    @classmethod
    def fit(
        cls, points: ArrayLike, n_control: int | None = None, smoothing: float = 0.0
    ) -> CubicSpline3:
        """Least-squares fit to an ordered point sequence.

        Parameters are chord length normalised to [0, 1]; interior knots are averages of
        them (Piegl & Tiller), so every basis function is supported by data.

        Parameters
        ----------
        points : array_like, shape (N, 3)
            Ordered along the curve, N >= 4.
        n_control : int, optional
            Number of control points, 4 <= n_control <= N; default ``max(4, ceil(N / 3))``.
        smoothing : float
            Weight of a second-difference penalty on the control points (0: plain fit).

        Returns
        -------
        CubicSpline3
            With ``parameters`` (N,) set to the chord-length parameter of each input point.
        """
        points = as_points(points)
        if len(points) < 4:
            raise ValueError(f"a cubic spline fit needs at least 4 points, got {len(points)}")
        if n_control is None:
            n_control = 0
        elif (
            isinstance(n_control, bool)
            or int(n_control) != n_control
            or not (4 <= n_control <= len(points))
        ):
            raise ValueError(
                f"n_control must be an integer in [4, {len(points)}], got {n_control!r}"
            )
        smoothing = float(smoothing)
        if not np.isfinite(smoothing) or smoothing < 0:
            raise ValueError(f"smoothing must be finite and non-negative, got {smoothing!r}")
        native, parameters = _core.CubicSpline3.fit(points, int(n_control), smoothing)
        spline = cls.__new__(cls)
        spline._native = native
        spline.parameters = parameters
        return spline

    @property
    def knots(self) -> np.ndarray:
        """(C + 4,) knot vector."""
        return np.asarray(self._native.knots)

    @property
    def control_points(self) -> np.ndarray:
        """(C, 3) control points."""
        return self._native.control_points

    @property
    def length(self) -> float:
        """Arc length in metres (Gauss-Legendre quadrature)."""
        return self._native.length

    def evaluate(self, t: ArrayLike) -> np.ndarray:
        """Points at parameters ``t`` (clamped to [0, 1]): shape (3,) for a scalar, else (M, 3)."""
        return self._at(t, self._native.evaluate)

    def tangent(self, t: ArrayLike) -> np.ndarray:
        """Derivatives dC/dt (not normalised) at ``t``: shape (3,) or (M, 3)."""
        return self._at(t, self._native.tangent)

    def sample(self, count: int) -> np.ndarray:
        """``count`` points evenly spaced in the parameter, ends included: (count, 3)."""
        if isinstance(count, bool) or int(count) != count or count < 2:
            raise ValueError("count must be an integer >= 2")
        return self.evaluate(np.linspace(0.0, 1.0, int(count)))

    def distance(self, points: ArrayLike) -> np.ndarray:
        """Euclidean distance from each point (N, 3) to the curve: (N,)."""
        return self.project(points)[0]

    def project(self, points: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closest curve points.

        Parameters
        ----------
        points : array_like, shape (N, 3) or (3,)

        Returns
        -------
        distances : numpy.ndarray, shape (N,)
        parameters : numpy.ndarray, shape (N,)
        closest : numpy.ndarray, shape (N, 3)

        Raises
        ------
        ValueError
            For a query or control point with a coordinate beyond about 3.35e153 m, where
            the squared distances the search compares overflow.
        """
        array = np.asarray(points, dtype=float)
        points = as_points(array[None, :] if array.ndim == 1 else array)
        return self._native.project(points)

    @staticmethod
    def _at(t: ArrayLike, function) -> np.ndarray:
        scalar = np.ndim(t) == 0
        values = as_array(
            np.atleast_1d(np.asarray(t, dtype=float)), "t", shape=(None,), allow_empty=True
        )
        result = function(values)
        return result[0] if scalar else result
