"""``tabgrasp bench ...``: the N-scene benchmarks and their comparison."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ..perception.cables import MASK_SOURCES, PERCEPTION_MODES, SCAN_MODES
from ..planning.goals import GOAL_SOURCES
from .options import (
    add_execution_options,
    add_pulltab_weights_options,
    add_rest_shape_option,
    backend_from,
)
from .reseat import add_reseat_command


def bench_planning(args: argparse.Namespace) -> int:
    from ..bench import run_planning
    from ..sim import SceneConfig

    summary = run_planning(
        args.scenes,
        args.seed,
        args.planner or ["paper"],
        args.workers,
        config=SceneConfig(
            tab_model=args.tabs, physics=args.physics, cable_rest_shape=args.rest_shape
        ),
        out=args.out,
        progress=not args.quiet,
        perception=args.perception,
        goals=args.goals,
        segmenter_weights=args.segmenter_weights,
        keypoint_weights=args.keypoint_weights,
        resume=args.resume,
        scene_timeout_s=args.scene_timeout,
        backend=backend_from(args),
    )
    for name, row in summary["planners"].items():
        low, high = row["wilson_95"]
        print(
            f"{name:>40}: {100 * row['success_rate']:5.1f} % [{100 * low:.1f}, {100 * high:.1f}]"
            f"  failures {row['failures']}"
            f"  median plan {row['median_planning_time_s'] * 1e3:.1f} ms"
        )
    print(f"wall time {summary['run']['wall_time_s']:.0f} s; results in {args.out}")
    return 0


def bench_perception(args: argparse.Namespace) -> int:
    from ..bench.perception import PerceptionConfig, run_perception

    configs = [
        PerceptionConfig(scan=scan, masks=masks)
        for scan in args.scan or ["local"]
        for masks in args.masks or ["truth"]
    ]
    summary = run_perception(
        args.scenes,
        args.seed,
        configs,
        out=args.out,
        progress=not args.quiet,
        resume=args.resume,
        workers=args.workers,
        backend=backend_from(args),
        scene_timeout_s=args.scene_timeout,
    )
    for name, row in summary["pipelines"].items():
        failed = f"; {row['crashed']} scenes crashed, {row['timeout']} timed out"
        if not row["scenes"]:  # every scene crashed or timed out: no median to print
            print(f"{name:>16}: no scene evaluated{failed}")
            continue
        timings = row["median_timings_s"]
        print(
            f"{name:>16}: Chamfer {row['median_chamfer_mm']:.2f} mm, completeness "
            f"{100 * row['median_completeness']:.1f} % (near target "
            f"{100 * (row['median_completeness_near'] or 0):.1f} %), purity "
            f"{100 * (row['mean_purity'] or 0):.1f} %, mask IoU {row['mean_mask_iou']:.3f}, "
            f"ray casting {1e3 * timings['ray_casting']:.0f} ms, trace "
            f"{1e3 * timings['trace']:.0f} ms" + (failed if row["crashed"] + row["timeout"] else "")
        )
    print(f"results in {args.out}")
    return 0


def bench_pulltabs(args: argparse.Namespace) -> int:
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # see train_cable_seg
    from ..bench.pulltabs import PullTabBenchConfig, run_pulltabs

    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    config = PullTabBenchConfig(
        distance=args.distance,
        height=args.height,
        extra_heights=tuple(args.extra_height or ()),
        second_look_below=args.second_look_below,
        masks=args.masks,
        flip_average=not args.no_flip_average,
        max_tabs_per_scene=args.max_tabs_per_scene,
        ports=args.ports,
    )
    if args.masks == "truth" and args.segmenter_weights is not None:
        raise ValueError("--segmenter-weights has no use with --masks truth (no segmenter runs)")
    summary = run_pulltabs(
        args.scenes,
        args.seed,
        args.out,
        config,
        progress=not args.quiet,
        resume=args.resume,
        segmenter_weights=args.segmenter_weights,
        keypoint_weights=args.keypoint_weights,
        workers=args.workers,
        backend=backend_from(args),
        scene_timeout_s=args.scene_timeout,
    )
    failed = summary["failed_scenes"]
    if failed:
        reasons = ", ".join(f"scene {f['scene_index']} {f['reason']}" for f in failed)
        print(f"{len(failed)} of {args.scenes} scenes not evaluated: {reasons}")
    if not summary["found"]:
        print(f"0/{summary['tabs']} tabs found; results in {args.out}")
        return 0
    error = summary["error_3d_mm"]
    print(
        f"{summary['found']}/{summary['tabs']} tabs found, "
        f"{summary['rejected_keypoints']} key points rejected; 3D error median "
        f"{error['all']['median']:.2f} mm, p95 {error['all']['p95']:.2f} mm "
        f"(k5 {error['k5']['median']:.2f} / {error['k5']['p95']:.2f} mm); "
        f"{summary['time_per_tab_ms']['median']:.0f} ms per tab; results in {args.out}"
    )
    return 0


def add_commands(commands) -> None:
    """Register these subcommands on the ``tabgrasp`` parser's subparsers."""
    bench = commands.add_parser("bench", help="benchmarks").add_subparsers(
        dest="bench", required=True
    )
    planning = bench.add_parser("planning", help="the N-scene planning benchmark")
    planning.add_argument("--scenes", type=int, default=100)
    planning.add_argument("--seed", type=int, default=0)
    planning.add_argument(
        "--planner",
        action="append",
        help="paper, straight, avoid, tabgrasp or paper+<improvement>...; repeat for several",
    )
    add_execution_options(planning, workers=2, scene_timeout=True)
    planning.add_argument("--out", type=Path, default=Path("results/planning"))
    planning.add_argument("--quiet", action="store_true", help="no progress bar")
    planning.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out: keep its scenes.jsonl, run the scenes it lacks",
    )
    planning.add_argument(
        "--perception",
        choices=PERCEPTION_MODES,
        help="plan on perceived (traced) cables instead of the simulator's clouds",
    )
    planning.add_argument(
        "--goals",
        choices=GOAL_SOURCES,
        default="truth",
        help="p_p, p_f from the simulator or the detected pull tab (looked at again once the "
        "gripper has pushed the cables down and arrived; needs --tabs parametric)",
    )
    planning.add_argument(
        "--tabs",
        choices=["boxes", "parametric"],
        default="boxes",
        help="pull tab model of the scenes (the published figures use boxes)",
    )
    planning.add_argument(
        "--physics",
        choices=["faithful", "paper-replication"],
        default="paper-replication",
        help="scene physics: physical ties and sampled slack, or the model of the published "
        "figures (soft end holds; the default, docs/decisions/0019)",
    )
    add_rest_shape_option(planning)
    add_pulltab_weights_options(planning, "with --goals detected: ")
    planning.set_defaults(run=bench_planning)
    add_reseat_command(bench)

    perception = bench.add_parser("perception", help="cable perception against the truth")
    perception.add_argument("--scenes", type=int, default=10)
    perception.add_argument("--seed", type=int, default=0)
    perception.add_argument("--scan", action="append", choices=SCAN_MODES)
    perception.add_argument("--masks", action="append", choices=MASK_SOURCES)
    perception.add_argument("--out", type=Path, default=Path("results/perception"))
    perception.add_argument("--quiet", action="store_true", help="no progress bar")
    perception.add_argument(
        "--resume", action="store_true", help="continue the run in --out where it stopped"
    )
    add_execution_options(perception, workers=1, scene_timeout=True)
    perception.set_defaults(run=bench_perception)

    pulltabs_bench = bench.add_parser("pulltabs", help="pull tab detection against the truth")
    pulltabs_bench.add_argument("--scenes", type=int, default=30)
    pulltabs_bench.add_argument("--seed", type=int, default=0)
    pulltabs_bench.add_argument("--masks", choices=MASK_SOURCES, default="learned")
    pulltabs_bench.add_argument("--distance", type=float, default=0.2, help="rig distance, m")
    pulltabs_bench.add_argument("--height", type=float, default=0.03, help="rig height, m")
    pulltabs_bench.add_argument(
        "--extra-height",
        type=float,
        action="append",
        help="one more rig pose at this height (m): its pair is detected too and merged with the "
        "first; repeatable",
    )
    pulltabs_bench.add_argument(
        "--second-look-below",
        type=float,
        help="take the --extra-height poses only when the first look's k1, k2 or k5 "
        "confidence is below this",
    )
    pulltabs_bench.add_argument(
        "--no-flip-average", action="store_true", help="key points of the crop alone"
    )
    pulltabs_bench.add_argument(
        "--max-tabs-per-scene", type=int, help="only the first tabs of each scene (quick checks)"
    )
    pulltabs_bench.add_argument(
        "--ports",
        choices=["all", "target"],
        default="all",
        help="every tab of each scene, or only its target (the tab the planning loop reaches for)",
    )
    add_pulltab_weights_options(pulltabs_bench)
    # Batches of two ROIs do not split well over threads: one thread is the faster.
    pulltabs_bench.add_argument("--threads", type=int, default=1, help="torch threads (1)")
    pulltabs_bench.add_argument("--out", type=Path, default=Path("results/pulltabs_bench"))
    pulltabs_bench.add_argument("--quiet", action="store_true", help="no progress bar")
    pulltabs_bench.add_argument(
        "--resume", action="store_true", help="continue the run in --out where it stopped"
    )
    add_execution_options(pulltabs_bench, workers=1, scene_timeout=True)
    pulltabs_bench.set_defaults(run=bench_pulltabs)

    compare = bench.add_parser(
        "compare", help="two runs of one benchmark (planning or pull tabs), paired"
    )
    compare.add_argument("a", help="a run folder (several joined by commas: pooled)")
    compare.add_argument("b", help="the run compared against it (the same form)")
    compare.add_argument("--planner", help="planning runs: this planner only (default: all)")
    compare.add_argument("--out", type=Path, help="write the comparison as JSON")

    def bench_compare(args: argparse.Namespace) -> int:
        from ..bench.compare import run_cli

        return run_cli(args)

    compare.set_defaults(run=bench_compare)
