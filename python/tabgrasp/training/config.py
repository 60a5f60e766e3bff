"""Settings of the training runs: the cable segmenter's (:class:`TrainConfig`) and the pull
tab models' (:class:`PullTabTrainConfig`, :data:`SEGMENTER_DEFAULTS`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..models.cable_seg import ARCHITECTURES
from ..models.pulltab_nets import (
    KEYPOINT_ARCHITECTURES,
    SEGMENTER_ARCHITECTURES,
)

__all__ = ["PullTabTrainConfig", "SEGMENTER_DEFAULTS", "TrainConfig"]


@dataclass(frozen=True)
class TrainConfig:
    """Settings of one training run; the defaults produced the shipped weights.

    Attributes
    ----------
    architecture : str
        A name in :data:`tabgrasp.models.cable_seg.ARCHITECTURES`.
    n_scenes, poses_per_scene : int
        Training scenes and random rig poses per scene (2 images per pose).
    n_heldout_scenes, heldout_random_poses : int
        Held-out scenes; each is seen from the perception benchmark's 3 poses plus this many
        random ones.
    n_validation_scenes : int
        Validation scenes, rendered like the held-out ones (the same poses); the curve during
        training and any choice between runs use these, never the held-out scenes.
    steps, batch_size, crop_size : int
        Optimiser steps, crops per step, square crop side (pixels, a multiple of 32).
    learning_rate, weight_decay : float
        AdamW; the rate warms up linearly for ``warmup_steps`` and then follows a cosine to
        1 % of its peak.
    dark_cable_weight : float
        Extra binary cross-entropy weight of dark cable pixels (:data:`DARK_LEVEL`): each
        counts ``1 + dark_cable_weight`` times, so that the rare black-on-black cable
        pixels, most of the misses, are not drowned by the easy bright ones. 0 disables it.
    boundary_weight : float
        Extra binary cross-entropy weight of the pixels on either side of a cable edge
        (4-neighbourhood and diagonals), where many wrong pixels, missed or extra, lie.
        0 disables it.
    log_every : int
        Steps per point of the training curve (the mean loss over those steps).
    eval_every : int
        Steps between validation IoU checks on the first ``eval_images`` validation images.
    threads : int
        torch CPU threads, 1: a second thread speeds a step up only a little on a small
        machine, and helps at all only with ``OMP_WAIT_POLICY=PASSIVE`` (the CLI sets it);
        otherwise OpenMP's spinning makes two slower than one.
    """

    architecture: str = "unet_mnv3s"
    n_scenes: int = 100
    poses_per_scene: int = 4
    n_heldout_scenes: int = 10
    heldout_random_poses: int = 1
    n_validation_scenes: int = 20
    steps: int = 8000
    batch_size: int = 8
    crop_size: int = 192
    learning_rate: float = 2e-3
    weight_decay: float = 1e-4
    dark_cable_weight: float = 4.0
    boundary_weight: float = 0.0
    warmup_steps: int = 100
    log_every: int = 50
    eval_every: int = 1000
    eval_images: int = 16
    threads: int = 1

    def __post_init__(self) -> None:
        if self.architecture not in ARCHITECTURES:
            raise ValueError(f"architecture must be one of {sorted(ARCHITECTURES)}")
        for name in ("n_scenes", "poses_per_scene", "steps", "batch_size", "log_every"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"TrainConfig.{name} must be >= 1")
        if self.crop_size < 32 or self.crop_size % 32:
            raise ValueError("TrainConfig.crop_size must be a positive multiple of 32")
        if not (self.learning_rate > 0 and self.weight_decay >= 0 and self.threads >= 1):
            raise ValueError("TrainConfig: learning_rate > 0, weight_decay >= 0, threads >= 1")
        if not (self.dark_cable_weight >= 0 and self.boundary_weight >= 0):
            raise ValueError("TrainConfig: dark_cable_weight and boundary_weight must be >= 0")
        if self.n_validation_scenes < 0:
            raise ValueError("TrainConfig.n_validation_scenes must be >= 0")


@dataclass(frozen=True)
class PullTabTrainConfig:
    """Settings of one training run (defaults: the shipped key point model).

    Attributes
    ----------
    architecture : str
        A key point or segmenter architecture name (see :mod:`.pulltab_nets`).
    n_samples, n_heldout : int
        Training / held-out data set sizes.
    steps, batch_size : int
    learning_rate, weight_decay : float
        AdamW; linear warm-up over ``warmup_steps``, then a cosine to 1 % of the peak.
    centred_weight : float
        Sampling weight of a centred sample relative to another one.
    max_shift : int
        Shift augmentation, pixels.
    mask_jitter_px : int
        Key points only: the largest growth / shrinkage of the input mask.
    segmenter_mask_fraction : float
        Key points only: share of the samples whose input mask comes from the tab segmenter
        (``segmenter_weights``) instead of the jittered true mask; 0 turns it off.
    segmenter_weights : str or None
        Key points only: the segmenter weights file (None: the shipped one).
    dark_edge_weight : float
        Segmenter only: extra BCE weight of the dark pixels (brightest channel below
        :data:`~tabgrasp.training.common.DARK_LEVEL`) within ``DARK_EDGE_RADIUS_PX`` of the tab's
        outline, inside or out: each counts ``1 + dark_edge_weight`` times. That is where a
        black tab meets the black panel and where most of the segmenter's misses lay.
    log_every, eval_every, eval_samples : int
        Curve points; held-out checks every ``eval_every`` steps on ``eval_samples``
        samples (0: none during training).
    threads : int
        torch CPU threads.
    init_weights : str or None
        Fine-tuning: a weights file of ``architecture`` whose parameters the run starts from
        (None: a fresh initialisation from the seed), e.g. to teach a shipped model a wider
        range of rig poses in a fraction of a full run. A checkpoint resumes only with the
        same path and the same file (its hash); the record names the file's hash.
    """

    architecture: str = "heatmap_mnv3s"
    n_samples: int = 10000
    n_heldout: int = 2000
    steps: int = 10000
    batch_size: int = 32
    learning_rate: float = 2e-3
    weight_decay: float = 1e-4
    warmup_steps: int = 100
    centred_weight: float = 3.0
    max_shift: int = 8
    mask_jitter_px: int = 2
    segmenter_mask_fraction: float = 0.5
    segmenter_weights: str | None = None
    dark_edge_weight: float = 0.0
    log_every: int = 50
    eval_every: int = 1000
    eval_samples: int = 500
    threads: int = 2
    init_weights: str | None = None

    def __post_init__(self) -> None:
        known = {**KEYPOINT_ARCHITECTURES, **SEGMENTER_ARCHITECTURES}
        if self.architecture not in known:
            raise ValueError(f"architecture must be one of {sorted(known)}")
        for name in ("n_samples", "n_heldout", "steps", "batch_size", "log_every", "threads"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"PullTabTrainConfig.{name} must be >= 1")
        if not (math.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ValueError(
                f"PullTabTrainConfig.learning_rate (--learning-rate) must be a finite number "
                f"> 0, got {self.learning_rate!r}"
            )
        if not (self.weight_decay >= 0 and self.centred_weight > 0):
            raise ValueError("PullTabTrainConfig: weight_decay >= 0, centred_weight > 0")
        if self.max_shift < 0 or self.mask_jitter_px < 0 or self.eval_every < 0:
            raise ValueError("PullTabTrainConfig: max_shift, mask_jitter_px, eval_every >= 0")
        if not self.dark_edge_weight >= 0:
            raise ValueError("PullTabTrainConfig.dark_edge_weight must be >= 0")
        if not 0.0 <= self.segmenter_mask_fraction <= 1.0:
            raise ValueError("PullTabTrainConfig.segmenter_mask_fraction must be in [0, 1]")
        if self.init_weights is not None and not Path(self.init_weights).is_file():
            raise ValueError(f"PullTabTrainConfig.init_weights {self.init_weights} does not exist")

    @property
    def is_keypoints(self) -> bool:
        return self.architecture in KEYPOINT_ARCHITECTURES


# The shipped segmenter's base (the shipped file fine-tunes it: README). The thread count
# changes the order of float sums, so it is part of the recipe that reproduces it.
SEGMENTER_DEFAULTS = {
    "architecture": "promptseg_mnv3s",
    "steps": 12000,
    "batch_size": 24,
    "dark_edge_weight": 4.0,
    "threads": 2,
}
