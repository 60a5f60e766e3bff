"""``tabgrasp bench reseat``: the whole job (plan, grasp, pull, reseat) over N scenes."""

from __future__ import annotations

import argparse
from pathlib import Path

from .options import add_execution_options, add_rest_shape_option, backend_from


def bench_reseat(args: argparse.Namespace) -> int:
    from ..bench.reseat import run_reseat_bench
    from ..sim import SceneConfig

    summary = run_reseat_bench(
        args.scenes,
        args.seed,
        args.planner or ["tabgrasp"],
        args.workers,
        config=SceneConfig(tab_model=args.tabs, cable_rest_shape=args.rest_shape),
        physics=args.physics,
        out=args.out,
        progress=not args.quiet,
        resume=args.resume,
        scene_timeout_s=args.scene_timeout,
        backend=backend_from(args),
        goal_error_mm=args.goal_error_mm,
    )
    for name, row in summary["planners"].items():
        low, high = row["wilson_95"]
        funnel = " > ".join(
            f"{stage} {row['funnel'][stage]['reached']}" for stage in summary["stages"]
        )
        print(
            f"{name:>12}: reseated {100 * row['success_rate']:5.1f} % [{100 * low:.1f}, "
            f"{100 * high:.1f}]  {funnel}  first failures {row['first_failures']}"
        )
    print(f"wall time {summary['run']['wall_time_s']:.0f} s; results in {args.out}")
    return 0


def add_reseat_command(bench) -> None:
    """Register ``bench reseat`` on the ``bench`` subparsers."""
    reseat = bench.add_parser(
        "reseat", help="plan, grasp the tab, pull the module out and seat it again"
    )
    reseat.add_argument("--scenes", type=int, default=100)
    reseat.add_argument("--seed", type=int, default=0)
    reseat.add_argument(
        "--planner", action="append", help="as bench planning's; repeat for several"
    )
    add_execution_options(reseat, workers=2, scene_timeout=True)
    reseat.add_argument("--out", type=Path, default=Path("results/reseat"))
    reseat.add_argument("--quiet", action="store_true", help="no progress bar")
    reseat.add_argument(
        "--resume", action="store_true", help="continue the run in --out (its scenes.jsonl)"
    )
    reseat.add_argument("--tabs", choices=["boxes", "parametric"], default="boxes")
    reseat.add_argument(
        "--physics",
        choices=["faithful", "paper-replication"],
        default="paper-replication",
        help="scene physics (as bench planning's)",
    )
    add_rest_shape_option(reseat)
    reseat.add_argument(
        "--goal-error-mm",
        type=float,
        default=0.0,
        help="move the robot's key points of the target tab (so p_p, p_f) by this many mm in "
        "a random direction per scene: the tolerance the job has (stages judged on the truth)",
    )
    reseat.set_defaults(run=bench_reseat)
