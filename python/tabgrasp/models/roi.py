"""The region of interest of a pull tab: a square around the prompt box, resampled to R x R.

Why resample: in a 160 x 160 crop seen from 0.2 m the whole expected tab region (the prompt
box) is only about 45 px across and the tab itself about 40 x 15 px. MobileNetV3's first
layer already halves the resolution and its last stage is at stride 32, so on the raw crop
the tab would fall into one or two feature cells. Magnifying the box to ``R`` pixels
(about 2.7x at 0.2 m) also normalises the scale over working distances 0.15-0.3 m.

Geometry (pixel centres at integer coordinates, docs/design.md section 3). The ROI of a box
``(u0, v0, u1, v1)`` is the square of side ``ROI_MARGIN * max(u1 - u0, v1 - v0)`` (crop
pixels) centred on the box centre ``c``. With ``scale = R / side`` (ROI pixels per crop
pixel) and ``origin = c - (R - 1) / 2 / scale``, ROI pixel ``j`` (column or row) lies at
crop coordinate ``origin + j / scale``; back: ``j = (u - origin) * scale``. Both directions
use bilinear sampling (:func:`torch.nn.functional.grid_sample`), outside is zero.
"""

from __future__ import annotations

import torch
from torch.nn import functional as F

__all__ = [
    "ROI_MARGIN",
    "ROI_SIZE",
    "crop_to_roi",
    "roi_from_boxes",
    "roi_to_crop",
    "sample_from_roi",
    "sample_to_roi",
]

ROI_SIZE = 128
ROI_MARGIN = 1.15  # the box already holds every tab; the margin keeps its edge off the border
_MIN_SIDE = 4.0  # crop pixels: a degenerate box still gives a finite scale


def roi_from_boxes(
    boxes: torch.Tensor, size: int = ROI_SIZE, margin: float = ROI_MARGIN
) -> tuple[torch.Tensor, torch.Tensor]:
    """Origin and scale of the ROI of each prompt box.

    Parameters
    ----------
    boxes : (B, 4) tensor
        ``(u0, v0, u1, v1)`` in crop pixels.
    size : int
        ROI side R in pixels.
    margin : float
        ROI side / the box's longer side.

    Returns
    -------
    origin : (B, 2) tensor
        Crop coordinates (u, v) of ROI pixel (0, 0).
    scale : (B,) tensor
        ROI pixels per crop pixel.
    """
    boxes = boxes.to(torch.float32)
    centre = 0.5 * (boxes[:, :2] + boxes[:, 2:])
    side = margin * (boxes[:, 2:] - boxes[:, :2]).amax(dim=1).clamp_min(_MIN_SIDE)
    scale = size / side
    origin = centre - 0.5 * (size - 1) / scale[:, None]
    return origin, scale


def crop_to_roi(points: torch.Tensor, origin: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """(B, P, 2) crop pixels -> ROI pixels."""
    return (points - origin[:, None]) * scale[:, None, None]


def roi_to_crop(points: torch.Tensor, origin: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """(B, P, 2) ROI pixels -> crop pixels."""
    return origin[:, None] + points / scale[:, None, None]


def _normalised(coordinates: torch.Tensor, extent: int) -> torch.Tensor:
    # grid_sample with align_corners=False: pixel centre k of an extent-n axis is (2k+1)/n - 1.
    return (2.0 * coordinates + 1.0) / extent - 1.0


def sample_to_roi(
    crops: torch.Tensor, origin: torch.Tensor, scale: torch.Tensor, size: int = ROI_SIZE
) -> torch.Tensor:
    """Resample crops into their ROIs.

    Parameters
    ----------
    crops : (B, C, S, S) float tensor
    origin : (B, 2) tensor
    scale : (B,) tensor

    Returns
    -------
    (B, C, R, R) tensor
        Bilinear samples; zero where the ROI leaves the crop.
    """
    steps = torch.arange(size, dtype=torch.float32)
    u = origin[:, 0, None] + steps[None] / scale[:, None]  # (B, R)
    v = origin[:, 1, None] + steps[None] / scale[:, None]
    height, width = crops.shape[-2:]
    grid = torch.stack(
        torch.broadcast_tensors(
            _normalised(u, width)[:, None, :], _normalised(v, height)[:, :, None]
        ),
        dim=-1,
    )
    return F.grid_sample(crops, grid, mode="bilinear", padding_mode="zeros", align_corners=False)


def sample_from_roi(
    roi_maps: torch.Tensor,
    origin: torch.Tensor,
    scale: torch.Tensor,
    width: int,
    height: int | None = None,
) -> torch.Tensor:
    """Resample ROI maps back onto the image grid (the inverse of :func:`sample_to_roi`).

    Parameters
    ----------
    roi_maps : (B, C, R, R) float tensor
    origin : (B, 2) tensor
    scale : (B,) tensor
    width, height : int
        Size of the image (or crop) grid; ``height`` defaults to ``width``.

    Returns
    -------
    (B, C, height, width) tensor
        Zero outside the ROI.
    """
    height = width if height is None else height
    size = roi_maps.shape[-1]
    j = (torch.arange(width, dtype=torch.float32)[None] - origin[:, 0, None]) * scale[:, None]
    i = (torch.arange(height, dtype=torch.float32)[None] - origin[:, 1, None]) * scale[:, None]
    grid = torch.stack(
        torch.broadcast_tensors(_normalised(j, size)[:, None, :], _normalised(i, size)[:, :, None]),
        dim=-1,
    )
    return F.grid_sample(roi_maps, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
