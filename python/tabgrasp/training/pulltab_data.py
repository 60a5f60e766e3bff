"""The pull tab training data in memory and the batches drawn from it.

Two data sets written by :func:`tabgrasp.datasets.generate_pulltab_dataset` (generated into a
cache directory when missing, :func:`ensure_dataset`) are held in memory
(:class:`PullTabArrays`; 10k samples: about 1 GB).

Batches
-------
Samples are drawn with replacement, a sample the pose was taken in front of (``centred``,
about 13 % of the data set: what the robot sees when it looks at a tab) ``centred_weight``
times as often as the others. Each gets the data set's augmentation
(:func:`tabgrasp.datasets.pulltab_dataset.augment_sample`: shift, flip, colour jitter,
occlusions, noise) with its own generator ``default_rng([seed, step, slot])``.

* Key points: the network reads RGB + a mask in the prompt box's ROI. For a fraction
  ``segmenter_mask_fraction`` of the samples that mask is what the shipped tab segmenter
  answers to the sample's prompt (first or noisy refined, as below) on the augmented
  image (:func:`segmenter_masks`): the masks the network gets at detection time, with their
  typical errors (ends cut short, a neighbour's edge), which it learns to see past. For the
  others it is the ground-truth mask grown or shrunk by up to 2 px (:func:`jitter_masks`).
* Segmentation: half the samples carry the data set's first prompt (box and the nominal
  background point), half the refined prompt of
  :func:`tabgrasp.perception.prompts.refined_prompt` computed from the true key points plus
  Gaussian noise of 0-3 px (what a first detection gives; :func:`training_prompts`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from ..datasets.pulltab_dataset import Augmentation, augment_sample
from ..datasets.pulltab_format import read_manifest, read_shard
from ..perception.prompts import refined_prompt
from .config import PullTabTrainConfig

__all__ = [
    "BATCH_TAG",
    "PullTabArrays",
    "default_data_dir",
    "draw_batch",
    "ensure_dataset",
    "jitter_masks",
    "segmenter_masks",
    "stack_samples",
    "training_prompts",
]

_FIELDS = (
    "image",
    "mask",
    "keypoints",
    "prompt_box",
    "prompt_points",
    "visible",
    "centred",
    "port",
)


BATCH_TAG = 0x6B707473  # "kpts": keys the batch draws
_REFINED_NOISE_PX = 3.0


def default_data_dir() -> Path:
    """``$XDG_CACHE_HOME/tabgrasp/pulltabs`` (``~/.cache/tabgrasp/pulltabs``)."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "tabgrasp" / "pulltabs"


def ensure_dataset(root: str | Path, n: int, seed: int, progress: bool = True) -> Path:
    """A data set of ``n`` samples and ``seed`` at ``root``, generated if missing.

    Raises
    ------
    ValueError
        ``root`` holds a data set of another size or seed.
    """
    root = Path(root)
    if (root / "manifest.json").is_file():
        manifest = read_manifest(root)
        if (manifest["n_samples"], manifest["seed"]) != (n, seed):
            raise ValueError(
                f"{root} holds {manifest['n_samples']} samples of seed {manifest['seed']}, "
                f"not {n} of seed {seed}"
            )
        return root
    from ..datasets import generate_pulltab_dataset  # renders: imports the simulator

    generate_pulltab_dataset(n, seed, root, progress=progress)
    return root


@dataclass
class PullTabArrays:
    """The arrays of a whole data set in memory (fields: :mod:`tabgrasp.datasets.pulltab_format`).

    Attributes
    ----------
    image : (N, S, S, 3) uint8
    mask : (N, S, S) bool
    keypoints : (N, 5, 2) float32
    prompt_box : (N, 4) float32
    prompt_points : (N, 1, 2) float32
    visible : (N, 5) bool
    centred : (N,) bool
    port : (N,) int16
        The tab's port (column of the switch's top row).
    manifest : dict
    """

    image: np.ndarray
    mask: np.ndarray
    keypoints: np.ndarray
    prompt_box: np.ndarray
    prompt_points: np.ndarray
    visible: np.ndarray
    centred: np.ndarray
    port: np.ndarray
    manifest: dict

    @classmethod
    def load(cls, root: str | Path, limit: int | None = None) -> PullTabArrays:
        """Read every shard of ``root`` (or the first ``limit`` samples)."""
        manifest = read_manifest(root)
        parts: dict[str, list[np.ndarray]] = {name: [] for name in _FIELDS}
        count = 0
        for shard in manifest["shards"]:
            if limit is not None and count >= limit:
                break
            arrays = read_shard(root, shard["file"], _FIELDS)
            for name in _FIELDS:
                parts[name].append(arrays[name])
            count += int(shard["n_samples"])
        stacked = {name: np.concatenate(parts[name])[:limit] for name in _FIELDS}
        return cls(**stacked, manifest=manifest)

    def __len__(self) -> int:
        return len(self.image)

    def sample(self, index: int) -> dict:
        """One sample as :func:`augment_sample` takes it (float image in [0, 1])."""
        return {
            "image": self.image[index].astype(np.float32) / np.float32(255.0),
            "mask": self.mask[index],
            "keypoints": self.keypoints[index].astype(np.float64),
            "visible": self.visible[index],
            "prompt_box": self.prompt_box[index].astype(np.float64),
            "prompt_points": self.prompt_points[index].astype(np.float64),
        }


def stack_samples(samples: list[dict]) -> dict[str, torch.Tensor]:
    images = np.stack([s["image"] for s in samples]).transpose(0, 3, 1, 2)
    return {
        "image": torch.from_numpy(np.ascontiguousarray(images, dtype=np.float32)),
        "mask": torch.from_numpy(np.stack([s["mask"] for s in samples])),
        "keypoints": torch.from_numpy(np.stack([s["keypoints"] for s in samples])).float(),
        "prompt_box": torch.from_numpy(np.stack([s["prompt_box"] for s in samples])).float(),
        "prompt_points": torch.from_numpy(np.stack([s["prompt_points"] for s in samples])).float(),
    }


def draw_batch(
    data: PullTabArrays, config: PullTabTrainConfig, seed: int, step: int
) -> tuple[list[dict], np.ndarray]:
    """Augmented samples of one training step (see the module docstring).

    Returns
    -------
    samples : list of dict
        ``batch_size`` augmented samples.
    indices : (batch_size,) int array
        Their data set indices.
    """
    weights = np.where(data.centred, config.centred_weight, 1.0)
    rng = np.random.default_rng([BATCH_TAG, seed, step])
    indices = rng.choice(len(data), size=config.batch_size, p=weights / weights.sum())
    augmentation = Augmentation(max_shift=config.max_shift)
    samples = [
        augment_sample(data.sample(int(i)), np.random.default_rng([seed, step, slot]), augmentation)
        for slot, i in enumerate(indices)
    ]
    return samples, indices


def jitter_masks(masks: torch.Tensor, radii: torch.Tensor) -> torch.Tensor:
    """Grow (radius > 0) or shrink (< 0) each mask by ``|radius|`` pixels (square element).

    Parameters
    ----------
    masks : (B, S, S) bool tensor
    radii : (B,) int tensor

    Returns
    -------
    (B, S, S) bool tensor
    """
    out = masks.clone()
    x = masks.float()[:, None]
    largest = int(radii.abs().max()) if len(radii) else 0
    for radius in range(1, largest + 1):
        size = 2 * radius + 1
        grown = F.max_pool2d(x, size, stride=1, padding=radius)[:, 0] > 0.5
        shrunk = -F.max_pool2d(-x, size, stride=1, padding=radius)[:, 0] > 0.5
        out = torch.where((radii == radius)[:, None, None], grown, out)
        out = torch.where((radii == -radius)[:, None, None], shrunk, out)
    return out


def training_prompts(
    samples: list[dict], seed: int, step: int
) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """Per sample the first or (half the time) a refined prompt from noisy true key points.

    Returns
    -------
    boxes : (B, 4) array
    points : list of (P, 2) arrays
    labels : list of (P,) arrays
    """
    rng = np.random.default_rng([BATCH_TAG, seed, step, 1])
    boxes, points, labels = [], [], []
    for sample in samples:
        box = np.asarray(sample["prompt_box"], dtype=np.float64)
        if rng.uniform() < 0.5:
            points.append(np.asarray(sample["prompt_points"], dtype=np.float64))
            labels.append(np.zeros(len(points[-1]), dtype=np.int64))
        else:
            noise = rng.normal(0.0, rng.uniform(0.0, _REFINED_NOISE_PX), size=(5, 2))
            prompt = refined_prompt(box, np.asarray(sample["keypoints"]) + noise)
            points.append(prompt.points)
            labels.append(prompt.labels)
        boxes.append(box)
    return np.array(boxes), points, labels


def segmenter_masks(segmenter, samples: list[dict], seed: int, step: int) -> torch.Tensor:
    """The segmenter's masks of augmented samples, prompted as in :func:`training_prompts`.

    Returns
    -------
    (B, S, S) bool tensor
    """
    boxes, points, labels = training_prompts(samples, seed, step)
    images = np.stack([s["image"] for s in samples])
    images = np.clip(np.rint(images * 255.0), 0, 255).astype(np.uint8)
    return torch.from_numpy(segmenter.segment_batch(images, boxes, points, labels))
