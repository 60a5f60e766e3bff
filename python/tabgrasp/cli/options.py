"""Options several ``tabgrasp`` commands share."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_pulltab_weights_options(parser: argparse.ArgumentParser, when: str = "") -> None:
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
