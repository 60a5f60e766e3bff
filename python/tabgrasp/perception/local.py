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
    colours: Sequence[ArrayLike] | None = None,
    colour_tolerance: float = 60.0,
    min_colour_views: int | None = None,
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
    colours : sequence of array_like, each shape (H_v, W_v, 3) uint8, optional
        The RGB images behind the masks. With them a sample must also look like the
        reference pixel (RGB distance <= ``colour_tolerance``) in ``min_colour_views`` other
        views: where the rays of two differently coloured cables meet, no phantom point is
        made. A vote, not all views, because a cable hidden in one view by another cable
        still lies inside that view's mask but shows the other cable's colour.
    colour_tolerance : float
        RGB distance on the 0-255 scale (60: shading and blended edge pixels pass).
    min_colour_views : int, optional
        Default with ``colours``: a majority of the other views, ``(V - 1) // 2 + 1``.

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
    colour_images, min_colour_views = _colour_inputs(
        cameras, colours, colour_tolerance, min_colour_views
    )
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
        colour_images,
        float(colour_tolerance),
        min_colour_views,
    )
    return LocalReconstruction(
        points=points, pixels=pixels, samples_tested=int(tested), budget_exhausted=bool(exhausted)
    )


def _colour_inputs(
    cameras: list[Camera],
    colours: Sequence[ArrayLike] | None,
    tolerance: float,
    min_views: int | None,
) -> tuple[list[np.ndarray], int]:
    """Validated (H, W, 3) uint8 images and the vote count (0 = no colour test)."""
    if colours is None:
        if min_views is not None:
            raise ValueError("min_colour_views needs colours")
        return [], 0
    colours = list(colours)
    if len(colours) != len(cameras):
        raise ValueError(f"got {len(colours)} colour images for {len(cameras)} cameras")
    images = []
    for index, (camera, image) in enumerate(zip(cameras, colours)):
        array = np.asarray(image)
        if array.shape != (camera.height, camera.width, 3) or array.dtype != np.uint8:
            raise ValueError(
                f"colours[{index}] must be uint8 of shape {(camera.height, camera.width, 3)}, "
                f"got {array.dtype} {array.shape}"
            )
        images.append(np.ascontiguousarray(array))
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"colour_tolerance must be >= 0, got {tolerance!r}")
    others = len(cameras) - 1
    if min_views is None:
        min_views = others // 2 + 1
    if isinstance(min_views, bool) or int(min_views) != min_views or not 1 <= min_views <= others:
        raise ValueError(f"min_colour_views must be in [1, {others}], got {min_views!r}")
    return images, int(min_views)
