"""``tabgrasp run``: the integrated robot job over N scenes, everything perceived."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..bench.truth_inputs import TRUTH_INPUTS
from ..sim.config import PHYSICS_MODELS
from .options import add_execution_options, add_rest_shape_option, backend_from


def run(args: argparse.Namespace) -> int:
    from ..bench.integrated import run_integrated
    from ..sim import SceneConfig

    summary = run_integrated(
        args.scenes,
        args.seed,
        out=args.out,
        rig=args.rig,
        scan=args.scan,
        planner=args.planner,
        workers=args.workers,
        progress=not args.no_progress,
        resume=args.resume,
        scene_timeout_s=args.scene_timeout,
        backend=backend_from(args),
        truth_inputs=args.truth or (),
        config=SceneConfig(physics=args.physics, cable_rest_shape=args.rest_shape),
    )
    row = summary["planners"][args.planner]
    funnel = ", ".join(f"{stage} {s['reached']}" for stage, s in row["funnel"].items())
    chosen = row["target_chosen_right"]["count"]
    print(
        f"{row['successes']} of {row['scenes']} reseated ({100 * row['success_rate']:.1f} %, "
        f"Wilson {100 * row['wilson_95'][0]:.1f}-{100 * row['wilson_95'][1]:.1f} %); "
        f"funnel: {funnel}; target cable chosen right {chosen}; {args.out}/summary.json"
    )
    return 0


def add_commands(commands) -> None:
    """Register ``run`` on the ``tabgrasp`` parser's subparsers."""
    parser = commands.add_parser(
        "run",
        help="the integrated job: calibrate, perceive, plan, push, look again, grasp, reseat",
    )
    parser.add_argument("--scenes", type=int, default=10, help="number of scenes")
    parser.add_argument("--seed", type=int, default=0, help="run seed (scenes and the rig)")
    parser.add_argument(
        "--out", type=Path, default=Path("results/integrated"), help="output folder"
    )
    parser.add_argument(
        "--rig", type=Path, help="the rig file (default OUT/rig.json, calibrated if missing)"
    )
    parser.add_argument("--scan", choices=("local", "global"), default="local")
    parser.add_argument("--planner", default="tabgrasp")
    parser.add_argument(
        "--truth",
        action="append",
        choices=TRUTH_INPUTS,
        help="replace this perceived input by the simulator's truth (repeat for several): "
        "what each perceived input costs",
    )
    parser.add_argument(
        "--physics",
        choices=PHYSICS_MODELS,
        default="paper-replication",
        help="scene physics (as bench planning's)",
    )
    add_rest_shape_option(parser)
    add_execution_options(parser, workers=1, scene_timeout=True)
    parser.add_argument("--resume", action="store_true", help="continue OUT/scenes.jsonl")
    parser.add_argument("--no-progress", action="store_true")
    parser.set_defaults(run=run)
