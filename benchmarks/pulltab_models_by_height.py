"""Held-out segmentation IoU and 2D key point errors of pull tab models, by rig height.

A second look from higher up sees more of the edge-port tips (``pulltab_visibility_by_pose.py``),
but the shipped networks were trained on rig heights -1..5 cm above the tip. This script scores
one or more model sets on the samples of pull tab data sets (any heights, e.g. one made with
``tabgrasp data pulltabs --heights -0.01 0.08``), split by how high each sample's camera sat
above its own tab's tip: the segmenter's IoU for the first prompt, and the key points' error
(crop px) on the segmenter's masks (what detection feeds them) and on the true masks. It
writes JSON and a PNG of the medians and p95s per height bin.

    .venv/bin/python benchmarks/pulltab_models_by_height.py results/pulltabs/heldout_s3_h8 \\
        --model shipped shipped shipped \\
        --model tuned results/tuned/seg.pt results/tuned/kp.pt results/tuned/kp_2.pt \\
        --out results/pulltab-models-by-height

``--model NAME SEGMENTER KEYPOINTS...``: ``shipped`` for a shipped model; several key point
files are an ensemble (each mirror-averaged, as shipped).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

DEFAULT_BINS_CM = (-1.0, 1.0, 3.0, 5.0, 6.5, 8.0)


def camera_heights(root: Path) -> np.ndarray:
    """(N,) height of each sample's camera above its tab's tip k5 (m), in data set order."""
    from tabgrasp.data import read_manifest, read_shard

    parts, fields = [], ("T_world_camera", "keypoints_world")
    for shard in read_manifest(root)["shards"]:
        arrays = read_shard(root, shard["file"], fields)  # not the images again
        parts.append(arrays["T_world_camera"][:, 2, 3] - arrays["keypoints_world"][:, 4, 2])
    return np.concatenate(parts)


def height_bins(heights_m: np.ndarray, edges_cm) -> np.ndarray:
    """(N,) bin index of each height in ``edges_cm`` (-1: outside every bin).

    Parameters
    ----------
    heights_m : (N,) array
        Heights, m.
    edges_cm : (B + 1,) sequence of float
        Increasing bin edges, cm. A bin holds ``[low, high)``, the last one also its top.

    Raises
    ------
    ValueError
        Fewer than two edges, or edges not increasing.
    """
    edges = np.asarray(edges_cm, dtype=float) / 100.0
    if edges.ndim != 1 or len(edges) < 2 or np.any(np.diff(edges) <= 0):
        raise ValueError("bin edges must be two or more increasing heights (cm)")
    index = np.searchsorted(edges, heights_m, side="right") - 1
    index[np.isclose(heights_m, edges[-1])] = len(edges) - 2
    index[(heights_m < edges[0]) | (index >= len(edges) - 1)] = -1
    return index


def load_models(segmenter_path: str, keypoint_paths: list[str]):
    """A (segmenter, key point model) pair; ``shipped`` names a shipped model."""
    from tabgrasp.models.keypoints import KeypointEnsemble
    from tabgrasp.models.pulltab_seg import PullTabSegmenter

    segmenter = PullTabSegmenter.load(None if segmenter_path == "shipped" else segmenter_path)
    paths = None if keypoint_paths == ["shipped"] else keypoint_paths
    return segmenter, KeypointEnsemble.load(paths)


def sample_scores(segmenter, keypoints, data) -> dict[str, np.ndarray]:
    """Per sample: ``iou`` (N,) of the first-prompt mask, ``error_segmenter_masks`` and
    ``error_true_masks`` (N, 5) key point errors (crop px)."""
    from tabgrasp.models.pulltab_train import first_prompt_masks, keypoint_errors
    from tabgrasp.models.training import mask_iou

    masks = first_prompt_masks(segmenter, data)
    return {
        "iou": mask_iou(masks, data.mask),
        "error_segmenter_masks": keypoint_errors(keypoints, data, masks),
        "error_true_masks": keypoint_errors(keypoints, data, data.mask),
    }


def _error_stats(errors: np.ndarray) -> dict:
    return {
        "median_px": float(np.median(errors)),
        "p95_px": float(np.percentile(errors, 95)),
        "per_keypoint_median_px": np.median(errors, axis=0).round(4).tolist(),
        "per_keypoint_p95_px": np.percentile(errors, 95, axis=0).round(4).tolist(),
    }


def summarize(scores: dict[str, np.ndarray], bins: np.ndarray, edges_cm) -> list[dict]:
    """One row per height bin, then one (``"all"``) for every binned sample.

    Parameters
    ----------
    scores : dict
        :func:`sample_scores` of N samples.
    bins : (N,) int array
        :func:`height_bins` of the samples (-1: left out).
    edges_cm : sequence of float
        The bins' edges (cm), for the row labels.

    Returns
    -------
    list of dict
        ``heights`` (label), ``samples``; where there are any, ``iou_mean``, ``iou_median``
        and per mask kind the median / p95 error (px), overall and per key point.
    """
    rows = []
    labels = [f"{a:g}..{b:g} cm" for a, b in zip(edges_cm[:-1], edges_cm[1:])]
    for index, label in [*enumerate(labels), (None, "all")]:
        chosen = bins >= 0 if index is None else bins == index
        row = {"heights": label, "samples": int(chosen.sum())}
        if chosen.any():
            row["iou_mean"] = float(scores["iou"][chosen].mean())
            row["iou_median"] = float(np.median(scores["iou"][chosen]))
            for name in ("error_segmenter_masks", "error_true_masks"):
                row[name] = _error_stats(scores[name][chosen])
        rows.append(row)
    return rows


def plot(result: dict, out: Path) -> None:
    """IoU, median and k5 p95 errors per height bin, one line per model, to ``out`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(13, 4))
    for name, rows in result["models"].items():
        rows = [r for r in rows if r["heights"] != "all" and r["samples"]]
        labels = [r["heights"] for r in rows]
        axes[0].plot(labels, [r["iou_mean"] for r in rows], "o-", label=name)
        errors = [r["error_segmenter_masks"] for r in rows]
        axes[1].plot(labels, [e["median_px"] for e in errors], "o-", label=f"{name} all")
        axes[1].plot(
            labels, [e["per_keypoint_median_px"][4] for e in errors], "s--", label=f"{name} k5"
        )
        axes[2].plot(labels, [e["per_keypoint_p95_px"][4] for e in errors], "s--", label=name)
    for axis, title in zip(
        axes,
        (
            "first-prompt IoU (mean)",
            "key point error, segmenter masks: median (px)",
            "k5 error, segmenter masks: p95 (px)",
        ),
    ):
        axis.set_title(title, fontsize=10)
        axis.set_xlabel("camera height above the tab's tip")
        axis.tick_params(axis="x", labelrotation=30)
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(out, dpi=110)
    plt.close(figure)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path, nargs="+", help="pull tab data set folders")
    parser.add_argument(
        "--model",
        nargs="+",
        action="append",
        required=True,
        metavar="NAME SEGMENTER KEYPOINTS",
        help="a name, the segmenter file and one or more key point files (or 'shipped')",
    )
    parser.add_argument(
        "--bins",
        type=float,
        nargs="+",
        default=list(DEFAULT_BINS_CM),
        help="height bin edges, cm above the tip (default: %(default)s)",
    )
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    args = parser.parse_args(argv)
    for spec in args.model:
        if len(spec) < 3:
            parser.error(f"--model {' '.join(spec)}: give NAME SEGMENTER KEYPOINTS...")
    import torch
    from tqdm import tqdm

    from tabgrasp.models.pulltab_train import PullTabArrays

    height_bins(np.zeros(1), args.bins)  # bad edges fail before any data is read
    torch.set_num_threads(args.threads)
    datasets = [PullTabArrays.load(root) for root in args.data]
    bins = height_bins(np.concatenate([camera_heights(r) for r in args.data]), args.bins)
    if not np.any(bins >= 0):
        raise SystemExit(f"no sample lies within the bins {args.bins} cm")
    result = {"data": [str(r) for r in args.data], "bins_cm": args.bins, "models": {}}
    for name, segmenter_path, *keypoint_paths in tqdm(args.model, desc="models"):
        segmenter, keypoints = load_models(segmenter_path, keypoint_paths)
        parts = [sample_scores(segmenter, keypoints, data) for data in datasets]
        scores = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
        result["models"][name] = summarize(scores, bins, args.bins)
        result.setdefault("files", {})[name] = [segmenter_path, *keypoint_paths]
        every = result["models"][name][-1]
        print(
            f"{name}: IoU {every['iou_mean']:.3f}, key points (segmenter masks) median "
            f"{every['error_segmenter_masks']['median_px']:.2f} px"
        )
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "by_height.json").write_text(json.dumps(result, indent=1) + "\n")
    plot(result, args.out / "by_height.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
