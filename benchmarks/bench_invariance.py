"""Invariance: do the planning outcomes depend on the simulation's numerical settings?

The same scenes and planners are run with the time step halved (1 -> 0.5 ms), the gripper
slowed (5 -> 2.5 cm/s) and the hold lengthened (0.25 -> 1 s), one change at a time, and each
scene's outcome is compared with the baseline run's. A physics that decides the result gives
the same outcome (target: at least 97 % of scenes agree for each change).

    .venv/bin/python benchmarks/bench_invariance.py --scenes 100 --seed 0 \
        --planner paper --planner tabgrasp --workers 2 --out results/invariance

Writes one ``bench planning`` folder per variant (resumable: ``--resume`` continues them) and
``invariance.json``: per variant and planner the scenes compared, outcomes that agree (the
success flag, and the failure reason too) with a Wilson interval, and the scenes that differ.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from tabgrasp.bench.planning import run_planning
from tabgrasp.bench.runner import read_rows
from tabgrasp.bench.stats import wilson_interval
from tabgrasp.sim import SceneConfig

#: Each variant changes one field of the baseline configuration.
VARIANTS = {
    "baseline": {},
    "timestep_0.5ms": {"timestep": 0.0005},
    "speed_2.5cm_s": {"gripper_speed": 0.025},
    "hold_1s": {"hold_time": 1.0},
}
TARGET_AGREEMENT = 0.97


def outcomes(folder: Path) -> dict[tuple[int, str], tuple[bool, str]]:
    """(seed, planner) -> (success, reason) of a finished run's rows."""
    rows = read_rows(folder / "scenes.jsonl")
    return {(r["seed"], r["planner"]): (bool(r["success"]), str(r["reason"])) for r in rows}


def compare(base: dict, other: dict, planner: str) -> dict:
    """Agreement of ``other`` with ``base`` over the scenes both ran for ``planner``."""
    keys = sorted(k for k in base if k[1] == planner and k in other)
    same_success = [k for k in keys if base[k][0] == other[k][0]]
    same_reason = [k for k in keys if base[k] == other[k]]
    n = len(keys)
    return {
        "scenes": n,
        "success_agrees": len(same_success),
        "success_agreement": len(same_success) / n if n else None,
        "success_agreement_wilson_95": list(wilson_interval(len(same_success), n)) if n else None,
        "reason_agrees": len(same_reason),
        "differs": [
            {"seed": k[0], "baseline": list(base[k]), "variant": list(other[k])}
            for k in keys
            if base[k] != other[k]
        ],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--planner", action="append", help="repeat (default: tabgrasp)")
    parser.add_argument("--physics", choices=("paper-replication", "faithful"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--variant", action="append", choices=sorted(VARIANTS))
    parser.add_argument("--out", type=Path, default=Path("results/invariance"))
    parser.add_argument("--resume", action="store_true")
    args = parser.parse_args()
    planners = args.planner or ["tabgrasp"]
    names = ["baseline"] + [v for v in (args.variant or VARIANTS) if v != "baseline"]
    base_config = SceneConfig() if args.physics is None else SceneConfig(physics=args.physics)
    runs = {}
    for name in names:
        config = dataclasses.replace(base_config, **VARIANTS[name])
        folder = args.out / name
        print(f"{name}: {VARIANTS[name] or 'the default settings'}", flush=True)
        run_planning(
            args.scenes,
            args.seed,
            planners,
            workers=args.workers,
            config=config,
            out=folder,
            resume=args.resume,
        )
        runs[name] = outcomes(folder)
    report = {
        "scenes": args.scenes,
        "seed": args.seed,
        "physics": base_config.physics,
        "planners": planners,
        "target_agreement": TARGET_AGREEMENT,
        "variants": {
            name: {
                "change": VARIANTS[name],
                **{p: compare(runs["baseline"], runs[name], p) for p in planners},
            }
            for name in names
            if name != "baseline"
        },
    }
    (args.out / "invariance.json").write_text(json.dumps(report, indent=2))
    for name, row in report["variants"].items():
        for planner in planners:
            r = row[planner]
            print(f"{name} {planner}: success agrees in {r['success_agrees']} of {r['scenes']}, "
                  f"reason in {r['reason_agrees']}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
