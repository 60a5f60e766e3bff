"""The pull tab models' optimiser loop: :func:`fit_keypoints` and :func:`fit_segmenter`.

* Key points: the loss is the L1 distance in crop pixels over the key points that stayed
  inside the crop (:func:`keypoint_loss`).
* Segmentation: BCE + soft Dice against the true mask in the ROI, the BCE weighting the
  dark pixels at the tab's outline ``1 + dark_edge_weight`` times (:func:`dark_edge_weights`).

Determinism: ``torch.manual_seed(seed)`` initialises the network, every draw is keyed by the
seed (:mod:`.pulltab_data`), training runs in one process with deterministic kernels and a
fixed thread count: the same seed, data and machine reproduce the weights. Stopping and
resuming: :mod:`.checkpoints`.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from ..models.keypoints import KeypointDetector, keypoint_inputs
from ..models.pulltab_seg import PullTabSegmenter, segmenter_inputs
from ..models.roi import sample_to_roi
from .checkpoints import CHECKPOINT_EVERY, Progress, load_checkpoint, save_checkpoint
from .common import DARK_LEVEL, warmup_cosine
from .config import PullTabTrainConfig
from .pulltab_data import (
    BATCH_TAG,
    PullTabArrays,
    draw_batch,
    jitter_masks,
    segmenter_masks,
    stack_samples,
    training_prompts,
)
from .pulltab_eval import evaluate_keypoints, evaluate_segmenter

__all__ = [
    "DARK_EDGE_RADIUS_PX",
    "bce_dice_loss",
    "dark_edge_weights",
    "fit_keypoints",
    "fit_segmenter",
    "keypoint_loss",
]

# Crop pixels either side of the tab's outline that dark_edge_weight reaches (a segmenter's
# misses on black tabs lie within a few pixels of the outline).
DARK_EDGE_RADIUS_PX = 3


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


def _keypoint_step(
    network, samples: list[dict], seed: int, step: int, config, segmenter=None
) -> torch.Tensor:
    batch = stack_samples(samples)
    rng = np.random.default_rng([BATCH_TAG, seed, step, 2])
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
    batch = stack_samples(samples)
    boxes, points, labels = training_prompts(samples, seed, step)
    x, origin, scale = segmenter_inputs(batch["image"], boxes, points, labels)
    target = sample_to_roi(batch["mask"].float()[:, None], origin, scale)
    weight = None
    if config.dark_edge_weight > 0:
        pixel_weight = dark_edge_weights(batch["image"], batch["mask"], config.dark_edge_weight)
        weight = sample_to_roi(pixel_weight, origin, scale)
    return bce_dice_loss(network(x), target, weight)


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
    state = Progress()
    if checkpoint is not None and checkpoint.is_file():
        state = load_checkpoint(checkpoint, modules, config, seed, identity)
    start, cpu_start = time.perf_counter(), time.process_time()

    def totals() -> tuple[float, float]:
        return (
            state.seconds + time.perf_counter() - start,
            state.cpu_seconds + time.process_time() - cpu_start,
        )

    def save() -> None:
        seconds, cpu_seconds = totals()
        snapshot = replace(state, seconds=seconds, cpu_seconds=cpu_seconds)
        save_checkpoint(checkpoint, modules, snapshot, config, seed, identity)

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
