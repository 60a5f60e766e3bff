"""Training of the cable segmenter on our own synthetic renders (``tabgrasp train cable-seg``).

:func:`train_cable_segmenter` renders (or loads from the cache) the training and held-out
scenes (:mod:`tabgrasp.datasets.cables`), trains with :func:`fit` and scores the validation
and held-out renders at full resolution (:func:`evaluate_iou`). Recipes are compared on the
validation scenes (and the curve during training is theirs); the held-out scenes are only
scored once, at the end. :func:`fit` and :func:`evaluate_iou` take data sets, not scenes.

Determinism: one seed fixes the scene seeds, the network initialisation
(``torch.manual_seed``) and every crop and augmentation (one ``numpy.random.Generator``);
training runs single-process with ``torch.use_deterministic_algorithms(True)`` and a fixed
thread count, so the same seed on the same machine and torch build reproduces the run.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from .._environment import describe_environment
from ..datasets.cables import SegmentationData, render_dataset, scene_seeds
from ..models.cable_seg import CableSegmenter, build_network, normalize, parameter_count
from .cable_crops import CropSampler
from .common import DARK_LEVEL, deterministic_torch, mask_iou, warmup_cosine
from .config import TrainConfig

__all__ = [
    "THRESHOLDS",
    "bce_dice_loss",
    "choose_threshold",
    "default_cache_dir",
    "evaluate_iou",
    "fit",
    "pixel_weights",
    "train_cable_segmenter",
]


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/tabgrasp/cable-seg`` (``~/.cache/tabgrasp/cable-seg``)."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "tabgrasp" / "cable-seg"


def bce_dice_loss(
    logits: torch.Tensor, target: torch.Tensor, weight: torch.Tensor | None = None
) -> torch.Tensor:
    """Binary cross-entropy plus (1 - soft Dice) over the batch.

    BCE alone is dominated by the ~90 % non-cable pixels of a crop; Dice measures the
    overlap of the thin foreground directly, which is what IoU scores.

    Parameters
    ----------
    logits, target : (B, 1, H, W) tensors
        Raw network output and the 0/1 cable mask.
    weight : (B, 1, H, W) tensor, optional
        Per-pixel BCE weights (the Dice term is unweighted).
    """
    bce = F.binary_cross_entropy_with_logits(logits, target, weight=weight)
    probability = torch.sigmoid(logits)
    overlap = (probability * target).sum()
    dice = (2.0 * overlap + 1.0) / (probability.sum() + target.sum() + 1.0)
    return bce + (1.0 - dice)


def evaluate_iou(segmenter: CableSegmenter, data: SegmentationData) -> np.ndarray:
    """(N,) IoU of the segmenter's full-resolution masks against ``data``'s cable masks."""
    predicted = np.concatenate(
        [segmenter.predict_batch(data.images[i : i + 4]) for i in range(0, len(data), 4)]
    )
    return mask_iou(predicted, data.cable_masks)


# Candidate probability thresholds of :func:`choose_threshold`.
THRESHOLDS = tuple(round(0.3 + 0.05 * i, 2) for i in range(11))  # 0.3 ... 0.8


def choose_threshold(segmenter: CableSegmenter, validation: SegmentationData) -> dict:
    """The :data:`THRESHOLDS` entry with the best mean validation IoU.

    Loss weights move the network's calibration (weighting dark cable pixels raises the
    probabilities of everything dark), so 0.5 need not be the best cut; it is chosen here,
    on validation scenes, and stored with the weights.

    Returns
    -------
    dict
        ``{"threshold": float, "mean_iou": {threshold: mean validation IoU}}``.
    """
    probabilities = segmenter.probabilities_batch(validation.images)
    truth = validation.cable_masks
    means = {t: float(mask_iou(probabilities > t, truth).mean()) for t in THRESHOLDS}
    best = max(THRESHOLDS, key=lambda t: (means[t], -abs(t - 0.5)))  # ties: nearer 0.5
    return {"threshold": best, "mean_iou": {str(t): means[t] for t in THRESHOLDS}}


def _to_tensors(images: np.ndarray, masks: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    x = normalize(torch.from_numpy(images)).contiguous(memory_format=torch.channels_last)
    y = torch.from_numpy(masks).float()[:, None]
    return x, y


def pixel_weights(
    images: np.ndarray, masks: np.ndarray, dark_extra: float, boundary_extra: float = 0.0
) -> torch.Tensor:
    """``(B, 1, H, W)`` BCE weights: 1, plus ``dark_extra`` on dark cable pixels, plus
    ``boundary_extra`` on the pixels next to a cable edge.

    Parameters
    ----------
    images : (B, H, W, 3) uint8 array
        The augmented crops (darkness is judged on what the network sees).
    masks : (B, H, W) bool array
        Their cable masks.
    dark_extra, boundary_extra : float
        See :attr:`TrainConfig.dark_cable_weight` and :attr:`TrainConfig.boundary_weight`.
    """
    dark = masks & (images.max(axis=-1) < DARK_LEVEL)
    weight = 1.0 + dark_extra * torch.from_numpy(dark.astype(np.float32))[:, None]
    if boundary_extra > 0:
        cable = torch.from_numpy(masks).float()[:, None]
        grown = F.max_pool2d(cable, 3, stride=1, padding=1)
        shrunk = -F.max_pool2d(-cable, 3, stride=1, padding=1)
        weight = weight + boundary_extra * (grown - shrunk)  # 1 on both sides of an edge
    return weight


def fit(
    network: torch.nn.Module,
    train: SegmentationData,
    config: TrainConfig,
    seed: int,
    validation: SegmentationData | None = None,
    progress: bool = False,
) -> dict:
    """Train ``network`` in place on augmented crops of ``train``.

    Parameters
    ----------
    network : torch.nn.Module
        ``(B, 3, H, W)`` -> ``(B, 1, H, W)`` logits.
    train : SegmentationData
    config : TrainConfig
        ``steps``, ``batch_size``, ``crop_size``, optimiser and logging settings.
    seed : int
        Seeds the crops and augmentations.
    validation : SegmentationData, optional
        Its first ``config.eval_images`` images are scored every ``config.eval_every`` steps
        (a validation set: choosing anything on the held-out scenes would bias their score).
    progress : bool
        Show a tqdm bar.

    Returns
    -------
    dict
        ``{"losses": [per step], "curve": [{"step", "loss", "lr"}], "validation_curve":
        [{"step", "mean_iou"}], "seconds": float}``.
    """
    from tqdm import tqdm

    sampler = CropSampler(train, config.crop_size)
    rng = np.random.default_rng([int(seed), 0x61756720])  # "aug ": crops and augmentation
    optimizer = torch.optim.AdamW(
        network.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay
    )
    scheduler = torch.optim.lr_scheduler.LambdaLR(
        optimizer, warmup_cosine(config.warmup_steps, config.steps)
    )
    network.to(memory_format=torch.channels_last)
    losses: list[float] = []
    curve: list[dict] = []
    validation_curve: list[dict] = []
    eval_data = None
    if validation is not None and config.eval_every > 0:
        count = min(config.eval_images, len(validation))
        eval_data = SegmentationData(
            validation.images[:count], validation.labels[:count], validation.scene_seeds[:count]
        )
    start = time.perf_counter()
    bar = tqdm(range(config.steps), desc="training", disable=not progress, unit="step")
    for step in bar:
        network.train()
        images, masks = sampler.sample(rng, config.batch_size)
        x, y = _to_tensors(images, masks)
        weight = None
        if config.dark_cable_weight > 0 or config.boundary_weight > 0:
            weight = pixel_weights(images, masks, config.dark_cable_weight, config.boundary_weight)
        loss = bce_dice_loss(network(x), y, weight)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        # A few crops are almost all cable or all background: clipping keeps their rare
        # large gradients from undoing the warm-up.
        torch.nn.utils.clip_grad_norm_(network.parameters(), 5.0)
        optimizer.step()
        scheduler.step()
        losses.append(float(loss.detach()))
        if (step + 1) % config.log_every == 0:
            mean = float(np.mean(losses[-config.log_every :]))
            curve.append({"step": step + 1, "loss": mean, "lr": scheduler.get_last_lr()[0]})
            bar.set_postfix(loss=f"{mean:.3f}")
        if eval_data is not None and ((step + 1) % config.eval_every == 0):
            segmenter = CableSegmenter(network, config.architecture)
            iou = float(evaluate_iou(segmenter, eval_data).mean())
            validation_curve.append({"step": step + 1, "mean_iou": iou})
            bar.write(f"step {step + 1}: validation IoU {iou:.3f} ({len(eval_data)} images)")
    network.eval()
    return {
        "losses": losses,
        "curve": curve,
        "validation_curve": validation_curve,
        "seconds": time.perf_counter() - start,
    }


def train_cable_segmenter(
    seed: int = 0,
    config: TrainConfig | None = None,
    out: str | Path = "results/cable_seg/cable_seg.pt",
    cache_dir: str | Path | None = None,
    progress: bool = True,
) -> dict:
    """Render data, train, score on held-out scenes, write weights and a JSON record.

    Parameters
    ----------
    seed : int
        Training seed (scenes, initialisation, augmentation).
    config : TrainConfig, optional
    out : path
        Weights file; the record goes to the same path with suffix ``.json``.
    cache_dir : path, optional
        Render cache (default :func:`default_cache_dir`).
    progress : bool
        tqdm bars.

    Returns
    -------
    dict
        The JSON record: settings, timings, training curve, held-out IoU per image and
        summary (mean, median, percentiles).
    """
    config = TrainConfig() if config is None else config
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    cache_dir = default_cache_dir() if cache_dir is None else Path(cache_dir)
    out = Path(out)
    started = time.perf_counter()
    with deterministic_torch(config.threads):
        train = render_dataset(
            scene_seeds("train", seed, config.n_scenes),
            config.poses_per_scene,
            cache_dir,
            progress=progress,
            description="training scenes",
        )
        heldout_seeds = scene_seeds("heldout", seed, config.n_heldout_scenes)
        heldout = render_dataset(
            heldout_seeds,
            config.heldout_random_poses,
            cache_dir,
            benchmark_poses=True,
            progress=progress,
            description="held-out scenes",
        )
        validation = None
        if config.n_validation_scenes > 0:
            validation = render_dataset(
                scene_seeds("validation", seed, config.n_validation_scenes),
                config.heldout_random_poses,
                cache_dir,
                benchmark_poses=True,
                progress=progress,
                description="validation scenes",
            )
        data_seconds = time.perf_counter() - started
        torch.manual_seed(int(seed))
        network = build_network(config.architecture)
        history = fit(network, train, config, seed, validation, progress)
        segmenter = CableSegmenter(network, config.architecture)
        validation_record = None
        if validation is not None:
            choice = choose_threshold(segmenter, validation)
            segmenter.threshold = choice["threshold"]
            validation_iou = evaluate_iou(segmenter, validation)
            validation_record = {
                "images": len(validation),
                "mean_iou": float(validation_iou.mean()),
                "median_iou": float(np.median(validation_iou)),
                "mean_iou_per_threshold": choice["mean_iou"],
            }
        evaluation_start = time.perf_counter()
        iou = evaluate_iou(segmenter, heldout)
        evaluation_seconds = time.perf_counter() - evaluation_start
        iou_at_half = iou
        if segmenter.threshold != 0.5:  # for comparison with records made before the choice
            iou_at_half = mask_iou(
                segmenter.probabilities_batch(heldout.images) > 0.5, heldout.cable_masks
            )
    record = {
        "command": f"tabgrasp train cable-seg --seed {seed} --scenes {config.n_scenes} "
        f"--steps {config.steps} --architecture {config.architecture} "
        f"--dark-cable-weight {config.dark_cable_weight:g} "
        f"--boundary-weight {config.boundary_weight:g} --threads {config.threads} "
        f"--out {out}",
        "seed": int(seed),
        "config": asdict(config),
        "parameters": parameter_count(network),
        "train_images": len(train),
        "threshold": segmenter.threshold,
        "validation": validation_record,
        "heldout": {
            "scene_seeds": [int(s) for s in heldout_seeds],
            "images": len(heldout),
            "iou_per_image": [round(float(v), 5) for v in iou],
            "mean_iou": float(iou.mean()),
            "median_iou": float(np.median(iou)),
            "p10_iou": float(np.percentile(iou, 10)),
            "min_iou": float(iou.min()),
            "benchmark_poses_mean_iou": float(_benchmark_pose_iou(iou, config).mean()),
            "mean_iou_at_0.5": float(iou_at_half.mean()),
            "median_iou_at_0.5": float(np.median(iou_at_half)),
        },
        "seconds": {
            "data": data_seconds,
            "training": history["seconds"],
            "evaluation": evaluation_seconds,
            "inference_per_image": evaluation_seconds / len(heldout),
            "total": time.perf_counter() - started,
        },
        "curve": history["curve"],
        "validation_curve": history["validation_curve"],
        "environment": describe_environment(config.threads),
    }
    segmenter.save(
        out,
        metadata={k: record[k] for k in ("command", "seed", "config", "threshold")}
        | {"heldout": {k: v for k, v in record["heldout"].items() if k != "iou_per_image"}},
    )
    out.with_suffix(".json").write_text(json.dumps(record, indent=1) + "\n")
    return record


def _benchmark_pose_iou(iou: np.ndarray, config: TrainConfig) -> np.ndarray:
    """The held-out IoUs of the perception benchmark's own 3 poses (6 images per scene)."""
    per_scene = 2 * (3 + config.heldout_random_poses)
    return iou.reshape(-1, per_scene)[:, :6].ravel()
