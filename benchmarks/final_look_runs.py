"""What the scripts that rerun the planning loop with one part changed share.

``final_look_first_pose.py``, ``first_look_sideways.py`` and ``final_look_poses.py`` each patch one
piece of ``--goals detected-final-look`` (the benchmark's workers are forked, so they inherit the
patch; they would be spawned, without it, had this process rendered first: see
:func:`tabgrasp.bench.planning.run_planning`) and run the benchmark as ``tabgrasp bench planning``
would, on the same scenes, so ``compare_planning_runs.py`` can pair them with the shipped loop.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from tabgrasp.bench.planning import run_planning, worker_context
from tabgrasp.sim import SceneConfig


def loop_arguments(description: str, seed: int = 0) -> argparse.ArgumentParser:
    """A parser with the loop's ``--scenes``, ``--seed``, ``--workers``, ``--planner`` and
    ``--out``."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--scenes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=seed)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--planner", default="tabgrasp")
    parser.add_argument("--out", type=Path, required=True)
    return parser


def run_final_look_loop(
    args: argparse.Namespace, progress: bool = False, goal_looks: dict | None = None
) -> None:
    """``tabgrasp bench planning --tabs parametric --goals detected-final-look`` with ``args``'
    scenes, seed, workers, planner and output folder; ``goal_looks`` entries overwrite those
    of the summary's ``run.goal_looks`` (to say what the patch changed).

    Raises
    ------
    RuntimeError
        When the workers would not inherit the patch (spawned: this process has rendered, or
        the platform cannot fork), instead of recording an unpatched run as the patched one.
    """
    if worker_context().get_start_method() != "fork":
        raise RuntimeError(
            "the benchmark's workers would be spawned and miss the patch: run this before "
            "anything renders, on a platform that forks"
        )
    run_planning(
        args.scenes,
        args.seed,
        [args.planner],
        args.workers,
        config=SceneConfig(tab_model="parametric"),
        out=args.out,
        progress=progress,
        goals="detected-final-look",
    )
    if goal_looks:
        path = Path(args.out) / "summary.json"
        summary = json.loads(path.read_text())
        summary["run"]["goal_looks"].update(goal_looks)
        path.write_text(json.dumps(summary, indent=2))
