"""The planning loop with its first look from sideways rig poses, for paired checks.

``tabgrasp bench pulltabs --sideways -0.01 0.01`` takes the first look from two stereo pairs,
the rig 1 cm to either side of its pose in front of the tip, each pair detected on its own
and merged. This runs ``tabgrasp bench planning --goals detected-final-look`` with that first
look (the second look when unsure and the final look unchanged), so that
``compare_planning_runs.py`` can pair it with the shipped loop on the same scenes:

    .venv/bin/tabgrasp bench planning --scenes 200 --seed 9 --workers 2 --planner tabgrasp \\
        --tabs parametric --goals detected-final-look --out results/planning-200-s9-final-look-v11
    .venv/bin/python benchmarks/first_look_sideways.py --scenes 200 --seed 9 \\
        --out results/planning-200-s9-first-sideways
    .venv/bin/python benchmarks/compare_planning_runs.py \\
        results/planning-200-s9-final-look-v11 results/planning-200-s9-first-sideways

The benchmark's workers are forked, so they inherit the goal source set here; the summary's
``run.goal_looks.first_look_sideways_m`` says which offsets the first look took.
"""

from __future__ import annotations

import dataclasses

import tabgrasp.bench.planning as planning
from final_look_runs import loop_arguments, run_final_look_loop

_detected_goals = planning._detected_goals


def sideways_goals(offsets: tuple[float, ...]):
    """``planning._detected_goals`` whose sources take the first look from ``offsets``."""

    def detected_goals(goals: str, weights: tuple = (None, ())):
        source = _detected_goals(goals, weights)  # cached per process: the models load once
        if source.config.sideways != offsets:
            source.config = dataclasses.replace(source.config, sideways=offsets)
        return source

    return detected_goals


def main() -> None:
    parser = loop_arguments(__doc__.split("\n\n")[0])
    parser.add_argument("--sideways", type=float, nargs="+", default=[-0.01, 0.01])
    args = parser.parse_args()
    offsets = tuple(args.sideways)
    planning._detected_goals = sideways_goals(offsets)
    run_final_look_loop(args, goal_looks={"first_look_sideways_m": list(offsets)})


if __name__ == "__main__":
    main()
