"""``tabgrasp calibrate``: calibrate the simulated rig and write the rig file."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def calibrate(args: argparse.Namespace) -> int:
    from ..calibration import save_rig
    from ..sim.calibration_run import simulate_calibration
    from ..sim.calibration_scene import Lens

    lens = Lens.ideal() if args.ideal_lens else Lens(noise_std=args.noise)
    rig, errors = simulate_calibration(args.seed, args.boards, lens=lens)
    save_rig(rig, args.out)
    summary = args.summary or args.out.with_name(args.out.stem + ".errors.json")
    summary.write_text(json.dumps({"seed": args.seed, "boards": args.boards, **errors}, indent=2))
    left, right = errors["cameras"]
    print(
        f"wrote {args.out} and {summary}: reprojection RMS {left['rms_px']:.3f} / "
        f"{right['rms_px']:.3f} px, baseline error {errors['baseline_error_mm']:+.3f} mm, "
        f"switch {errors['switch_position_error_mm']:.3f} mm "
        f"{errors['switch_rotation_error_deg']:.3f} deg"
    )
    return 0


def add_commands(commands) -> None:
    """Register ``calibrate`` on the ``tabgrasp`` parser's subparsers."""
    parser = commands.add_parser(
        "calibrate",
        help="calibrate the gantry's cameras and the switch pose in simulation (rig.json)",
    )
    parser.add_argument("--out", type=Path, default=Path("rig.json"), help="the rig file")
    parser.add_argument("--seed", type=int, default=0, help="board poses, switch pose, noise")
    parser.add_argument("--boards", type=int, default=25, help="board poses shown to the rig")
    parser.add_argument("--noise", type=float, default=2.0, help="sensor noise (std, grey levels)")
    parser.add_argument(
        "--ideal-lens", action="store_true", help="a noiseless pinhole (no distortion, no noise)"
    )
    parser.add_argument(
        "--summary",
        type=Path,
        help="errors against the simulator's truth (default: OUT's stem + .errors.json)",
    )
    parser.set_defaults(run=calibrate)
