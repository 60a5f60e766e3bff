"""The planning loop's final look from the first pose alone, for paired checks on new seeds.

Since the fifth session of 2026-12-18 ``--goals detected-final-look`` lets an unsure final
pair take the higher pose too (``tabgrasp.bench.goals.look_again(second_look=True)``), and
since the sixth it looks from two poses 1 cm to either side (``FINAL_LOOK_POSES``). This
runs the same benchmark with the final look of the runs before both (the first pose alone) on
the same scenes, so ``compare_planning_runs.py`` can pair the rules on a seed none chose:

    .venv/bin/tabgrasp bench planning --scenes 200 --seed 8 --workers 2 --planner tabgrasp \\
        --tabs parametric --goals detected-final-look --out results/planning-200-s8-final-look-v10
    .venv/bin/python benchmarks/final_look_first_pose.py --scenes 200 --seed 8 \\
        --out results/planning-200-s8-final-look-first-pose
    .venv/bin/python benchmarks/compare_planning_runs.py \\
        results/planning-200-s8-final-look-first-pose results/planning-200-s8-final-look-v10

The benchmark's workers are forked, so they inherit the first-pose ``look_again`` set here;
the summary's ``run.goal_looks`` is rewritten (``final_look_second_look`` False,
``final_look_poses_m`` None) to say so.
"""

from __future__ import annotations

import tabgrasp.bench.goals as goals
from final_look_runs import loop_arguments, run_final_look_loop

_look_again = goals.look_again


def first_pose_look_again(scene, models, first, config=None, second_look=True, poses=None):
    """:func:`tabgrasp.bench.goals.look_again` from the first pose alone, whatever is asked."""
    return _look_again(scene, models, first, config, second_look=False, poses=None)


def main() -> None:
    args = loop_arguments(__doc__.split("\n\n")[0]).parse_args()
    goals.look_again = first_pose_look_again
    run_final_look_loop(
        args, goal_looks={"final_look_second_look": False, "final_look_poses_m": None}
    )


if __name__ == "__main__":
    main()
