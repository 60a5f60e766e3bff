"""Where the 3D key point tail comes from: the learned masks or the key point network.

Reads two ``tabgrasp bench pulltabs`` runs on the same scenes, one with the segmenter's masks
(``--masks learned``, the default) and one with the simulator's (``--masks truth``), pairs
their tabs (by scene seed and tab), and writes per key point: the p95 of both runs, the p95
of the learned run over the tabs whose worse view's mask IoU is at least each of
``--iou-bins``, and how many of the learned run's worst tabs (above its p95) stay above that
p95 with the true masks. A scatter plot shows each tab's error with learned against true masks.

    .venv/bin/python benchmarks/pulltab_tail_by_mask.py results/pulltabs-30-v4 \\
        results/pulltabs-30-v4-truth --out results/pulltab-tail-by-mask
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

KEYPOINTS = ("k1", "k2", "k3", "k4", "k5")


def load_tabs(folder: Path, masks: str) -> dict[tuple[int, int], dict]:
    """(scene seed, tab index) -> record of the found tabs of one run made with ``masks``."""
    from tabgrasp.bench.pulltabs import read_tab_rows

    summary = Path(folder) / "summary.json"
    if not summary.is_file():
        raise ValueError(f"{folder} has no summary.json: not a bench pulltabs run")
    made_with = json.loads(summary.read_text())["run"]["config"]["masks"]
    if made_with != masks:
        raise ValueError(f"{folder} was run with --masks {made_with}, expected {masks}")
    return {
        (int(r["scene_seed"]), int(r["tab_index"])): r for r in read_tab_rows(folder) if r["found"]
    }


def paired_errors(learned: dict, truth: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, 5) errors (mm) with learned and true masks, and (N,) worse-view IoU, same tabs."""
    shared = sorted(set(learned) & set(truth))
    if not shared:
        raise ValueError("the two runs share no found tab: not the same scenes?")
    errors_learned = np.array([learned[k]["error_3d_mm"] for k in shared], dtype=float)
    errors_truth = np.array([truth[k]["error_3d_mm"] for k in shared], dtype=float)
    worse_iou = np.array([min(learned[k]["iou_refined"]) for k in shared], dtype=float)
    return errors_learned, errors_truth, worse_iou


def tail_summary(errors_learned, errors_truth, worse_iou, iou_bins) -> dict:
    """Per key point: both p95s, the learned p95 above each IoU bound, the tail's fate."""
    summary = {"tabs": int(len(worse_iou))}
    for index, name in enumerate(KEYPOINTS):
        learned, truth = errors_learned[:, index], errors_truth[:, index]
        p95 = float(np.percentile(learned, 95))
        tail = learned > p95
        by_iou = {}
        for bound in iou_bins:
            kept = worse_iou >= bound
            by_iou[f"{bound:g}"] = {
                "tabs": int(kept.sum()),
                "p95_mm": round(float(np.percentile(learned[kept], 95)), 3) if kept.any() else None,
            }
        summary[name] = {
            "learned_masks": {
                "median_mm": round(float(np.median(learned)), 3),
                "p95_mm": round(p95, 3),
            },
            "true_masks": {
                "median_mm": round(float(np.median(truth)), 3),
                "p95_mm": round(float(np.percentile(truth, 95)), 3),
            },
            "learned_p95_over_tabs_with_worse_iou_at_least": by_iou,
            "tail_tabs": int(tail.sum()),
            "tail_tabs_still_above_with_true_masks": int((truth[tail] > p95).sum()),
        }
    return summary


def plot(errors_learned, errors_truth, worse_iou, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(10, 4.5))
    for axis, index in zip(axes, (4, 2)):
        points = axis.scatter(
            errors_truth[:, index], errors_learned[:, index], c=worse_iou, s=10, cmap="viridis"
        )
        top = max(errors_learned[:, index].max(), errors_truth[:, index].max()) * 1.05
        axis.plot([0, top], [0, top], color="grey", lw=0.8)
        axis.set_xlabel(f"{KEYPOINTS[index]} error with true masks (mm)")
        axis.set_ylabel(f"{KEYPOINTS[index]} error with learned masks (mm)")
        axis.set_title(f"{KEYPOINTS[index]}: one dot per tab")
    figure.colorbar(points, ax=axes, label="worse view's mask IoU")
    figure.savefig(path, dpi=120)
    plt.close(figure)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("learned", type=Path, help="bench pulltabs output, learned masks")
    parser.add_argument("truth", type=Path, help="bench pulltabs output, --masks truth")
    parser.add_argument("--iou-bins", type=float, nargs="+", default=[0.0, 0.85, 0.9, 0.93])
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    errors_learned, errors_truth, worse_iou = paired_errors(
        load_tabs(args.learned, "learned"), load_tabs(args.truth, "truth")
    )
    summary = tail_summary(errors_learned, errors_truth, worse_iou, args.iou_bins)
    summary["runs"] = {"learned": str(args.learned), "truth": str(args.truth)}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    plot(errors_learned, errors_truth, worse_iou, args.out / "tail.png")
    print(json.dumps({k: summary[k] for k in ("tabs", "k5")}, indent=1))


if __name__ == "__main__":
    main()
