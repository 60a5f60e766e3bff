"""How stiff the bundle hold of the cable ends is, and what it does to the planners.

Each cable's end is held at its bundle point by a MuJoCo equality (``SceneConfig.
bundle_hold_timeconst``, MuJoCo's 20 ms default). On a chain this light the default is soft:
pushes drag the ends. This runs the same scenes at several time constants and reports, per
planner, the success rate, the failure reasons and how far the ends were dragged
(``Outcome.max_end_drift``), as JSON.

    .venv/bin/python benchmarks/bench_bundle_hold.py --scenes 30 --seed 7 \
        --timeconst 0.02 --timeconst 0.005 --timeconst 0.002 --out results/bundle-hold.json
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from tabgrasp.bench.planning import scene_seed
from tabgrasp.planning.loop import run_strategy
from tabgrasp.planning.strategies import strategy
from tabgrasp.sim import SceneConfig, make_scene


def run(n_scenes: int, seed: int, timeconsts: list[float], planners: list[str]) -> dict:
    results = {}
    for timeconst in timeconsts:
        config = replace(SceneConfig(), bundle_hold_timeconst=timeconst)
        rows = {name: [] for name in planners}
        for index in tqdm(range(n_scenes), desc=f"{timeconst * 1e3:g} ms"):
            scene = make_scene(scene_seed(seed, index), config)
            for name in planners:
                record = run_strategy(scene, strategy(name))
                rows[name].append((record["success"], record["reason"], record["max_end_drift"]))
        results[f"{timeconst:g}"] = {
            name: {
                "success_rate": float(np.mean([r[0] for r in runs])),
                "reasons": dict(Counter(r[1] for r in runs)),
                "end_drift_mm_median": float(np.median([r[2] for r in runs]) * 1e3),
                "end_drift_mm_p90": float(np.percentile([r[2] for r in runs], 90) * 1e3),
            }
            for name, runs in rows.items()
        }
    return {"scenes": n_scenes, "seed": seed, "results": results}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", type=int, default=30)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--timeconst", type=float, action="append", help="s; repeatable")
    parser.add_argument("--planner", action="append", help="default: paper and tabgrasp")
    parser.add_argument("--out", type=Path, default=Path("results/bundle-hold.json"))
    args = parser.parse_args()
    summary = run(
        args.scenes,
        args.seed,
        args.timeconst or [0.02, 0.005, 0.002],
        args.planner or ["paper", "tabgrasp"],
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=1) + "\n")
    for timeconst, by_planner in summary["results"].items():
        for name, row in by_planner.items():
            print(
                f"{float(timeconst) * 1e3:5.1f} ms {name:>10}: {100 * row['success_rate']:5.1f} %"
                f" {row['reasons']} end drift {row['end_drift_mm_median']:.1f} mm median,"
                f" {row['end_drift_mm_p90']:.1f} mm p90"
            )


if __name__ == "__main__":
    main()
