"""Checks of segmentation prompts shared by the SAM adapter and our promptable segmenter."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def check_box(box: ArrayLike, width: int, height: int) -> np.ndarray:
    """A (4,) float box ``(u_min, v_min, u_max, v_max)`` that overlaps a W x H image."""
    box = np.asarray(box, dtype=np.float64)
    if box.shape != (4,) or not np.isfinite(box).all():
        raise ValueError(f"box must be 4 finite numbers (u_min, v_min, u_max, v_max), got {box}")
    if not (box[0] < box[2] and box[1] < box[3]):
        raise ValueError(f"box corners are not ordered: {box}")
    if box[2] < 0 or box[3] < 0 or box[0] > width - 1 or box[1] > height - 1:
        raise ValueError(f"box {box} lies outside the {width} x {height} image")
    return box
