"""Input checks shared by the public API: every failure is a ValueError that says what is wrong."""

from __future__ import annotations

from typing import Any

import numpy as np


def as_array(
    value: Any,
    name: str,
    *,
    shape: tuple[int | None, ...],
    allow_empty: bool = False,
    dtype: type = np.float64,
) -> np.ndarray:
    """Return ``value`` as a C-contiguous array of ``dtype`` with the given shape.

    ``None`` in ``shape`` matches any length. Raises ValueError for a wrong number of
    dimensions or length, non-numeric data, NaN/inf, or (unless allowed) an empty array.
    """
    try:
        array = np.ascontiguousarray(value, dtype=dtype)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be a numeric array: {error}") from None
    if array.ndim != len(shape) or any(
        want is not None and have != want for have, want in zip(array.shape, shape)
    ):
        wanted = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name} must have shape {wanted}, got {array.shape}")
    if not allow_empty and array.size == 0:
        raise ValueError(f"{name} is empty")
    if np.issubdtype(array.dtype, np.floating) and not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return array


def as_points(value: Any, name: str = "points", *, allow_empty: bool = False) -> np.ndarray:
    """(N, 3) float64 C-contiguous points; a single (3,) point is not accepted here."""
    return as_array(value, name, shape=(None, 3), allow_empty=allow_empty)


def as_point(value: Any, name: str) -> np.ndarray:
    """A single (3,) float64 point."""
    return as_array(value, name, shape=(3,))


def positive(value: float, name: str) -> float:
    """A finite number > 0."""
    number = float(value)
    if not np.isfinite(number) or number <= 0:
        raise ValueError(f"{name} must be a finite positive number, got {value!r}")
    return number
