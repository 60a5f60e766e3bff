"""What the cable segmenter's and the pull tab models' trainings share.

One deterministic torch context, one learning-rate schedule, one mask IoU and one way to
apply command-line overrides, so that :mod:`.cable_segmenter` and the pull tab trainings
(:mod:`.pulltab_fit`, :mod:`.pulltab_runs`) cannot drift apart where they mean the same thing.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import replace
from typing import TypeVar

import numpy as np
import torch

__all__ = ["DARK_LEVEL", "deterministic_torch", "mask_iou", "warmup_cosine", "with_overrides"]

Config = TypeVar("Config")

# A pixel is "dark" when its brightest channel (uint8 RGB, as the network sees the crop) is
# below this: black cables or tabs on the dark panel or the black background, where most of
# a segmenter's misses lie.
DARK_LEVEL = 50


@contextmanager
def deterministic_torch(threads: int):
    """Fixed thread count and deterministic kernels for the duration of a run."""
    previous_threads = torch.get_num_threads()
    previous_deterministic = torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True, warn_only=True)
    try:
        yield
    finally:
        torch.set_num_threads(previous_threads)
        torch.use_deterministic_algorithms(previous_deterministic)


def warmup_cosine(warmup_steps: int, steps: int) -> Callable[[int], float]:
    """Learning-rate factor per step: linear warm-up, then a cosine down to 1 % of the peak
    at ``steps`` (for ``torch.optim.lr_scheduler.LambdaLR``)."""

    def factor(step: int) -> float:
        if step < warmup_steps:
            return (step + 1) / warmup_steps
        progress = (step - warmup_steps) / max(1, steps - warmup_steps)
        return 0.01 + 0.99 * 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))

    return factor


def mask_iou(predicted: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per-image intersection over union of ``(N, H, W)`` bool masks; 1 where both are empty."""
    predicted, truth = np.asarray(predicted, bool), np.asarray(truth, bool)
    if predicted.shape != truth.shape or predicted.ndim != 3:
        raise ValueError("predicted and truth must be (N, H, W) masks of one shape")
    intersection = (predicted & truth).sum(axis=(1, 2))
    union = (predicted | truth).sum(axis=(1, 2))
    return np.where(union > 0, intersection / np.maximum(union, 1), 1.0)


def with_overrides(config: Config, **overrides) -> Config:
    """``config`` (a dataclass) with the given fields replaced; None values are ignored."""
    return replace(config, **{k: v for k, v in overrides.items() if v is not None})
