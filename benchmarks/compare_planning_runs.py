"""Compare planning runs scene by scene: successes, scenes won and lost, exact McNemar p.

Each run is a ``tabgrasp bench planning`` output folder (its ``scenes.jsonl``); runs are
compared on the scenes they share (by scene seed), one planner at a time. Also counts the
target tabs looked at twice (``goal_poses`` > 1) and whose detected k5 is within 0.9 mm (the
one the gripper went to: ``final_look_k5_error_mm`` after a final look, else the last entry of
``keypoint_error_mm``; a tab not found counts as missed).

A run may be several folders joined by commas (runs of other seeds: their scenes pooled).
With detected goals the comparison also pairs the final k5 errors (better / worse, Wilcoxon
signed-rank p, median / p95 of each) and splits the successes into edge and middle ports.

    .venv/bin/python benchmarks/compare_planning_runs.py \\
        results/planning-200-parametric-detected-v3 results/planning-200-parametric-detected-v4 \\
        --out results/planning-compare.json
    .venv/bin/python benchmarks/compare_planning_runs.py \\
        results/planning-200-parametric-final-look-v10,results/planning-200-s1-final-look-v10 \\
        results/planning-200-parametric-final-look-v11,results/planning-200-s1-final-look-v11
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy.stats import binomtest, wilcoxon

from tabgrasp.data.pulltabs import is_edge_port

K5_WITHIN_MM = 0.9


def load_run(folder: Path | str, planner: str) -> dict[int, dict]:
    """Scene seed -> record of ``planner`` in ``folder/scenes.jsonl`` (folders joined by
    commas: their scenes pooled; a scene seed in two of them is refused)."""
    pooled: dict[int, dict] = {}
    for part in str(folder).split(","):
        path = Path(part) / "scenes.jsonl"
        if not path.is_file():
            raise ValueError(f"{path} does not exist: not a bench planning output folder")
        records = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
        run = {int(r["seed"]): r for r in records if r["planner"] == planner}
        if set(run) & set(pooled):
            raise ValueError(f"{part} repeats scenes of the runs joined before it")
        pooled.update(run)
    return pooled


def final_k5_error_mm(record: dict) -> float | None:
    """The detected k5's error (mm) of the goal the gripper ended on: the final look's when
    the run took one, else the first detection's; None when the tab was not found."""
    if record.get("final_look_k5_error_mm") is not None:
        return float(record["final_look_k5_error_mm"])
    errors = record.get("keypoint_error_mm")
    return None if not errors or errors[-1] is None else float(errors[-1])


def k5_within(record: dict) -> bool:
    """Whether that k5 is within ``K5_WITHIN_MM`` (a tab not found is not)."""
    error = final_k5_error_mm(record)
    return error is not None and error < K5_WITHIN_MM


def run_counts(records: dict[int, dict]) -> dict:
    return {
        "scenes": len(records),
        "successes": sum(bool(r["success"]) for r in records.values()),
        "looked_twice": sum(int(r.get("goal_poses", 1)) > 1 for r in records.values()),
        "k5_within_0_9_mm": sum(k5_within(r) for r in records.values()),
    }


def compare(before: dict[int, dict], after: dict[int, dict]) -> dict:
    """``after`` against ``before`` on the scenes they share.

    Returns
    -------
    dict
        Won / lost scenes and the exact two-sided McNemar p; ``by_place``: per edge and
        middle ports the scenes, successes and the paired final k5 (as ``final_k5``);
        ``failures_after``: the failure reasons of ``after`` counted; ``final_k5``: the
        final k5 errors of the scenes both found, paired (:func:`_paired_k5`; None without
        detected goals).
    """
    shared = sorted(set(before) & set(after))
    if not shared:
        raise ValueError("the two runs share no scene")
    won = sum(1 for s in shared if after[s]["success"] and not before[s]["success"])
    lost = sum(1 for s in shared if before[s]["success"] and not after[s]["success"])
    p = binomtest(won, won + lost, 0.5).pvalue if won + lost else 1.0
    result = {"shared_scenes": len(shared), "won": won, "lost": lost, "mcnemar_p": float(p)}
    result["by_place"] = {
        place: {
            "scenes": len(scenes),
            "successes_before": sum(bool(before[s]["success"]) for s in scenes),
            "successes_after": sum(bool(after[s]["success"]) for s in scenes),
            "final_k5": _paired_k5(scenes, before, after),
        }
        for place, scenes in _by_place(shared, before).items()
    }
    reasons = [after[s].get("reason", "unrecorded") for s in shared if not after[s]["success"]]
    result["failures_after"] = {r: reasons.count(r) for r in sorted(set(reasons))}
    result["final_k5"] = _paired_k5(shared, before, after)
    return result


def _by_place(scenes: list[int], records: dict[int, dict]) -> dict[str, list[int]]:
    edge = [s for s in scenes if is_edge_port(int(records[s]["target_port"]))]
    return {"edge": edge, "middle": [s for s in scenes if s not in set(edge)]}


def _paired_k5(scenes: list[int], before: dict[int, dict], after: dict[int, dict]) -> dict | None:
    """The final k5 errors of the scenes both runs found, paired (None: no detected goals)."""
    pairs = [(final_k5_error_mm(before[s]), final_k5_error_mm(after[s])) for s in scenes]
    pairs = np.array([p for p in pairs if None not in p], dtype=float).reshape(-1, 2)
    if not len(pairs):
        return None
    first, second = pairs[:, 0], pairs[:, 1]
    moved = first != second
    return {
        "scenes": len(pairs),
        "before_median_p95_mm": [float(np.median(first)), float(np.percentile(first, 95))],
        "after_median_p95_mm": [float(np.median(second)), float(np.percentile(second, 95))],
        "better": int(np.sum(second < first)),
        "worse": int(np.sum(second > first)),
        "wilcoxon_p": float(wilcoxon(first[moved], second[moved]).pvalue) if moved.any() else 1.0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", help="a run folder, or several joined by commas")
    parser.add_argument("after", nargs="+", help="run folders (each may be comma-joined)")
    parser.add_argument("--planner", default="tabgrasp")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    before = load_run(args.before, args.planner)
    result = {"before": str(args.before), "counts": {str(args.before): run_counts(before)}}
    result["comparisons"] = {}
    for folder in args.after:
        after = load_run(folder, args.planner)
        result["counts"][str(folder)] = run_counts(after)
        result["comparisons"][str(folder)] = compare(before, after)
        c = result["comparisons"][str(folder)]
        print(f"{folder}: won {c['won']}, lost {c['lost']}, McNemar p {c['mcnemar_p']:.3f}")
        if c["final_k5"]:
            k5 = c["final_k5"]
            print(
                f"  final k5 median / p95 {k5['before_median_p95_mm'][0]:.2f} / "
                f"{k5['before_median_p95_mm'][1]:.2f} -> {k5['after_median_p95_mm'][0]:.2f} / "
                f"{k5['after_median_p95_mm'][1]:.2f} mm; better {k5['better']}, worse "
                f"{k5['worse']}, Wilcoxon p {k5['wilcoxon_p']:.2g}"
            )
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
