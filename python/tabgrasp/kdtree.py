"""Radius and k-nearest-neighbour search over 3D points (nanoflann)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._validation import as_array, as_points


class KDTree:
    """k-d tree over points that stay shared with the caller (no copy for float64 C arrays).

    The tree indexes the points as they are when it is built: do not modify the array
    afterwards (build a new tree instead).

    Parameters
    ----------
    points : array_like, shape (N, 3)
    leaf_size : int
        Maximum number of points in a leaf.

    Raises
    ------
    ValueError
        For points or queries with NaN / inf or a coordinate beyond about 3.35e153 m
        (``sqrt(float max) / 4``), where squared distances overflow.
    """

    def __init__(self, points: ArrayLike, leaf_size: int = 10) -> None:
        if int(leaf_size) != leaf_size or leaf_size < 1:
            raise ValueError("leaf_size must be a positive integer")
        points = as_points(points)
        # The tree indexes this memory as it is now: hand it a read-only view, so that writing
        # through it fails loudly instead of silently leaving the tree stale.
        view = points.view()
        view.flags.writeable = False
        self._native = _core.KDTree(view, int(leaf_size))

    @property
    def points(self) -> np.ndarray:
        """(N, 3) the indexed points."""
        return self._native.points

    def __len__(self) -> int:
        return self._native.size

    def radius(self, query: ArrayLike, r: float, *, return_distance: bool = False):
        """Indices of the points within distance ``r`` of each query, nearest first.

        Parameters
        ----------
        query : array_like, shape (3,) or (Q, 3)
        r : float
            Radius in metres, >= 0.
        return_distance : bool
            Also return the (Euclidean) distances.

        Returns
        -------
        indices : numpy.ndarray of int64, shape (M,), or list of Q such arrays
        distances : same layout as ``indices`` (only with ``return_distance``)
        """
        single, queries = _queries(query)
        r = float(r)
        if not np.isfinite(r) or r < 0:
            raise ValueError(f"radius must be finite and non-negative, got {r!r}")
        offsets, indices, squared = self._native.radius(queries, r)
        distances = np.sqrt(squared)
        split_indices = np.split(indices, offsets[1:-1])
        split_distances = np.split(distances, offsets[1:-1])
        if single:
            split_indices, split_distances = split_indices[0], split_distances[0]
        return (split_indices, split_distances) if return_distance else split_indices

    def knn(self, query: ArrayLike, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest points of each query.

        Parameters
        ----------
        query : array_like, shape (3,) or (Q, 3)
        k : int
            1 <= k <= len(self).

        Returns
        -------
        distances : numpy.ndarray, shape (k,) or (Q, k)
            Euclidean distances, ascending.
        indices : numpy.ndarray of int64, shape (k,) or (Q, k)
        """
        single, queries = _queries(query)
        if isinstance(k, bool) or int(k) != k or not 1 <= k <= len(self):
            raise ValueError(f"k must be an integer in [1, {len(self)}], got {k!r}")
        indices, squared = self._native.knn(queries, int(k))
        distances = np.sqrt(squared)
        return (distances[0], indices[0]) if single else (distances, indices)


def _queries(query: ArrayLike) -> tuple[bool, np.ndarray]:
    array = np.asarray(query, dtype=float)
    if array.ndim == 1:
        return True, as_array(array, "query", shape=(3,))[None, :]
    return False, as_points(array, "query")
