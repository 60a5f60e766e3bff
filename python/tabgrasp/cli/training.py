"""``tabgrasp data ...`` and ``tabgrasp train ...``: synthetic data sets and training."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from .options import add_execution_options, backend_from


def data_pulltabs(args: argparse.Namespace) -> int:
    from ..datasets import PullTabDataConfig, generate_pulltab_dataset

    low, high = args.heights
    if not low < high:
        raise ValueError(f"--heights LOW HIGH needs LOW < HIGH, got {low} {high}")
    config = PullTabDataConfig(
        poses_per_scene=args.poses_per_scene,
        crop_size=args.crop,
        offset_z_range=(low, high),
    )
    summary = generate_pulltab_dataset(
        args.n,
        args.seed,
        args.out,
        config,
        progress=not args.quiet,
        overwrite=args.overwrite,
        resume=args.resume,
        workers=args.workers,
        backend=backend_from(args),
        scene_timeout_s=args.scene_timeout,
    )
    counts = summary["counts"]
    for failed in summary["failed_scenes"]:
        print(f"scene {failed['scene_index']} (seed {failed['seed']}) {failed['reason']}: skipped")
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
    from ..training import TrainConfig, train_cable_segmenter, with_overrides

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
    from ..training import PullTabTrainConfig, train_keypoint_model, with_overrides

    config = with_overrides(
        PullTabTrainConfig(),
        architecture=args.architecture,
        n_samples=args.n,
        steps=args.steps,
        threads=args.threads,
        segmenter_mask_fraction=args.segmenter_masks,
        segmenter_weights=None if args.segmenter_weights is None else str(args.segmenter_weights),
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
    from ..training import (
        SEGMENTER_DEFAULTS,
        PullTabTrainConfig,
        train_pulltab_segmenter,
        with_overrides,
    )

    config = with_overrides(
        PullTabTrainConfig(**SEGMENTER_DEFAULTS),
        architecture=args.architecture,
        n_samples=args.n,
        steps=args.steps,
        threads=args.threads,
        dark_edge_weight=args.dark_edge_weight,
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


def add_commands(commands) -> None:
    """Register these subcommands on the ``tabgrasp`` parser's subparsers."""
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
        "--heights",
        type=float,
        nargs=2,
        metavar=("LOW", "HIGH"),
        default=(-0.01, 0.05),
        help="range of the rig's height above the tab's nominal tip, m (default: -0.01 0.05)",
    )
    pulltabs.add_argument("--overwrite", action="store_true", help="replace a data set in --out")
    pulltabs.add_argument(
        "--resume", action="store_true", help="go on with an interrupted generation in --out"
    )
    pulltabs.add_argument("--quiet", action="store_true", help="no progress bar")
    add_execution_options(pulltabs, workers=1, scene_timeout=True)
    pulltabs.set_defaults(run=data_pulltabs)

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
