"""Held-out scores of the pull tab models: key point errors (crop pixels), mask IoU."""

from __future__ import annotations

import numpy as np

from ..models.keypoints import KeypointDetector
from ..models.pulltab_seg import PullTabSegmenter
from ..perception.prompts import refined_prompt
from .common import mask_iou
from .pulltab_data import PullTabArrays

__all__ = ["evaluate_keypoints", "evaluate_segmenter", "first_prompt_masks", "keypoint_errors"]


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
