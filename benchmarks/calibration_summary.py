"""The calibration errors of several simulated rigs in one summary (docs/calibration.md).

Usage::

    for s in 0 1 2 3 4; do tabgrasp calibrate --out /tmp/calib/rig$s.json --seed $s; done
    python benchmarks/calibration_summary.py /tmp/calib/rig*.errors.json \
        --out benchmarks/results/calibration/summary.json

Each input is the ``.errors.json`` that ``tabgrasp calibrate`` writes beside its rig file; the
summary keeps every rig's errors and, per quantity, the largest magnitude over rigs and cameras.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2

PER_CAMERA = (
    "rms_px",
    "fx_error_px",
    "fy_error_px",
    "cx_error_px",
    "cy_error_px",
    "distortion_error_max_px",
    "distortion_error_rms_px",
    "lens_error_max_px",
    "lens_error_rms_px",
    "rotation_error_deg",
)
PER_RIG = (
    "stereo_rms_px",
    "baseline_error_mm",
    "relative_rotation_error_deg",
    "switch_rms_px",
    "switch_position_error_mm",
    "switch_rotation_error_deg",
)


def summarise(rigs: list[dict]) -> dict:
    worst = {k: max(abs(c[k]) for r in rigs for c in r["cameras"]) for k in PER_CAMERA}
    worst.update({k: max(abs(r[k]) for r in rigs) for k in PER_RIG})
    worst["projection_median_px"] = max(r["projection_px"]["median"] for r in rigs)
    worst["projection_max_px"] = max(r["projection_px"]["max"] for r in rigs)
    return {"rigs": len(rigs), "opencv_version": cv2.__version__, "worst": worst, "per_rig": rigs}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("errors", nargs="+", type=Path, help="tabgrasp calibrate's .errors.json")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    summary = summarise([json.loads(p.read_text()) for p in sorted(args.errors)])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary["worst"], indent=2))


if __name__ == "__main__":
    main()
