"""torch ``Dataset`` over a pull tab data set directory, with key-point-consistent augmentation.

The only module of :mod:`tabgrasp.datasets` that imports torch. Samples are read lazily: the
manifest at construction, a shard when one of its samples is first asked for (a few recent
shards stay cached; shuffled training over many shards reads each shard about
``len / cache_shards`` times per epoch - sort indices by shard, or raise ``cache_shards``,
to avoid that).

Augmentation (training only, :class:`Augmentation`), in this order:

1. shift: the crop's content moves by a random whole number of pixels (uncovered pixels
   black, mask off); key points, prompt box and prompt points move by exactly the same
   amount, so they stay on the same image content (a random re-crop);
2. horizontal flip: ``u -> S - 1 - u``; k1 <-> k2 and k3 <-> k4 swap so that k1, k3 stay on
   the image-left side;
3. colour jitter: brightness, contrast, saturation and per-channel gains;
4. occlusion patches: random rectangles of random colour; the mask is cleared under them
   and key points under them are marked not visible;
5. Gaussian pixel noise.

Every random draw comes from ``numpy.random.default_rng([seed, epoch, index])``: the same
seed, epoch and index give the same sample in any worker.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from .pulltab_format import read_manifest, read_shard

__all__ = ["Augmentation", "PullTabDataset", "augment_sample", "shift_sample", "flip_sample"]

_FLIP_ORDER = np.array([1, 0, 3, 2, 4])  # k1 <-> k2, k3 <-> k4, k5 stays
_LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)
_MAX_OCCLUSIONS = 8


@dataclass(frozen=True)
class Augmentation:
    """Ranges of the training augmentation (see the module docstring).

    Attributes
    ----------
    max_shift : int
        Largest shift in pixels along each axis.
    flip_probability : float
    brightness, contrast, saturation : float
        Each factor is drawn from ``[1 - x, 1 + x]``.
    channel_gain : float
        Per-channel gains from ``[1 - x, 1 + x]``.
    occlusion_probability : float
        Chance of at least one patch; then 1..``max_occlusions`` patches.
    max_occlusions : int
    occlusion_size : (float, float)
        Patch side as a fraction of the crop side.
    noise_std : float
        Largest Gaussian noise std (image in [0, 1]); drawn from ``[0, x]``.
    """

    max_shift: int = 16
    flip_probability: float = 0.5
    brightness: float = 0.3
    contrast: float = 0.3
    saturation: float = 0.3
    channel_gain: float = 0.1
    occlusion_probability: float = 0.5
    max_occlusions: int = 2
    occlusion_size: tuple[float, float] = (0.05, 0.25)
    noise_std: float = 0.03

    def __post_init__(self) -> None:
        if isinstance(self.max_shift, bool) or not isinstance(self.max_shift, int):
            raise ValueError("Augmentation.max_shift must be an int")
        if self.max_shift < 0:
            raise ValueError("Augmentation.max_shift must be >= 0")
        if not (
            isinstance(self.max_occlusions, int) and 1 <= self.max_occlusions <= _MAX_OCCLUSIONS
        ):
            raise ValueError(f"Augmentation.max_occlusions must be in [1, {_MAX_OCCLUSIONS}]")
        for name in ("flip_probability", "occlusion_probability"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"Augmentation.{name} must be in [0, 1]")
        for name in ("brightness", "contrast", "saturation", "channel_gain"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"Augmentation.{name} must be in [0, 1)")
        low, high = self.occlusion_size
        if not 0.0 < low <= high <= 1.0:
            raise ValueError("Augmentation.occlusion_size must satisfy 0 < low <= high <= 1")
        if not (math.isfinite(self.noise_std) and self.noise_std >= 0.0):
            raise ValueError("Augmentation.noise_std must be >= 0")


# ====================================================================== augmentation (numpy)
def shift_sample(sample: dict, du: int, dv: int) -> dict:
    """Move the crop's content by (du, dv) whole pixels; geometry moves exactly the same.

    Parameters
    ----------
    sample : dict
        ``image`` (S, S, 3) float32, ``mask`` (S, S) bool, ``keypoints`` (5, 2),
        ``visible`` (5,), ``prompt_box`` (4,), ``prompt_points`` (P, 2).
    du, dv : int
        Shift right / down in pixels.

    Returns
    -------
    dict
        A new sample; pixels shifted in from outside are 0 (mask False); key points that
        leave the crop are marked not visible. Geometry is float64, so the shift is exact.
    """
    size = sample["image"].shape[0]
    du, dv = int(du), int(dv)
    image = np.zeros_like(sample["image"])
    mask = np.zeros_like(sample["mask"])
    src_u = slice(max(0, -du), min(size, size - du))
    dst_u = slice(max(0, du), min(size, size + du))
    src_v = slice(max(0, -dv), min(size, size - dv))
    dst_v = slice(max(0, dv), min(size, size + dv))
    image[dst_v, dst_u] = sample["image"][src_v, src_u]
    mask[dst_v, dst_u] = sample["mask"][src_v, src_u]
    offset = np.array([du, dv], dtype=np.float64)
    keypoints = sample["keypoints"].astype(np.float64) + offset
    inside = ((keypoints >= 0) & (keypoints <= size - 1)).all(axis=1)
    return {
        **sample,
        "image": image,
        "mask": mask,
        "keypoints": keypoints,
        "visible": sample["visible"] & inside,
        "prompt_box": sample["prompt_box"].astype(np.float64) + np.tile(offset, 2),
        "prompt_points": sample["prompt_points"].astype(np.float64) + offset,
    }


def flip_sample(sample: dict) -> dict:
    """Mirror left-right: ``u -> S - 1 - u``; k1 <-> k2 and k3 <-> k4 swap names.

    Geometry is float64, so flipping twice gives the sample back exactly.
    """
    size = sample["image"].shape[0]
    keypoints = sample["keypoints"][_FLIP_ORDER].astype(np.float64)
    keypoints[:, 0] = size - 1 - keypoints[:, 0]
    box = sample["prompt_box"].astype(np.float64)
    points = sample["prompt_points"].astype(np.float64)
    points[:, 0] = size - 1 - points[:, 0]
    return {
        **sample,
        "image": sample["image"][:, ::-1].copy(),
        "mask": sample["mask"][:, ::-1].copy(),
        "keypoints": keypoints,
        "visible": sample["visible"][_FLIP_ORDER].copy(),
        "prompt_box": np.array([size - 1 - box[2], box[1], size - 1 - box[0], box[3]]),
        "prompt_points": points,
    }


def _jitter_colours(image: np.ndarray, rng: np.random.Generator, aug: Augmentation) -> np.ndarray:
    brightness = rng.uniform(1.0 - aug.brightness, 1.0 + aug.brightness)
    contrast = rng.uniform(1.0 - aug.contrast, 1.0 + aug.contrast)
    saturation = rng.uniform(1.0 - aug.saturation, 1.0 + aug.saturation)
    gains = rng.uniform(1.0 - aug.channel_gain, 1.0 + aug.channel_gain, size=3)
    image = image * np.float32(brightness)
    mean = image.mean()
    image = (image - mean) * np.float32(contrast) + mean
    grey = (image @ _LUMA)[..., None]
    image = (image - grey) * np.float32(saturation) + grey
    return np.clip(image * gains.astype(np.float32), 0.0, 1.0)


def _occlude(sample: dict, rng: np.random.Generator, aug: Augmentation) -> dict:
    size = sample["image"].shape[0]
    image, mask = sample["image"].copy(), sample["mask"].copy()
    visible = sample["visible"].copy()
    low, high = aug.occlusion_size
    for _ in range(int(rng.integers(1, aug.max_occlusions + 1))):
        width, height = (int(round(rng.uniform(low, high) * size)) for _ in range(2))
        width, height = max(width, 1), max(height, 1)
        u0, v0 = int(rng.integers(0, size - width + 1)), int(rng.integers(0, size - height + 1))
        image[v0 : v0 + height, u0 : u0 + width] = rng.uniform(0.0, 1.0, size=3)
        mask[v0 : v0 + height, u0 : u0 + width] = False
        u, v = np.rint(sample["keypoints"]).T
        covered = (u >= u0) & (u < u0 + width) & (v >= v0) & (v < v0 + height)
        visible &= ~covered
    return {**sample, "image": image, "mask": mask, "visible": visible}


def augment_sample(sample: dict, rng: np.random.Generator, aug: Augmentation) -> dict:
    """Apply the training augmentation to a float sample (see the module docstring)."""
    if aug.max_shift:
        du, dv = rng.integers(-aug.max_shift, aug.max_shift + 1, size=2)
        sample = shift_sample(sample, du, dv)
    if rng.uniform() < aug.flip_probability:
        sample = flip_sample(sample)
    sample = {**sample, "image": _jitter_colours(sample["image"], rng, aug)}
    if rng.uniform() < aug.occlusion_probability:
        sample = _occlude(sample, rng, aug)
    std = rng.uniform(0.0, aug.noise_std)
    noise = rng.normal(0.0, std, size=sample["image"].shape).astype(np.float32)
    return {**sample, "image": np.clip(sample["image"] + noise, 0.0, 1.0)}


# ====================================================================== the Dataset
class PullTabDataset(torch.utils.data.Dataset):
    """The samples of a pull tab data set directory, as tensors.

    Parameters
    ----------
    root : str or Path
        Directory written by :func:`tabgrasp.datasets.generate_pulltab_dataset`.
    augment : bool or Augmentation
        False: the samples exactly as written. True: the default :class:`Augmentation`.
    seed : int
        Seed of the augmentation draws.
    cache_shards : int
        Shards kept in memory (>= 1).

    Items are dicts of tensors, S the crop size:

    * ``image`` (3, S, S) float32 in [0, 1] (the stored uint8 / 255 without augmentation)
    * ``mask`` (S, S) bool
    * ``keypoints`` (5, 2) float32, crop pixels (u, v); ``visible`` (5,) bool
    * ``prompt_box`` (4,) float32; ``prompt_points`` (P, 2) float32; ``prompt_labels`` (P,)
      int64
    * ``index`` int64 (the sample's index in the data set)
    """

    def __init__(
        self,
        root: str | Path,
        augment: bool | Augmentation = False,
        seed: int = 0,
        cache_shards: int = 4,
    ) -> None:
        self.root = Path(root)
        self.manifest = read_manifest(self.root)
        if isinstance(augment, bool):
            self.augmentation = Augmentation() if augment else None
        elif isinstance(augment, Augmentation):
            self.augmentation = augment
        else:
            raise ValueError("augment must be a bool or an Augmentation")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"seed must be a non-negative int, got {seed!r}")
        if isinstance(cache_shards, bool) or not isinstance(cache_shards, int) or cache_shards < 1:
            raise ValueError("cache_shards must be a positive int")
        self.seed = seed
        self.epoch = 0
        self._cache_size = cache_shards
        self._cache: OrderedDict[int, dict] = OrderedDict()
        counts = [int(s["n_samples"]) for s in self.manifest["shards"]]
        self._shard_starts = np.concatenate([[0], np.cumsum(counts)])

    def __len__(self) -> int:
        return int(self.manifest["n_samples"])

    def set_epoch(self, epoch: int) -> None:
        """Draw new augmentations (the draws are keyed by seed, epoch and index)."""
        self.epoch = int(epoch)

    def _shard(self, number: int) -> dict:
        if number in self._cache:
            self._cache.move_to_end(number)
            return self._cache[number]
        arrays = read_shard(self.root, self.manifest["shards"][number]["file"])
        self._cache[number] = arrays
        while len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return arrays

    def raw(self, index: int) -> dict:
        """Every stored array of one sample (numpy, as written, no augmentation)."""
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise ValueError(f"index must be an int, got {index!r}")
        if not -len(self) <= index < len(self):
            raise IndexError(f"index {index} out of range for {len(self)} samples")
        index = int(index) % len(self)
        number = int(np.searchsorted(self._shard_starts, index, side="right")) - 1
        arrays = self._shard(number)
        row = index - int(self._shard_starts[number])
        return {name: values[row] for name, values in arrays.items()}

    def __getitem__(self, index: int) -> dict:
        raw = self.raw(index)
        sample = {
            "image": raw["image"].astype(np.float32) / np.float32(255.0),
            "mask": raw["mask"],
            "keypoints": raw["keypoints"],
            "visible": raw["visible"],
            "prompt_box": raw["prompt_box"],
            "prompt_points": raw["prompt_points"],
        }
        if self.augmentation is not None:
            rng = np.random.default_rng([self.seed, self.epoch, int(index) % len(self)])
            sample = augment_sample(sample, rng, self.augmentation)
        return {
            "image": torch.from_numpy(np.ascontiguousarray(sample["image"].transpose(2, 0, 1))),
            "mask": torch.from_numpy(np.ascontiguousarray(sample["mask"])),
            "keypoints": torch.from_numpy(np.asarray(sample["keypoints"], dtype=np.float32)),
            "visible": torch.from_numpy(np.asarray(sample["visible"], dtype=bool)),
            "prompt_box": torch.from_numpy(np.asarray(sample["prompt_box"], dtype=np.float32)),
            "prompt_points": torch.from_numpy(
                np.asarray(sample["prompt_points"], dtype=np.float32)
            ),
            "prompt_labels": torch.from_numpy(raw["prompt_labels"].astype(np.int64)),
            "index": torch.tensor(int(index) % len(self), dtype=torch.int64),
        }
