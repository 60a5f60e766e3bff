"""Training of the pull tab models on the synthetic pull tab data set.

``tabgrasp train keypoints`` (:func:`train_keypoint_model`) and ``tabgrasp train pulltab-seg``
(:func:`train_pulltab_segmenter`) read two data sets written by
:func:`tabgrasp.data.generate_pulltab_dataset` (generated into a cache directory when
missing): a training set (``n`` samples, seed ``S``) and a held-out set (``n_heldout``
samples, seed ``S + 1``: other scenes). Both are held in memory (10k samples: about 1 GB).

Batches
-------
Samples are drawn with replacement, a sample the pose was taken in front of (``centred``,
about 13 % of the data set: what the robot sees when it looks at a tab) ``centred_weight``
times as often as the others. Each gets the data set's augmentation
(:func:`tabgrasp.data.dataset.augment_sample`: shift, flip, colour jitter, occlusions,
noise) with its own generator ``default_rng([seed, step, slot])``.

* Key points: the network reads RGB + a mask in the prompt box's ROI. For a fraction
  ``segmenter_mask_fraction`` of the samples that mask is what the shipped tab segmenter
  answers to the sample's prompt (first or noisy refined, as below) on the augmented
  image: the masks the network gets at detection time, with their typical errors (ends
  cut short, a neighbour's edge), which it learns to see past. For the others it is the
  ground-truth mask grown or shrunk by up to 2 px. The loss is the L1 distance in crop
  pixels over the key points that stayed inside the crop.
* Segmentation: half the samples carry the data set's first prompt (box and the nominal
  background point), half the refined prompt of :func:`tabgrasp.data.refined_prompt`
  computed from the true key points plus Gaussian noise of 0-3 px (what a first detection
  gives). The loss is BCE + soft Dice against the true mask in the ROI, the BCE weighting the
  dark pixels at the tab's outline ``1 + dark_edge_weight`` times (:func:`dark_edge_weights`).

Determinism: ``torch.manual_seed(seed)`` initialises the network, every draw above is keyed by
the seed, training runs in one process with deterministic kernels and a fixed thread count:
the same seed, data and machine reproduce the weights.

Stopping and resuming (``--checkpoint PATH --stop-after-minutes M``): a run longer than the
time at hand writes its state (network, optimiser, schedule, curves, time spent) to the
checkpoint every ``CHECKPOINT_EVERY`` steps and when the time is up, and the same command
run again resumes from it. Since every batch is keyed by (seed, step), the resumed run ends
with the weights of one that never stopped (a test checks this exactly). A checkpoint
written with other settings is refused, not overwritten.
"""

from __future__ import annotations

import functools
import json
import math
import numbers
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from .._environment import describe_environment
from ..datasets.pulltab_dataset import Augmentation, augment_sample
from ..datasets.pulltab_format import DATASET_VERSION, read_manifest, read_shard
from ..perception.prompts import refined_prompt
from ..switch import is_edge_port
from .keypoints import KeypointDetector, keypoint_inputs
from .pulltab_nets import (
    KEYPOINT_ARCHITECTURES,
    SEGMENTER_ARCHITECTURES,
    build_keypoint_network,
    build_segmenter_network,
)
from .pulltab_seg import PullTabSegmenter, segmenter_inputs
from .roi import sample_to_roi
from .training import DARK_LEVEL, deterministic_torch, mask_iou, warmup_cosine

__all__ = [
    "DARK_EDGE_RADIUS_PX",
    "PullTabArrays",
    "PullTabTrainConfig",
    "dark_edge_weights",
    "default_data_dir",
    "default_data_dirs",
    "ensure_dataset",
    "evaluate_keypoints",
    "evaluate_segmenter",
    "first_prompt_masks",
    "fit_keypoints",
    "fit_segmenter",
    "train_keypoint_model",
    "train_pulltab_segmenter",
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
_BATCH_TAG = 0x6B707473  # "kpts": keys the batch draws
_REFINED_NOISE_PX = 3.0
# Crop pixels either side of the tab's outline that dark_edge_weight reaches (the misses of
# the first shipped segmenter on black tabs lay within a few pixels of the outline).
DARK_EDGE_RADIUS_PX = 3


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
    edge_port_weight : float
        Sampling weight factor of a sample at the three ports at either end of the row
        (times ``centred_weight`` for a centred one). The planning loop's targets lie
        uniformly along the row, a third of them there, where the other ports' cables sweep
        across the tabs; a data set's samples cluster in the middle (15 % at the edges).
        1 draws the batches of before.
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
        :data:`~tabgrasp.models.training.DARK_LEVEL`) within ``DARK_EDGE_RADIUS_PX`` of the tab's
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
    edge_port_weight: float = 1.0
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
        weight = self.edge_port_weight
        if isinstance(weight, bool) or not isinstance(weight, numbers.Real):
            raise ValueError(
                f"PullTabTrainConfig.edge_port_weight must be a number, got {weight!r}"
            )
        if not (math.isfinite(weight) and weight > 0):
            raise ValueError("PullTabTrainConfig.edge_port_weight must be > 0")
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


# ====================================================================== data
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
    """The arrays of a whole data set in memory (fields as in :mod:`tabgrasp.data.pulltabs`).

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


def _stack(samples: list[dict]) -> dict[str, torch.Tensor]:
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
    if config.edge_port_weight != 1.0:
        weights = np.where(is_edge_port(data.port), weights * config.edge_port_weight, weights)
    rng = np.random.default_rng([_BATCH_TAG, seed, step])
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


# ====================================================================== losses
def keypoint_loss(predicted: torch.Tensor, truth: torch.Tensor, crop_size: int) -> torch.Tensor:
    """Mean L1 distance (crop pixels) over the key points inside the crop.

    Parameters
    ----------
    predicted, truth : (B, 5, 2) tensors
    crop_size : int
    """
    inside = ((truth >= 0) & (truth <= crop_size - 1)).all(dim=-1).float()
    distance = (predicted - truth).abs().sum(dim=-1)
    return (distance * inside).sum() / inside.sum().clamp_min(1.0)


def bce_dice_loss(
    logits: torch.Tensor, target: torch.Tensor, weight: torch.Tensor | None = None
) -> torch.Tensor:
    """BCE plus (1 - soft Dice): Dice weighs the small tab against the ROI's background.

    Parameters
    ----------
    logits, target : (B, 1, H, W) tensors; ``target`` in [0, 1]
    weight : (B, 1, H, W) tensor, optional
        Per-pixel BCE weights (the BCE stays a mean over pixels).
    """
    bce = F.binary_cross_entropy_with_logits(logits, target, weight=weight)
    probability = torch.sigmoid(logits)
    overlap = (probability * target).sum(dim=(1, 2, 3))
    dice = (2.0 * overlap + 1.0) / (probability.sum(dim=(1, 2, 3)) + target.sum(dim=(1, 2, 3)) + 1)
    return bce + (1.0 - dice).mean()


def dark_edge_weights(images: torch.Tensor, masks: torch.Tensor, extra: float) -> torch.Tensor:
    """Per-pixel BCE weights: 1, plus ``extra`` on dark pixels near the tab's outline.

    Parameters
    ----------
    images : (B, 3, H, W) float tensor in [0, 1]
        The augmented crops (darkness is judged on what the network sees).
    masks : (B, H, W) bool tensor
        Their tab masks.
    extra : float
        See :attr:`PullTabTrainConfig.dark_edge_weight`.

    Returns
    -------
    (B, 1, H, W) float tensor
    """
    tab = masks.float()[:, None]
    size = 2 * DARK_EDGE_RADIUS_PX + 1
    grown = F.max_pool2d(tab, size, stride=1, padding=DARK_EDGE_RADIUS_PX)
    shrunk = -F.max_pool2d(-tab, size, stride=1, padding=DARK_EDGE_RADIUS_PX)
    dark = (images.amax(dim=1, keepdim=True) * 255.0 < DARK_LEVEL).float()
    return 1.0 + extra * dark * (grown - shrunk)


# ====================================================================== prompts for training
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
    rng = np.random.default_rng([_BATCH_TAG, seed, step, 1])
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


# ====================================================================== training loops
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


def _keypoint_step(
    network, samples: list[dict], seed: int, step: int, config, segmenter=None
) -> torch.Tensor:
    batch = _stack(samples)
    rng = np.random.default_rng([_BATCH_TAG, seed, step, 2])
    radii = rng.integers(-config.mask_jitter_px, config.mask_jitter_px + 1, size=len(samples))
    masks = jitter_masks(batch["mask"], torch.from_numpy(radii))
    if segmenter is not None and config.segmenter_mask_fraction > 0:
        chosen = np.flatnonzero(rng.uniform(size=len(samples)) < config.segmenter_mask_fraction)
        if chosen.size:
            picked = [samples[i] for i in chosen]
            masks[torch.from_numpy(chosen)] = segmenter_masks(segmenter, picked, seed, step)
    x, origin, scale = keypoint_inputs(batch["image"], masks, batch["prompt_box"])
    positions, _ = network.keypoints(x)
    predicted = origin[:, None] + positions / scale[:, None, None]
    return keypoint_loss(predicted, batch["keypoints"], batch["image"].shape[-1])


def _segmenter_step(network, samples: list[dict], seed: int, step: int, config) -> torch.Tensor:
    batch = _stack(samples)
    boxes, points, labels = training_prompts(samples, seed, step)
    x, origin, scale = segmenter_inputs(batch["image"], boxes, points, labels)
    target = sample_to_roi(batch["mask"].float()[:, None], origin, scale)
    weight = None
    if config.dark_edge_weight > 0:
        pixel_weight = dark_edge_weights(batch["image"], batch["mask"], config.dark_edge_weight)
        weight = sample_to_roi(pixel_weight, origin, scale)
    return bce_dice_loss(network(x), target, weight)


CHECKPOINT_FORMAT = "tabgrasp-pulltab-train-checkpoint-1"
CHECKPOINT_EVERY = 250  # steps between checkpoints (a few minutes of a 2-core run)


@dataclass
class _Progress:
    """Where a training run stands: what a checkpoint keeps besides the tensors' states."""

    step: int = 0
    losses: list = field(default_factory=list)  # the last log_every (the curve's next mean)
    curve: list = field(default_factory=list)
    heldout_curve: list = field(default_factory=list)
    seconds: float = 0.0  # of the calls before this one
    cpu_seconds: float = 0.0


def _save_checkpoint(
    path: Path, modules: dict, progress: _Progress, config, seed: int, identity: dict
) -> None:
    """Write atomically (a temporary file renamed), so an interruption loses nothing."""
    payload = {
        "format": CHECKPOINT_FORMAT,
        "config": asdict(config),
        "seed": seed,
        "identity": identity,
        "progress": asdict(progress),
        **{name: module.state_dict() for name, module in modules.items()},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".tmp")
    torch.save(payload, temporary)
    os.replace(temporary, path)


def _load_checkpoint(path: Path, modules: dict, config, seed: int, identity: dict) -> _Progress:
    """The run's state from ``path``, after checking it is this run's (config, seed and the
    ``identity`` of its inputs; a checkpoint written before identities were kept has none)."""
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # truncated or not a torch file: say which file
        raise ValueError(f"checkpoint {path} cannot be read ({error})") from error
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path} is not a pull tab training checkpoint")
    same = payload["config"] == asdict(config) and payload["seed"] == seed
    if not same or payload.get("identity", {}) != identity:
        raise ValueError(
            f"checkpoint {path} was written by another run (its config, seed or initial "
            "weights differ): "
            "resume with the same settings, or give another checkpoint path"
        )
    for name, module in modules.items():
        module.load_state_dict(payload[name])
    return _Progress(**payload["progress"])


def _fit(
    network: torch.nn.Module,
    data: PullTabArrays,
    config: PullTabTrainConfig,
    seed: int,
    evaluate,
    progress: bool,
    step_loss,
    checkpoint: str | Path | None = None,
    stop_after_s: float | None = None,
    run_identity: dict | None = None,
) -> dict:
    """The optimiser loop shared by both models; ``evaluate(network) -> dict`` for checks.

    ``step_loss(network, samples, seed, step, config)`` is one batch's loss. With
    ``checkpoint`` the run's state (network, optimiser, schedule, curves) is written there
    every ``CHECKPOINT_EVERY`` steps, and a run that finds the file resumes from it; as every
    batch is keyed by (seed, step), a resumed run ends with the same weights as one that
    never stopped. ``stop_after_s``: after this many seconds of this call, write the
    checkpoint and return with ``paused`` True (a session's time is limited; the next one
    reruns the same command). ``run_identity``: what else names the run's inputs (e.g. the
    hash of the weights it started from), kept in the checkpoint and checked on resume.
    """
    from tqdm import tqdm

    identity = dict(run_identity or {})
    if stop_after_s is not None and checkpoint is None:
        raise ValueError("stop_after_s needs a checkpoint to resume from")
    optimizer = torch.optim.AdamW(
        network.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay
    )
    scheduler = torch.optim.lr_scheduler.LambdaLR(
        optimizer, warmup_cosine(config.warmup_steps, config.steps)
    )
    modules = {"network": network, "optimizer": optimizer, "scheduler": scheduler}
    checkpoint = None if checkpoint is None else Path(checkpoint)
    state = _Progress()
    if checkpoint is not None and checkpoint.is_file():
        state = _load_checkpoint(checkpoint, modules, config, seed, identity)
    start, cpu_start = time.perf_counter(), time.process_time()

    def totals() -> tuple[float, float]:
        return (
            state.seconds + time.perf_counter() - start,
            state.cpu_seconds + time.process_time() - cpu_start,
        )

    def save() -> None:
        seconds, cpu_seconds = totals()
        snapshot = replace(state, seconds=seconds, cpu_seconds=cpu_seconds)
        _save_checkpoint(checkpoint, modules, snapshot, config, seed, identity)

    steps = range(state.step, config.steps)
    bar = tqdm(steps, desc=config.architecture, disable=not progress, unit="step")
    paused = False
    for step in bar:
        network.train()
        samples, _ = draw_batch(data, config, seed, step)
        loss = step_loss(network, samples, seed, step, config)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(network.parameters(), 5.0)  # rare huge early gradients
        optimizer.step()
        scheduler.step()
        state.losses = (state.losses + [float(loss.detach())])[-config.log_every :]
        state.step = step + 1
        if state.step % config.log_every == 0:
            mean = float(np.mean(state.losses))
            state.curve.append(
                {
                    "step": state.step,
                    "loss": mean,
                    "lr": scheduler.get_last_lr()[0],
                    "s": totals()[0],
                }
            )
            bar.set_postfix(loss=f"{mean:.3f}")
        if evaluate is not None and config.eval_every and state.step % config.eval_every == 0:
            network.eval()
            scores = evaluate(network)
            state.heldout_curve.append({"step": state.step, **scores})
            bar.write(f"step {state.step}: {scores}")
        out_of_time = stop_after_s is not None and time.perf_counter() - start >= stop_after_s
        if checkpoint is not None and (state.step % CHECKPOINT_EVERY == 0 or out_of_time):
            save()
        if out_of_time and state.step < config.steps:
            paused = True
            break
    bar.close()
    if checkpoint is not None and not paused:
        save()  # the finished state: rerunning the command rewrites the same weights
    network.eval()
    seconds, cpu_seconds = totals()
    return {
        "curve": state.curve,
        "heldout_curve": state.heldout_curve,
        "seconds": seconds,
        # On a shared machine wall time depends on the neighbours; CPU time much less.
        "cpu_seconds": cpu_seconds,
        "steps_done": state.step,
        "paused": paused,
    }


def fit_keypoints(
    network: torch.nn.Module,
    data: PullTabArrays,
    config: PullTabTrainConfig,
    seed: int,
    heldout: PullTabArrays | None = None,
    progress: bool = False,
    segmenter: PullTabSegmenter | None = None,
    checkpoint: str | Path | None = None,
    stop_after_s: float | None = None,
    run_identity: dict | None = None,
) -> dict:
    """Train a key point network in place.

    Parameters
    ----------
    network : torch.nn.Module
        A :data:`~tabgrasp.models.pulltab_nets.KEYPOINT_ARCHITECTURES` network.
    data : PullTabArrays
    config : PullTabTrainConfig
    seed : int
        Keys every batch draw (see the module docstring).
    heldout : PullTabArrays, optional
        Scored every ``config.eval_every`` steps (its first ``config.eval_samples``).
    progress : bool
    segmenter : PullTabSegmenter, optional
        Answers the prompts of ``config.segmenter_mask_fraction`` of the samples (None: every
        input mask is a jittered true mask).
    checkpoint : path, optional
        Write the run's state here every ``CHECKPOINT_EVERY`` steps and resume from it when
        it exists (the same weights as an uninterrupted run).
    stop_after_s : float, optional
        Write the checkpoint and stop after this many seconds (needs ``checkpoint``).
    run_identity : dict, optional
        Kept in the checkpoint and checked on resume, besides the config and seed (the
        entry points put the hash of ``config.init_weights`` there).

    Returns
    -------
    dict
        ``curve`` (mean loss per ``log_every`` steps), ``heldout_curve``, ``seconds``,
        ``cpu_seconds`` (over every resumed call), ``steps_done``, ``paused``.
    """
    evaluate = None
    if heldout is not None:

        def evaluate(net):
            summary = evaluate_keypoints(
                KeypointDetector(net, config.architecture), heldout, config.eval_samples
            )
            return {
                "mean_px": summary["all"]["mean_px"],
                "centred_mean_px": summary["centred"]["mean_px"],
            }

    def step_loss(net, samples, seed, step, config):
        return _keypoint_step(net, samples, seed, step, config, segmenter)

    return _fit(
        network,
        data,
        config,
        seed,
        evaluate,
        progress,
        step_loss,
        checkpoint,
        stop_after_s,
        run_identity,
    )


def fit_segmenter(
    network: torch.nn.Module,
    data: PullTabArrays,
    config: PullTabTrainConfig,
    seed: int,
    heldout: PullTabArrays | None = None,
    progress: bool = False,
    checkpoint: str | Path | None = None,
    stop_after_s: float | None = None,
    run_identity: dict | None = None,
) -> dict:
    """Train a prompt segmentation network in place (as :func:`fit_keypoints`)."""
    evaluate = None
    if heldout is not None:

        def evaluate(net):
            summary = evaluate_segmenter(
                PullTabSegmenter(net, config.architecture), heldout, config.eval_samples
            )
            return {k: summary[k]["mean_iou"] for k in ("first", "refined")}

    return _fit(
        network,
        data,
        config,
        seed,
        evaluate,
        progress,
        _segmenter_step,
        checkpoint,
        stop_after_s,
        run_identity,
    )


# ====================================================================== evaluation
def _error_summary(errors: np.ndarray) -> dict:
    """Per key point and overall statistics of (N, 5) pixel errors."""
    return {
        "samples": int(len(errors)),
        "mean_px": float(errors.mean()) if errors.size else float("nan"),
        "median_px": float(np.median(errors)) if errors.size else float("nan"),
        "p95_px": float(np.percentile(errors, 95)) if errors.size else float("nan"),
        "per_keypoint_median_px": np.median(errors, axis=0).round(4).tolist()
        if errors.size
        else [],
        "per_keypoint_mean_px": errors.mean(axis=0).round(4).tolist() if errors.size else [],
    }


def evaluate_keypoints(
    detector: KeypointDetector,
    data: PullTabArrays,
    limit: int | None = None,
    chunk: int = 64,
    segmenter: PullTabSegmenter | None = None,
) -> dict:
    """Pixel errors of ``detector`` on (the first ``limit``) held-out samples.

    The masks are the true ones, and with ``segmenter`` also the segmenter's answers to the
    first prompt (what detection feeds the key points).

    Returns
    -------
    dict
        ``all`` and ``centred``: samples, mean / median / p95 error (px) and per key point,
        true masks; ``segmenter_masks`` the same two with the segmenter's masks.
    """
    count = len(data) if limit is None else min(limit, len(data))
    scores = _keypoint_scores(detector, data, data.mask[:count], count, chunk)
    if segmenter is not None:
        masks = first_prompt_masks(segmenter, data, count)
        scores["segmenter_masks"] = _keypoint_scores(detector, data, masks, count, chunk)
    return scores


def first_prompt_masks(segmenter, data: PullTabArrays, count: int | None = None) -> np.ndarray:
    """(count, S, S) masks of the first ``count`` samples (default: all) for the first
    prompt (the box and its background point): what detection feeds the first pass."""
    count = len(data) if count is None else min(int(count), len(data))
    points = list(data.prompt_points[:count])
    labels = [np.zeros(1, dtype=np.int64)] * count
    return _segment_samples(segmenter, data, count, points, labels)


def _segment_samples(segmenter, data: PullTabArrays, count: int, points, labels, chunk: int = 32):
    """(count, S, S) masks of the first ``count`` samples for per-sample prompt points."""
    boxes = data.prompt_box[:count].astype(np.float64)
    return np.concatenate(
        [
            segmenter.segment_batch(
                data.image[a : min(a + chunk, count)],
                boxes[a : a + chunk],
                points[a : a + chunk],
                labels[a : a + chunk],
            )
            for a in range(0, count, chunk)
        ]
    )


def keypoint_errors(
    detector, data: PullTabArrays, masks: np.ndarray, count: int | None = None, chunk: int = 64
) -> np.ndarray:
    """(count, 5) pixel error of each key point of the first ``count`` samples (default: all).

    Parameters
    ----------
    detector : KeypointDetector or KeypointEnsemble
    data : PullTabArrays
    masks : (>= count, S, S) bool
        The input masks (the true ones, or a segmenter's).
    count, chunk : int, optional
        Samples scored; samples per network call.
    """
    count = len(data) if count is None else min(int(count), len(data))
    parts = []
    for start in range(0, count, chunk):
        window = slice(start, min(start + chunk, count))
        parts.append(
            detector.predict(data.image[window], masks[window], data.prompt_box[window])[0]
        )
    return np.linalg.norm(np.concatenate(parts) - data.keypoints[:count], axis=-1)


def _keypoint_scores(detector, data: PullTabArrays, masks: np.ndarray, count: int, chunk: int):
    errors = keypoint_errors(detector, data, masks, count, chunk)
    centred = data.centred[:count]
    return {"all": _error_summary(errors), "centred": _error_summary(errors[centred])}


def evaluate_segmenter(
    segmenter: PullTabSegmenter, data: PullTabArrays, limit: int | None = None, chunk: int = 32
) -> dict:
    """IoU on held-out samples with the first prompt and the refined prompt of true points.

    Returns
    -------
    dict
        ``first`` and ``refined``: ``mean_iou``, ``median_iou``, ``centred_mean_iou``.
    """
    count = len(data) if limit is None else min(limit, len(data))
    boxes = data.prompt_box[:count].astype(np.float64)
    prompts = {
        "first": (list(data.prompt_points[:count]), [np.zeros(1, dtype=np.int64)] * count),
        "refined": tuple(
            zip(*((p.points, p.labels) for p in map(refined_prompt, boxes, data.keypoints)))
        ),
    }
    results = {}
    for kind, (points, labels) in prompts.items():
        masks = _segment_samples(segmenter, data, count, points, labels, chunk)
        iou = mask_iou(masks, data.mask[:count])
        centred = data.centred[:count]
        results[kind] = {
            "mean_iou": float(iou.mean()),
            "median_iou": float(np.median(iou)),
            "centred_mean_iou": float(iou[centred].mean()) if centred.any() else float("nan"),
        }
    return results


# ====================================================================== entry points
def default_data_dirs(n_samples: int, n_heldout: int, seed: int) -> tuple[Path, Path]:
    """Training and held-out data set directories under :func:`default_data_dir`.

    The names carry the data set format version, so that a cache written by an older
    version is left alone and a new data set is generated beside it.
    """
    base, version = default_data_dir(), f"v{DATASET_VERSION}"
    return (
        base / f"train_n{n_samples}_s{seed}_{version}",
        base / f"heldout_n{n_heldout}_s{seed + 1}_{version}",
    )


def _load_data(seed: int, config: PullTabTrainConfig, data_dir, heldout_dir, progress):
    default_train, default_heldout = default_data_dirs(config.n_samples, config.n_heldout, seed)
    data_dir = Path(data_dir) if data_dir else default_train
    heldout_dir = Path(heldout_dir) if heldout_dir else default_heldout
    ensure_dataset(data_dir, config.n_samples, seed, progress)
    ensure_dataset(heldout_dir, config.n_heldout, seed + 1, progress)
    return PullTabArrays.load(data_dir), PullTabArrays.load(heldout_dir), data_dir, heldout_dir


def _data_record(data: PullTabArrays, heldout: PullTabArrays, data_dir, heldout_dir) -> dict:
    return {
        "train": {
            "dir": str(data_dir),
            "seed": data.manifest["seed"],
            "samples": len(data),
            "centred": int(data.centred.sum()),
            "scene_seeds": data.manifest["scene_seeds"],
        },
        "heldout": {
            "dir": str(heldout_dir),
            "seed": heldout.manifest["seed"],
            "samples": len(heldout),
            "scene_seeds": heldout.manifest["scene_seeds"],
        },
    }


def _check_seed(seed: object) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    return int(seed)


def train_keypoint_model(
    seed: int = 0,
    config: PullTabTrainConfig | None = None,
    out: str | Path = "results/pulltab_models/pulltab_keypoints.pt",
    data_dir: str | Path | None = None,
    heldout_dir: str | Path | None = None,
    progress: bool = True,
    checkpoint: str | Path | None = None,
    stop_after_s: float | None = None,
) -> dict:
    """Generate (if needed) the data, train the key point network, score it, write weights.

    Parameters
    ----------
    seed : int
        Data set seed (held-out: ``seed + 1``), initialisation and batch draws.
    config : PullTabTrainConfig, optional
    out : path
        Weights file; the JSON record goes next to it (suffix ``.json``).
    data_dir, heldout_dir : path, optional
        Data set directories (default: under :func:`default_data_dir`).
    progress : bool
    checkpoint, stop_after_s : optional
        Resume from / write the run's state, stop after some seconds: see
        :func:`fit_keypoints`. A stopped run writes no weights.

    Returns
    -------
    dict
        The record: command, config, data, timings, curve, held-out errors (px); a stopped
        run's is only ``paused``, ``steps_done`` and ``checkpoint``.
    """
    config = PullTabTrainConfig() if config is None else config
    if not config.is_keypoints:
        raise ValueError(f"{config.architecture!r} is not a key point architecture")
    segmenter = PullTabSegmenter.load(config.segmenter_weights)
    return _train(
        "keypoints",
        seed,
        config,
        out,
        data_dir,
        heldout_dir,
        progress,
        build=build_keypoint_network,
        fit=functools.partial(
            fit_keypoints, segmenter=segmenter if config.segmenter_mask_fraction > 0 else None
        ),
        wrap=KeypointDetector,
        evaluate=functools.partial(evaluate_keypoints, segmenter=segmenter),
        extra={"segmenter": _weights_identity(segmenter)},
        checkpoint=checkpoint,
        stop_after_s=stop_after_s,
    )


def _weights_identity(model) -> dict:
    """Enough of a weights header to tell which file a run used."""
    header = model.header
    return {
        "architecture": header.get("architecture"),
        "payload_sha256": header.get("payload_sha256"),
        "command": header.get("metadata", {}).get("command"),
    }


def train_pulltab_segmenter(
    seed: int = 0,
    config: PullTabTrainConfig | None = None,
    out: str | Path = "results/pulltab_models/pulltab_seg.pt",
    data_dir: str | Path | None = None,
    heldout_dir: str | Path | None = None,
    progress: bool = True,
    checkpoint: str | Path | None = None,
    stop_after_s: float | None = None,
) -> dict:
    """Like :func:`train_keypoint_model`, for the promptable tab segmenter (IoU scores)."""
    config = PullTabTrainConfig(**SEGMENTER_DEFAULTS) if config is None else config
    if config.is_keypoints:
        raise ValueError(f"{config.architecture!r} is not a segmenter architecture")
    return _train(
        "pulltab-seg",
        seed,
        config,
        out,
        data_dir,
        heldout_dir,
        progress,
        build=build_segmenter_network,
        fit=fit_segmenter,
        wrap=PullTabSegmenter,
        evaluate=evaluate_segmenter,
        checkpoint=checkpoint,
        stop_after_s=stop_after_s,
    )


def _train(
    command: str,
    seed: int,
    config: PullTabTrainConfig,
    out,
    data_dir,
    heldout_dir,
    progress: bool,
    *,
    build,
    fit,
    wrap,
    evaluate,
    extra: dict | None = None,
    checkpoint: str | Path | None = None,
    stop_after_s: float | None = None,
) -> dict:
    """The run both entry points share: data, training, held-out scores, record, weights.

    ``build(architecture)`` makes the network, ``fit(network, data, config, seed, heldout,
    progress)`` trains it, ``wrap(network, architecture)`` makes the model that ``evaluate``
    scores and that is written to ``out``; ``command`` names the CLI subcommand.
    """
    seed = _check_seed(seed)
    base = _base_model(wrap, config)  # before the data: a wrong file fails at once
    # the file a path names can change between a stop and the resume: know it by its hash
    init = {} if base is None else {"init_weights": _weights_identity(base)}
    started = time.perf_counter()
    data, heldout, data_dir, heldout_dir = _load_data(seed, config, data_dir, heldout_dir, progress)
    data_seconds = time.perf_counter() - started
    with deterministic_torch(config.threads):
        torch.manual_seed(seed)
        network = build(config.architecture)
        if base is not None:
            network.load_state_dict(base.network.state_dict())
        history = fit(
            network,
            data,
            config,
            seed,
            heldout,
            progress,
            checkpoint=checkpoint,
            stop_after_s=stop_after_s,
            run_identity=init,
        )
        if history["paused"]:
            return {
                "paused": True,
                "steps_done": history["steps_done"],
                "checkpoint": str(checkpoint),
            }
        model = wrap(network, config.architecture)
        evaluation_start = time.perf_counter()
        scores = evaluate(model, heldout)
        evaluation_seconds = time.perf_counter() - evaluation_start
    line = (
        f"tabgrasp train {command} --seed {seed} --architecture {config.architecture} "
        f"--n {config.n_samples} --steps {config.steps}"
    )
    if config.edge_port_weight != 1.0:
        line += f" --edge-port-weight {config.edge_port_weight}"
    if config.learning_rate != PullTabTrainConfig.learning_rate:
        line += f" --learning-rate {config.learning_rate}"
    if config.init_weights is not None:
        line += f" --init-weights {config.init_weights}"
    if config.is_keypoints:  # the masks it read are part of what made it
        line += f" --segmenter-masks {config.segmenter_mask_fraction}"
        if config.segmenter_weights is not None:
            line += f" --segmenter-weights {config.segmenter_weights}"
    record = {
        "command": f"{line} --out {out}",
        "seed": seed,
        "config": asdict(config),
        "parameters": sum(p.numel() for p in network.parameters()),
        "data": _data_record(data, heldout, data_dir, heldout_dir),
        "heldout": scores,
        "seconds": {
            "data": data_seconds,
            "training": history["seconds"],
            "training_cpu": history["cpu_seconds"],
            "evaluation": evaluation_seconds,
            "total": time.perf_counter() - started,
        },
        "curve": history["curve"],
        "heldout_curve": history["heldout_curve"],
        "environment": describe_environment(config.threads),
        **init,
        **(extra or {}),
    }
    _write(model, out, record)
    return record


def _base_model(wrap, config: PullTabTrainConfig):
    """The model of ``config.init_weights`` (None without), checked against the architecture.

    ``wrap`` is the model class (:class:`KeypointDetector` or :class:`PullTabSegmenter`);
    its loader refuses a file of the other task with a ``ValueError``.
    """
    if config.init_weights is None:
        return None
    base = wrap.load(config.init_weights)
    if base.architecture != config.architecture:
        raise ValueError(
            f"init weights {config.init_weights} are a {base.architecture!r} network, "
            f"not {config.architecture!r}: pass --architecture {base.architecture}"
        )
    return base


def _write(model, out: str | Path, record: dict) -> None:
    out = Path(out)
    metadata = {k: record[k] for k in ("command", "seed", "config", "heldout")}
    metadata["train_scene_seeds"] = record["data"]["train"]["scene_seeds"]
    metadata["heldout_scene_seeds"] = record["data"]["heldout"]["scene_seeds"]
    model.save(out, metadata=metadata)
    out.with_suffix(".json").write_text(json.dumps(record, indent=1) + "\n")
