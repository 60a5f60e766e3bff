"""How the loop's success depends on the detected tip: success rate by the target's k5 error.

The paper's success test asks the gripper tip to end within 1 mm of the true ``p_p``, and the
planner steers to the detected one, so a scene's tip error is about its target's k5 error.
This script reads ``tabgrasp bench planning --goals detected...`` runs (``scenes.jsonl``),
bins the scenes by the target's 3D k5 error (the last entry of ``keypoint_error_mm``) and
reports the success rate per bin, the share of the found targets under each bin edge, the
correlation of the scenes' tip error with their k5 error and the k5 error at which success
falls through one half (linear interpolation of the binned rates). It says
which k5 figure the loop needs: a share within ~0.9 mm, not the p95.

    .venv/bin/python benchmarks/loop_success_by_k5.py results/planning-200-parametric-detected-v6 \\
        results/planning-200-s1-detected-v6 --out results/loop-by-k5-v6

Writes ``summary.json`` and ``success_by_k5.png`` to ``--out``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from compare_planning_runs import load_run

DEFAULT_EDGES_MM = (0.0, 0.5, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.5, 2.0)


def target_k5_success_and_tip(records: dict[int, dict]) -> tuple[np.ndarray, ...]:
    """(n,) k5 errors (mm; NaN: tab not found), (n,) successes and (n,) tip errors (mm; NaN:
    the run never moved) of one run's scenes."""
    k5, success, tip = [], [], []
    for record in records.values():
        errors = record.get("keypoint_error_mm") or [None]
        value, tip_error = errors[-1], record.get("tip_error")
        k5.append(np.nan if value is None else float(value))
        tip.append(np.nan if tip_error is None else 1e3 * float(tip_error))
        success.append(bool(record["success"]))
    return np.asarray(k5, dtype=float), np.asarray(success, dtype=bool), np.asarray(tip, float)


def binned_success(k5: np.ndarray, success: np.ndarray, edges) -> list[dict]:
    """Scenes and success rate per k5 bin ``[edges[i], edges[i+1])``, the last bin open."""
    bounds = [*edges, np.inf]
    rows = []
    for low, high in zip(bounds[:-1], bounds[1:]):
        inside = (k5 >= low) & (k5 < high)
        count = int(inside.sum())
        rows.append(
            {
                "k5_from_mm": float(low),
                "k5_to_mm": None if np.isinf(high) else float(high),
                "scenes": count,
                "successes": int(success[inside].sum()),
                "success_rate": float(success[inside].mean()) if count else None,
            }
        )
    return rows


def half_success_k5(rows: list[dict]) -> float | None:
    """The k5 error (mm) at which the binned success rate first falls through 0.5.

    Bins are placed at their centres; None if the rate never falls through one half.
    """
    centres, rates = [], []
    for row in rows:
        if row["success_rate"] is None or row["k5_to_mm"] is None:
            continue
        centres.append(0.5 * (row["k5_from_mm"] + row["k5_to_mm"]))
        rates.append(row["success_rate"])
    for i in range(1, len(rates)):
        if rates[i - 1] >= 0.5 > rates[i]:
            share = (rates[i - 1] - 0.5) / (rates[i - 1] - rates[i])
            return float(centres[i - 1] + share * (centres[i] - centres[i - 1]))
    return None


def summarise(runs: list[Path], planner: str, edges) -> dict:
    parts, per_run = [], {}
    for folder in runs:
        k5, success, tip = target_k5_success_and_tip(load_run(folder, planner))
        if len(k5) == 0:
            raise ValueError(f"{folder} has no scene of planner {planner!r}")
        parts.append((k5, success, tip))
        per_run[str(folder)] = {"scenes": len(k5), "successes": int(success.sum())}
    k5, success, tip = (np.concatenate(column) for column in zip(*parts))
    found = np.isfinite(k5)
    both = found & np.isfinite(tip)
    correlation = float(np.corrcoef(k5[both], tip[both])[0, 1]) if both.sum() > 2 else None
    rows = binned_success(k5, success, edges)
    return {
        "planner": planner,
        "runs": per_run,
        "scenes": len(k5),
        "successes": int(success.sum()),
        "targets_not_found": int((~found).sum()),
        "successes_without_a_found_target": int(success[~found].sum()),
        "target_k5_mm": {
            "median": float(np.median(k5[found])),
            "p95": float(np.percentile(k5[found], 95)),
            "share_within": {f"{e:g}": float(np.mean(k5[found] < e)) for e in edges[1:]},
        },
        "tip_error_k5_correlation": correlation,
        "bins": rows,
        "half_success_k5_mm": half_success_k5(rows),
    }


def plot(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in summary["bins"] if r["scenes"]]
    labels = [
        f"{r['k5_from_mm']:g}-{r['k5_to_mm']:g}" if r["k5_to_mm"] else f">{r['k5_from_mm']:g}"
        for r in rows
    ]
    fig, axis = plt.subplots(figsize=(8, 4))
    bars = axis.bar(labels, [r["success_rate"] for r in rows], color="tab:blue")
    for bar, row in zip(bars, rows):
        axis.annotate(
            f"n={row['scenes']}",
            (bar.get_x() + bar.get_width() / 2, bar.get_height()),
            ha="center",
            va="bottom",
            fontsize=8,
        )
    axis.set_xlabel("target k5 error (mm)")
    axis.set_ylabel("loop success rate")
    axis.set_ylim(0, 1.1)
    axis.set_title(f"{summary['planner']}: {summary['successes']} of {summary['scenes']} scenes")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _mm(value: float | None) -> str:
    return "none" if value is None else f"{value:.2f} mm"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="bench planning output folders")
    parser.add_argument("--planner", default="tabgrasp")
    parser.add_argument(
        "--edges",
        type=float,
        nargs="+",
        default=list(DEFAULT_EDGES_MM),
        help="k5 bin edges, mm, ascending from 0",
    )
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    edges = list(args.edges)
    if len(edges) < 2 or edges[0] != 0 or np.any(np.diff(edges) <= 0):
        raise ValueError("--edges must rise strictly from 0 (at least two edges)")
    summary = summarise(args.runs, args.planner, edges)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1))
    plot(summary, args.out / "success_by_k5.png")
    k5 = summary["target_k5_mm"]
    print(
        f"{summary['successes']}/{summary['scenes']} successes; target k5 median "
        f"{k5['median']:.2f} mm, p95 {k5['p95']:.2f} mm, within 0.9 mm "
        f"{100 * k5['share_within'].get('0.9', float('nan')):.1f} %; success falls through "
        f"one half at k5 {_mm(summary['half_success_k5_mm'])}; tip error against k5 "
        f"correlation {summary['tip_error_k5_correlation']}"
    )
    for row in summary["bins"]:
        if row["scenes"]:
            print(f"  k5 from {row['k5_from_mm']:g} mm: {row['successes']}/{row['scenes']}")


if __name__ == "__main__":
    main()
