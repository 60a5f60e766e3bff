"""Compare planning runs scene by scene: successes, scenes won and lost, exact McNemar p.

Each run is a ``tabgrasp bench planning`` output folder (its ``scenes.jsonl``); runs are
compared on the scenes they share (by scene seed), one planner at a time. Also counts the
target tabs looked at twice (``goal_poses`` > 1) and whose detected k5 is within 0.9 mm (the
one the gripper went to: ``final_look_k5_error_mm`` after a final look, else the last entry of
``keypoint_error_mm``; a tab not found counts as missed).

    .venv/bin/python benchmarks/compare_planning_runs.py \\
        results/planning-200-parametric-detected-v3 results/planning-200-parametric-detected-v4 \\
        --out results/planning-compare.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from scipy.stats import binomtest

K5_WITHIN_MM = 0.9


def load_run(folder: Path, planner: str) -> dict[int, dict]:
    """Scene seed -> record of ``planner`` in ``folder/scenes.jsonl``."""
    path = Path(folder) / "scenes.jsonl"
    if not path.is_file():
        raise ValueError(f"{path} does not exist: not a bench planning output folder")
    records = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return {int(r["seed"]): r for r in records if r["planner"] == planner}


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
    """Won / lost scenes of ``after`` against ``before`` and the exact two-sided McNemar p."""
    shared = sorted(set(before) & set(after))
    if not shared:
        raise ValueError("the two runs share no scene")
    won = sum(1 for s in shared if after[s]["success"] and not before[s]["success"])
    lost = sum(1 for s in shared if before[s]["success"] and not after[s]["success"])
    p = binomtest(won, won + lost, 0.5).pvalue if won + lost else 1.0
    return {"shared_scenes": len(shared), "won": won, "lost": lost, "mcnemar_p": float(p)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path, nargs="+")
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
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
