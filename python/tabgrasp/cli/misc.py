"""``tabgrasp demo`` and ``tabgrasp show``: a first triangulation, a look at one scene."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def demo(args: argparse.Namespace) -> int:
    """Triangulate noisy pixels of random points seen by two cameras and print the error."""
    from .. import Camera, triangulate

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


def show(args: argparse.Namespace) -> int:
    from ..bench.plots import plot_scene
    from ..planning.loop import run_strategy
    from ..planning.strategies import strategy
    from ..sim import make_scene

    if args.video is not None:
        return _show_video(args)
    scene = make_scene(args.seed)
    before = [p.copy() for p in scene.cable_points()]
    record = run_strategy(scene, strategy(args.planner), keep_path=True)
    after = scene.cable_points()
    plot_scene(scene, before, after, record, record.pop("executed_path", None), Path(args.out))
    print(json.dumps({k: v for k, v in record.items()}, default=str))
    return 0


def _show_video(args: argparse.Namespace) -> int:
    """The whole trial (push, grasp, pull, reseat, retreat) as a video."""
    from ..planning.loop import run_strategy
    from ..planning.strategies import strategy
    from ..sim import SceneConfig, make_scene
    from ..sim.reseat import run_reseat
    from ..sim.reseat_config import ReseatConfig
    from ..sim.video import TrialVideo

    scene = make_scene(args.seed, SceneConfig(reseat=ReseatConfig(), physics=args.physics))
    scene.reset()
    with TrialVideo(scene, args.video, fps=args.fps) as video:
        record = run_strategy(scene, strategy(args.planner), keep_path=True)
        path = record.pop("executed_path", None)
        if path is not None:
            record.update(run_reseat(scene, scene.evaluate(), path).to_dict())
    stages = {k: v for k, v in record.items() if k.startswith("stage_")}
    print(json.dumps({"frames": video.frames, "video": str(args.video), **stages}))
    return 0


def add_commands(commands) -> None:
    """Register these subcommands on the ``tabgrasp`` parser's subparsers."""
    demo_parser = commands.add_parser("demo", help="two-camera triangulation demo")
    demo_parser.add_argument("--points", type=int, default=1000)
    demo_parser.add_argument("--noise", type=float, default=0.5, help="pixel noise (std, px)")
    demo_parser.add_argument("--seed", type=int, default=0)
    demo_parser.set_defaults(run=demo)

    show_parser = commands.add_parser("show", help="plot one scene with the executed path")
    show_parser.add_argument("--seed", type=int, required=True, help="scene seed")
    show_parser.add_argument("--planner", default="tabgrasp")
    show_parser.add_argument("--out", type=Path, default=Path("scene.png"))
    show_parser.add_argument(
        "--video",
        type=Path,
        help="instead of the picture: a video (.mp4 or .gif) of the whole reseat trial",
    )
    show_parser.add_argument("--fps", type=float, default=25.0, help="video frames per sim second")
    show_parser.add_argument(
        "--physics", choices=["faithful", "paper-replication"], default="paper-replication"
    )
    show_parser.set_defaults(run=show)
