"""The ``tabgrasp`` command: benchmarks, data, training, a look at one scene, a first demo.

Argument parsing only: each subcommand calls the library.
"""

from __future__ import annotations

import argparse
import sys

from . import bench, calibrate, misc, run, training


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tabgrasp", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    for group in (misc, calibrate, run, bench, training):
        group.add_commands(commands)
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except ValueError as error:
        print(f"tabgrasp: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
