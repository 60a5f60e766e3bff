"""Final-look corrections moved straight against planned, scene by scene.

A ``--goals detected-final-look`` run moves the gripper to the merged p_p once it has looked
again. Before ``PLANNED_CORRECTION_ABOVE`` existed that move was always a straight line; now a
correction longer than it is planned by the strategy (over the cables on the new footprint).
This script reruns the scenes of stored final-look runs whose correction exceeded ``--above``
both ways, from the same detection: ``straight`` must give the stored record back (the runs
are deterministic, so this checks that the rerun is the stored run), ``planned`` is the new
rule. Every other scene takes the same straight move under both rules, so the stored
successes with the rerun scenes' planned outcomes are what the run gives with the planned rule.
The stored runs are older than the final look's second pose (``look_again(...,
second_look=True)``), so the reruns look from the first pose alone, as they did.

    .venv/bin/python benchmarks/final_look_corrections.py \\
        --segmenter-weights benchmarks/results/pulltab-finetune-seg-h8/pulltab_seg_base.pt \\
        benchmarks/results/planning-200-parametric-final-look-v9 \\
        benchmarks/results/planning-200-s1-final-look-v9 --out results/final-look-corrections-v9

JSON (``corrections.json``: per run the counts, per rerun scene both outcomes) and a table on
stdout. ``--segmenter-weights`` / ``--keypoint-weights``: the models the runs were made with
(their ``run.pulltab_models`` hashes are checked against them; runs older than that record,
the v9 ones among them, cannot be checked: give the weights they were made with, as above).
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
from pathlib import Path

from tqdm import tqdm

from compare_planning_runs import load_run
from tabgrasp.bench.planning import PLANNED_CORRECTION_ABOVE, goal_source
from tabgrasp.bench.stats import wilson_interval

# The straight rerun's tip error against the stored one. On another CPU (AVX-512 or not) the
# float arithmetic of the networks and the simulator differs: tips moved by up to 6 um, no
# outcome changed (the v9 runs rerun on an AMD EPYC), so this is a tolerance, not equality.
TIP_MATCH_M = 1e-5


def rerun_scene(seed: int, source, planner: str, plan_above: float) -> dict:
    """Both corrections of one scene from one detection: ``{"straight": r, "planned": r}``."""
    from tabgrasp.bench.goals import SceneWithGoals
    from tabgrasp.planning.loop import run_strategy
    from tabgrasp.planning.strategies import strategy
    from tabgrasp.sim import SceneConfig, make_scene

    scene = make_scene(seed, SceneConfig(tab_model="parametric"))
    estimate = source(scene)
    runs = {}
    for label, above in (("straight", None), ("planned", plan_above)):
        planned = SceneWithGoals(scene, estimate)
        runs[label] = run_strategy(
            planned,
            strategy(planner),
            final_goal=source.final_goal,
            plan_correction_above=above,
        )
    return runs


def outcome(record: dict) -> dict:
    keys = ("success", "reason", "tip_error", "final_look_correction_mm")
    return {key: record.get(key) for key in keys} | {
        "final_correction_planned": bool(record.get("final_correction_planned"))
    }


def same_outcome(stored: dict, rerun: dict) -> bool:
    """Whether a rerun gave the stored run's outcome (success, reason, tip error)."""
    return (
        stored["success"] == rerun["success"]
        and stored["reason"] == rerun["reason"]
        and abs(float(stored["tip_error"]) - float(rerun["tip_error"])) <= TIP_MATCH_M
    )


def summarise_run(stored: dict[int, dict], reruns: dict[int, dict]) -> dict:
    """Counts of one run: its stored successes, and with the rerun scenes planned."""
    successes = sum(bool(r["success"]) for r in stored.values())
    planned = successes + sum(
        int(bool(r["planned"]["success"])) - int(bool(stored[seed]["success"]))
        for seed, r in reruns.items()
    )
    won = sum(r["planned"]["success"] and not stored[s]["success"] for s, r in reruns.items())
    lost = sum(stored[s]["success"] and not r["planned"]["success"] for s, r in reruns.items())
    n = len(stored)
    return {
        "scenes": n,
        "rerun_scenes": len(reruns),
        "straight_reproduces_stored": sum(
            same_outcome(stored[s], r["straight"]) for s, r in reruns.items()
        ),
        "planned_corrections": sum(
            r["planned"]["final_correction_planned"] for r in reruns.values()
        ),
        "won": won,
        "lost": lost,
        "successes_straight": successes,
        "successes_planned": planned,
        "wilson_95_planned": list(wilson_interval(planned, n)),
    }


def check_run(summary: dict, folder: Path, source) -> None:
    """Refuse a run this script cannot compare: another goal mode, other models, or
    corrections already planned."""
    run = summary["run"]
    if run.get("goals") != "detected-final-look" or run.get("perception") is not None:
        raise SystemExit(f"{folder} is not a detected-final-look run on the simulator's cables")
    stored = run.get("pulltab_models")
    if stored is None:
        print(f"{folder}: no pulltab_models record; rerun with the weights given", file=sys.stderr)
    elif stored != source.describe():
        raise SystemExit(f"{folder} was run with other pull tab models: pass its weights")
    # its stored records are the planned rule's, so "straight reproduces stored" cannot hold
    if (run.get("goal_looks") or {}).get("planned_correction_above_m") is not None:
        raise SystemExit(f"{folder} already planned its corrections: it is the planned run itself")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="detected-final-look run folders")
    parser.add_argument("--planner", default="tabgrasp")
    parser.add_argument("--above", type=float, default=0.5, help="rerun corrections over this (mm)")
    parser.add_argument("--segmenter-weights", type=Path)
    parser.add_argument("--keypoint-weights", type=Path, action="append")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    if not 0.0 < args.above < float("inf"):
        parser.error("--above must be a positive length in mm")
    if args.above * 1e-3 > PLANNED_CORRECTION_ABOVE:
        parser.error(
            f"--above must not exceed the planned rule's {PLANNED_CORRECTION_ABOVE * 1e3} mm"
        )
    # before the first render (see tabgrasp.perception.load_pulltab_models); the stored runs
    # are older than the final look's second pose, so their final look is the first pose alone
    weights = (args.segmenter_weights, args.keypoint_weights)
    source = copy.copy(goal_source("detected-final-look", *weights))  # shares the loaded models
    source.final_second_look = False
    source.final_poses = None
    result = {"planned_correction_above_m": PLANNED_CORRECTION_ABOVE, "runs": {}}
    for folder in args.runs:
        check_run(json.loads((folder / "summary.json").read_text()), folder, source)
        stored = load_run(folder, args.planner)
        chosen = [
            s for s, r in stored.items() if (r.get("final_look_correction_mm") or 0) > args.above
        ]
        reruns = {}
        for seed in tqdm(chosen, desc=folder.name):
            runs = rerun_scene(seed, source, args.planner, PLANNED_CORRECTION_ABOVE)
            reruns[seed] = {label: outcome(r) for label, r in runs.items()}
        counts = summarise_run(stored, reruns)
        result["runs"][str(folder)] = {"counts": counts, "scenes": reruns}
        print(
            f"{folder}: {counts['rerun_scenes']} scenes rerun (straight reproduces "
            f"{counts['straight_reproduces_stored']}), {counts['planned_corrections']} planned; "
            f"won {counts['won']}, lost {counts['lost']}; successes "
            f"{counts['successes_straight']} -> {counts['successes_planned']} of {counts['scenes']}"
        )
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "corrections.json").write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
