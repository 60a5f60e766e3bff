"""Local cable reconstruction from a few calibrated views by ray casting (paper III-A-2)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .. import _core
from .._validation import as_array, positive
from ..camera import Camera


@dataclass(frozen=True)
class LocalReconstruction:
    """Result of :func:`reconstruct_local`.

    Attributes
    ----------
    points : numpy.ndarray, shape (N, 3)
        Kept ray samples in the world frame, in reference-pixel order.
    pixels : numpy.ndarray of int, shape (N, 2)
        The (u, v) reference pixel each point was cast from.
    samples_tested : int
    budget_exhausted : bool
        True when ``max_samples`` stopped the casting before every mask pixel was cast.
    """

    points: np.ndarray
    pixels: np.ndarray
    samples_tested: int
    budget_exhausted: bool


def reconstruct_local(
    cameras: Sequence[Camera],
    masks: Sequence[ArrayLike],
    ref: int = 0,
    *,
    depth_range: tuple[float, float] = (0.05, 0.6),
    step: float = 0.001,
    min_views: int | None = None,
    workspace: tuple[ArrayLike, ArrayLike] | None = None,
    max_samples: int = 200_000_000,
    threads: int = 0,
) -> LocalReconstruction:
    """Cast every cable pixel of the reference view and keep what the other views confirm.

    Parameters
    ----------
    cameras : sequence of Camera, length V >= 2
    masks : sequence of array_like, each shape (H_v, W_v)
        Cable masks (non-zero or True = cable) matching each camera's image size.
    ref : int
        Index of the reference (central) view whose pixels are cast.
    depth_range : (float, float)
        Camera depth (z) range sampled along each ray, metres, 0 < near < far.
    step : float
        Sample spacing in depth, metres (the paper: 1 mm).
    min_views : int, optional
        How many other views must see a sample inside their mask (default: all V - 1).
    workspace : ((3,), (3,)), optional
        Lower and upper corners of a world box; samples outside it are skipped.
    max_samples : int
        Bound on the ray samples tested; reaching it sets ``budget_exhausted``.
    threads : int
        Worker threads (0: one per hardware thread). The result does not depend on it.

    Returns
    -------
    LocalReconstruction
    """
    cameras = list(cameras)
    masks = list(masks)
    if len(cameras) < 2:
        raise ValueError(f"ray casting needs at least two cameras, got {len(cameras)}")
    if not all(isinstance(camera, Camera) for camera in cameras):
        raise ValueError("cameras must be tabgrasp.Camera objects")
    if len(masks) != len(cameras):
        raise ValueError(f"got {len(masks)} masks for {len(cameras)} cameras")
    arrays = []
    for index, (camera, mask) in enumerate(zip(cameras, masks)):
        array = np.asarray(mask)
        if array.shape != (camera.height, camera.width):
            raise ValueError(
                f"masks[{index}] has shape {array.shape}, its camera expects "
                f"{(camera.height, camera.width)}"
            )
        arrays.append(np.ascontiguousarray(array != 0, dtype=np.uint8))
    if isinstance(ref, bool) or int(ref) != ref or not 0 <= ref < len(cameras):
        raise ValueError(f"ref must be a view index in [0, {len(cameras)}), got {ref!r}")
    near, far = (float(value) for value in depth_range)
    if not (0 < near < far < np.inf):
        raise ValueError(f"depth_range must satisfy 0 < near < far, got {depth_range!r}")
    step = positive(step, "step")
    if min_views is None:
        min_views = -1
    elif (
        isinstance(min_views, bool)
        or int(min_views) != min_views
        or not (1 <= min_views < len(cameras))
    ):
        raise ValueError(f"min_views must be in [1, {len(cameras) - 1}], got {min_views!r}")
    lower = upper = None
    if workspace is not None:
        lower = as_array(workspace[0], "workspace lower corner", shape=(3,))
        upper = as_array(workspace[1], "workspace upper corner", shape=(3,))
        if np.any(upper <= lower):
            raise ValueError("workspace upper corner must exceed its lower corner")
    if int(max_samples) != max_samples or max_samples < 1:
        raise ValueError("max_samples must be a positive integer")
    if int(threads) != threads or threads < 0:
        raise ValueError("threads must be a non-negative integer")
    points, pixels, tested, exhausted = _core.reconstruct_local(
        [camera._native for camera in cameras],
        arrays,
        int(ref),
        near,
        far,
        step,
        int(min_views),
        lower,
        upper,
        int(max_samples),
        int(threads),
    )
    return LocalReconstruction(
        points=points, pixels=pixels, samples_tested=int(tested), budget_exhausted=bool(exhausted)
    )
