"""The ``tabgrasp`` command: benchmarks, training, a look at one scene, and a first demo."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from .perception.cables import MASK_SOURCES, PERCEPTION_MODES, SCAN_MODES
from .planning.goals import GOAL_SOURCES


def demo(args: argparse.Namespace) -> int:
    """Triangulate noisy pixels of random points seen by two cameras and print the error."""
    from . import Camera, triangulate

    rng = np.random.default_rng(args.seed)
    K = np.array([[600.0, 0, 319.5], [0, 600.0, 239.5], [0, 0, 1]])
    cameras = []
    for x in (-0.04, 0.04):  # two cameras 8 cm apart, 30 cm in front of the switch
        forward = np.array([-x, 0.3, 0.0]) / np.linalg.norm([-x, 0.3, 0.0])
        right = np.cross(forward, [0, 0, 1])
        right /= np.linalg.norm(right)
        T = np.eye(4)
        T[:3, :3] = np.column_stack([right, np.cross(forward, right), forward])
        T[:3, 3] = [x, -0.3, 0.0]
        cameras.append(Camera(K, T, 640, 480))
    points = rng.uniform(-0.03, 0.03, size=(args.points, 3))
    pixels = np.stack([c.project(points) for c in cameras])
    pixels += rng.normal(0.0, args.noise, size=pixels.shape)
    result = triangulate(cameras, pixels)
    error = np.linalg.norm(result.points - points, axis=1)
    print(
        f"{args.points} points, 2 views, {args.noise} px noise: 3D error median "
        f"{np.median(error) * 1e3:.3f} mm, p95 {np.percentile(error, 95) * 1e3:.3f} mm; "
        f"reprojection error median {np.median(result.reprojection_error):.3f} px"
    )
    return 0


def bench_planning(args: argparse.Namespace) -> int:
    from .bench import run_planning
    from .sim import SceneConfig

    summary = run_planning(
        args.scenes,
        args.seed,
        args.planner or ["paper"],
        args.workers,
        config=SceneConfig(tab_model=args.tabs),
        out=args.out,
        progress=not args.quiet,
        perception=args.perception,
        goals=args.goals,
        segmenter_weights=args.segmenter_weights,
        keypoint_weights=args.keypoint_weights,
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
    from .bench.perception import PerceptionConfig, run_perception

    configs = [
        PerceptionConfig(scan=scan, masks=masks)
        for scan in args.scan or ["local"]
        for masks in args.masks or ["truth"]
    ]
    summary = run_perception(args.scenes, args.seed, configs, out=args.out, progress=not args.quiet)
    for name, row in summary["pipelines"].items():
        timings = row["median_timings_s"]
        print(
            f"{name:>16}: Chamfer {row['median_chamfer_mm']:.2f} mm, completeness "
            f"{100 * row['median_completeness']:.1f} % (near target "
            f"{100 * (row['median_completeness_near'] or 0):.1f} %), purity "
            f"{100 * (row['mean_purity'] or 0):.1f} %, mask IoU {row['mean_mask_iou']:.3f}, "
            f"ray casting {1e3 * timings['ray_casting']:.0f} ms, trace "
            f"{1e3 * timings['trace']:.0f} ms"
        )
    print(f"results in {args.out}")
    return 0


def show(args: argparse.Namespace) -> int:
    from .bench.plots import plot_scene
    from .planning.loop import run_strategy
    from .planning.strategies import strategy
    from .sim import make_scene

    scene = make_scene(args.seed)
    before = [p.copy() for p in scene.cable_points()]
    record = run_strategy(scene, strategy(args.planner), keep_path=True)
    after = scene.cable_points()
    plot_scene(scene, before, after, record, record.pop("executed_path", None), Path(args.out))
    print(json.dumps({k: v for k, v in record.items()}, default=str))
    return 0


def data_pulltabs(args: argparse.Namespace) -> int:
    from .data import PullTabDataConfig, generate_pulltab_dataset

    low, high = args.heights
    if not low < high:
        raise ValueError(f"--heights LOW HIGH needs LOW < HIGH, got {low} {high}")
    config = PullTabDataConfig(
        poses_per_scene=args.poses_per_scene,
        crop_size=args.crop,
        target_pose_share=args.target_share,
        offset_z_range=(low, high),
    )
    summary = generate_pulltab_dataset(
        args.n, args.seed, args.out, config, progress=not args.quiet, overwrite=args.overwrite
    )
    counts = summary["counts"]
    print(
        f"{counts['samples']} samples ({counts['loop']} loop, {counts['solid']} solid) from "
        f"{counts['scenes']} scenes, {counts['views']} views in {summary['wall_time_s']:.0f} s "
        f"({summary['samples_per_second']:.1f} samples/s); data set in {args.out}"
    )
    return 0


def train_cable_seg(args: argparse.Namespace) -> int:
    """Render our synthetic data, train the cable segmenter, write weights + a JSON record."""
    # Before torch starts its OpenMP pool: idle threads sleep instead of spinning, which on
    # a machine shared with other jobs keeps two threads from being slower than one.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    from .models.train import TrainConfig, train_cable_segmenter
    from .models.training import with_overrides

    config = with_overrides(
        TrainConfig(),
        n_scenes=args.scenes,
        steps=args.steps,
        architecture=args.architecture,
        n_heldout_scenes=args.heldout_scenes,
        dark_cable_weight=args.dark_cable_weight,
        boundary_weight=args.boundary_weight,
        threads=args.threads,
    )
    record = train_cable_segmenter(
        args.seed, config, args.out, cache_dir=args.cache, progress=not args.quiet
    )
    heldout = record["heldout"]
    print(
        f"held-out IoU mean {heldout['mean_iou']:.3f}, median {heldout['median_iou']:.3f} "
        f"({heldout['images']} images of {len(heldout['scene_seeds'])} scenes); "
        f"{record['seconds']['total'] / 60:.1f} min; weights {args.out}"
    )
    return 0


def _checkpoint_options(args: argparse.Namespace) -> dict:
    """--checkpoint / --stop-after-minutes as the training functions take them."""
    minutes = args.stop_after_minutes
    if minutes is not None and not (math.isfinite(minutes) and minutes > 0):
        raise ValueError(f"--stop-after-minutes must be positive, got {minutes}")
    if minutes is not None and args.checkpoint is None:
        raise ValueError("--stop-after-minutes needs --checkpoint (where to resume from)")
    return {
        "checkpoint": args.checkpoint,
        "stop_after_s": None if minutes is None else 60.0 * minutes,
    }


def _run_pulltab_training(train_function, args: argparse.Namespace, config) -> dict | None:
    """One of the pull tab training entry points; None (and a message) if it stopped early."""
    record = train_function(
        args.seed,
        config,
        args.out,
        args.data,
        args.heldout_data,
        progress=not args.quiet,
        **_checkpoint_options(args),
    )
    if not record.get("paused"):
        return record
    print(
        f"stopped after step {record['steps_done']}; the state is in {record['checkpoint']}: "
        "rerun the same command to go on (no weights written yet)"
    )
    return None


def train_keypoints(args: argparse.Namespace) -> int:
    """Generate the pull tab data (if missing) and train the key point network."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # see train_cable_seg
    from .models.pulltab_train import PullTabTrainConfig, train_keypoint_model
    from .models.training import with_overrides

    config = with_overrides(
        PullTabTrainConfig(),
        architecture=args.architecture,
        n_samples=args.n,
        steps=args.steps,
        threads=args.threads,
        segmenter_mask_fraction=args.segmenter_masks,
        segmenter_weights=None if args.segmenter_weights is None else str(args.segmenter_weights),
        edge_port_weight=args.edge_port_weight,
        learning_rate=args.learning_rate,
        init_weights=None if args.init_weights is None else str(args.init_weights),
    )
    if args.segmenter_weights is not None and not args.segmenter_weights.is_file():
        raise ValueError(f"weights file {args.segmenter_weights} does not exist")
    record = _run_pulltab_training(train_keypoint_model, args, config)
    if record is None:  # stopped: the state is in the checkpoint
        return 0
    scores = record["heldout"]
    print(
        f"held-out key point error (true masks): median {scores['all']['median_px']:.2f} px, "
        f"centred {scores['centred']['median_px']:.2f} px; segmenter masks: median "
        f"{scores['segmenter_masks']['all']['median_px']:.2f} px; training "
        f"{record['seconds']['training'] / 60:.1f} min; weights {args.out}"
    )
    return 0


def train_pulltab_seg(args: argparse.Namespace) -> int:
    """Generate the pull tab data (if missing) and train the promptable tab segmenter."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    from .models.pulltab_train import (
        SEGMENTER_DEFAULTS,
        PullTabTrainConfig,
        train_pulltab_segmenter,
    )
    from .models.training import with_overrides

    config = with_overrides(
        PullTabTrainConfig(**SEGMENTER_DEFAULTS),
        architecture=args.architecture,
        n_samples=args.n,
        steps=args.steps,
        threads=args.threads,
        dark_edge_weight=args.dark_edge_weight,
        edge_port_weight=args.edge_port_weight,
        learning_rate=args.learning_rate,
        init_weights=None if args.init_weights is None else str(args.init_weights),
    )
    record = _run_pulltab_training(train_pulltab_segmenter, args, config)
    if record is None:  # stopped: the state is in the checkpoint
        return 0
    scores = record["heldout"]
    print(
        f"held-out IoU: first prompt {scores['first']['mean_iou']:.3f}, refined prompt "
        f"{scores['refined']['mean_iou']:.3f}; training "
        f"{record['seconds']['training'] / 60:.1f} min; weights {args.out}"
    )
    return 0


def _pulltab_models_from(args: argparse.Namespace) -> tuple:
    """The segmenter and key point model of ``--segmenter-weights`` / ``--keypoint-weights``
    (None: the shipped one), loaded before anything renders (see ``load_pulltab_models``)."""
    from .perception.pulltab import load_trained_models

    if args.masks == "truth" and args.segmenter_weights is not None:
        raise ValueError("--segmenter-weights has no use with --masks truth (no segmenter runs)")
    return load_trained_models(args.segmenter_weights, args.keypoint_weights)


def bench_pulltabs(args: argparse.Namespace) -> int:
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # see train_cable_seg
    from .bench.pulltabs import PullTabBenchConfig, run_pulltabs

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
    segmenter, keypoint_model = _pulltab_models_from(args)
    summary = run_pulltabs(
        args.scenes,
        args.seed,
        args.out,
        config,
        segmenter=segmenter,
        keypoint_model=keypoint_model,
        progress=not args.quiet,
    )
    error = summary["error_3d_mm"]
    print(
        f"{summary['found']}/{summary['tabs']} tabs found, "
        f"{summary['rejected_keypoints']} key points rejected; 3D error median "
        f"{error['all']['median']:.2f} mm, p95 {error['all']['p95']:.2f} mm "
        f"(k5 {error['k5']['median']:.2f} / {error['k5']['p95']:.2f} mm); "
        f"{summary['time_per_tab_ms']['median']:.0f} ms per tab; results in {args.out}"
    )
    return 0


def _add_pulltab_weights_options(parser: argparse.ArgumentParser, when: str = "") -> None:
    parser.add_argument(
        "--segmenter-weights",
        type=Path,
        help=f"{when}a trained pull tab segmenter (default: the shipped one)",
    )
    parser.add_argument(
        "--keypoint-weights",
        type=Path,
        action="append",
        help=f"{when}a trained key point model (default: shipped); repeated: their ensemble, "
        "each mirror-averaged (as shipped)",
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tabgrasp", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    demo_parser = commands.add_parser("demo", help="two-camera triangulation demo")
    demo_parser.add_argument("--points", type=int, default=1000)
    demo_parser.add_argument("--noise", type=float, default=0.5, help="pixel noise (std, px)")
    demo_parser.add_argument("--seed", type=int, default=0)
    demo_parser.set_defaults(run=demo)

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
    planning.add_argument("--workers", type=int, default=2)
    planning.add_argument("--out", type=Path, default=Path("results/planning"))
    planning.add_argument("--quiet", action="store_true", help="no progress bar")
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
    _add_pulltab_weights_options(planning, "with --goals detected: ")
    planning.set_defaults(run=bench_planning)

    perception = bench.add_parser("perception", help="cable perception against the truth")
    perception.add_argument("--scenes", type=int, default=10)
    perception.add_argument("--seed", type=int, default=0)
    perception.add_argument("--scan", action="append", choices=SCAN_MODES)
    perception.add_argument("--masks", action="append", choices=MASK_SOURCES)
    perception.add_argument("--out", type=Path, default=Path("results/perception"))
    perception.add_argument("--quiet", action="store_true", help="no progress bar")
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
    _add_pulltab_weights_options(pulltabs_bench)
    # Batches of two ROIs do not split well over threads: one thread is the faster.
    pulltabs_bench.add_argument("--threads", type=int, default=1, help="torch threads (1)")
    pulltabs_bench.add_argument("--out", type=Path, default=Path("results/pulltabs_bench"))
    pulltabs_bench.add_argument("--quiet", action="store_true", help="no progress bar")
    pulltabs_bench.set_defaults(run=bench_pulltabs)

    compare = bench.add_parser(
        "compare", help="two runs of one benchmark (planning or pull tabs), paired"
    )
    compare.add_argument("a", help="a run folder (several joined by commas: pooled)")
    compare.add_argument("b", help="the run compared against it (the same form)")
    compare.add_argument("--planner", help="planning runs: this planner only (default: all)")
    compare.add_argument("--out", type=Path, help="write the comparison as JSON")

    def bench_compare(args: argparse.Namespace) -> int:
        from .bench.compare import run_cli

        return run_cli(args)

    compare.set_defaults(run=bench_compare)

    data = commands.add_parser("data", help="synthetic data sets").add_subparsers(
        dest="data", required=True
    )
    pulltabs = data.add_parser("pulltabs", help="pull tab crops, key points, masks, prompts")
    pulltabs.add_argument("--n", type=int, default=10000, help="number of samples")
    pulltabs.add_argument("--seed", type=int, default=0)
    pulltabs.add_argument("--out", type=Path, required=True, help="output directory")
    pulltabs.add_argument("--poses-per-scene", type=int, default=4)
    pulltabs.add_argument("--crop", type=int, default=160, help="crop side, pixels")
    pulltabs.add_argument(
        "--target-share",
        type=float,
        default=0.0,
        help="share of the poses in front of each scene's target tab (the rest: any tab)",
    )
    pulltabs.add_argument(
        "--heights",
        type=float,
        nargs=2,
        metavar=("LOW", "HIGH"),
        default=(-0.01, 0.05),
        help="range of the rig's height above the tab's nominal tip, m (default: -0.01 0.05)",
    )
    pulltabs.add_argument("--overwrite", action="store_true", help="replace a data set in --out")
    pulltabs.add_argument("--quiet", action="store_true", help="no progress bar")
    pulltabs.set_defaults(run=data_pulltabs)

    show_parser = commands.add_parser("show", help="plot one scene with the executed path")
    show_parser.add_argument("--seed", type=int, required=True, help="scene seed")
    show_parser.add_argument("--planner", default="tabgrasp")
    show_parser.add_argument("--out", type=Path, default=Path("scene.png"))
    show_parser.set_defaults(run=show)

    train = commands.add_parser("train", help="train the learned models").add_subparsers(
        dest="train", required=True
    )
    cable_seg = train.add_parser("cable-seg", help="the cable segmenter, on our own renders")
    cable_seg.add_argument("--seed", type=int, default=0)
    cable_seg.add_argument("--scenes", type=int, help="training scenes (default: as shipped)")
    cable_seg.add_argument("--steps", type=int, help="optimiser steps (default: as shipped)")
    cable_seg.add_argument("--heldout-scenes", type=int, help="held-out evaluation scenes")
    cable_seg.add_argument("--architecture", help="unet_mnv3s, unet_mnv3s_rgb or lraspp_mnv3l")
    cable_seg.add_argument(
        "--dark-cable-weight", type=float, help="extra BCE weight of dark cable pixels"
    )
    cable_seg.add_argument(
        "--boundary-weight", type=float, help="extra BCE weight of pixels at cable edges"
    )
    cable_seg.add_argument("--threads", type=int, help="torch CPU threads (default: as shipped)")
    cable_seg.add_argument("--out", type=Path, default=Path("results/cable_seg/cable_seg.pt"))
    cable_seg.add_argument("--cache", type=Path, help="render cache (~/.cache/tabgrasp/...)")
    cable_seg.add_argument("--quiet", action="store_true", help="no progress bars")
    cable_seg.set_defaults(run=train_cable_seg)

    for name, run, default_out, help_text in (
        ("keypoints", train_keypoints, "pulltab_keypoints.pt", "pull tab key points k1..k5"),
        ("pulltab-seg", train_pulltab_seg, "pulltab_seg.pt", "the promptable tab segmenter"),
    ):
        sub = train.add_parser(name, help=f"{help_text}, on the synthetic pull tab data")
        sub.add_argument("--seed", type=int, default=0, help="data (held-out: seed + 1) and run")
        sub.add_argument("--n", type=int, help="training samples (default: as shipped, 10000)")
        sub.add_argument("--steps", type=int, help="optimiser steps (default: as shipped)")
        sub.add_argument("--architecture", help="network (default: as shipped)")
        sub.add_argument("--threads", type=int, help="torch threads (default: as shipped)")
        sub.add_argument("--data", type=Path, help="training data set dir (generated if missing)")
        sub.add_argument("--heldout-data", type=Path, help="held-out data set dir")
        sub.add_argument("--out", type=Path, default=Path("results/pulltab_models") / default_out)
        sub.add_argument("--quiet", action="store_true", help="no progress bars")
        sub.add_argument(
            "--edge-port-weight",
            type=float,
            help="sampling weight factor of the samples at the edge ports (default: 1)",
        )
        sub.add_argument(
            "--init-weights",
            type=Path,
            help="fine-tune: start from this weights file of the same network "
            "(default: a fresh initialisation)",
        )
        sub.add_argument(
            "--learning-rate", type=float, help="peak AdamW learning rate (default: 2e-3)"
        )
        sub.add_argument(
            "--checkpoint",
            type=Path,
            help="write the run's state here every few minutes and resume from it if it "
            "exists (the same weights as a run that never stopped)",
        )
        sub.add_argument(
            "--stop-after-minutes",
            type=float,
            help="with --checkpoint: stop after this long; rerun the command to go on",
        )
        if name == "keypoints":
            sub.add_argument(
                "--segmenter-masks",
                type=float,
                help="share of input masks from the segmenter (default: as shipped, 0.5)",
            )
            sub.add_argument(
                "--segmenter-weights",
                type=Path,
                help="the segmenter whose masks the training reads (default: the shipped one)",
            )
        else:
            sub.add_argument(
                "--dark-edge-weight",
                type=float,
                help="extra BCE weight of dark pixels at the tab's outline (default: as shipped)",
            )
        sub.set_defaults(run=run)

    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except ValueError as error:
        print(f"tabgrasp: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
