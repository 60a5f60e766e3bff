"""Where should the rig stand for the planning loop's final look, and which looks to merge?

``--goals detected-final-look`` looks once more when the gripper has arrived under the tab,
merges that look with the first look's views and moves the gripper to the merged ``p_p``.
The run succeeds only if the tip ends within 1 mm of the true ``p_p``, so the final k5 error
decides most scenes. Until 2026-12-18's sixth session the final look took the first rig pose
(20 cm in front of the nominal tip, 3 cm above it) and the 5 cm pose too when that pair was
unsure (:data:`BASELINE`); this script chose what replaced it (:data:`SHIPPED`, the two poses
1 cm to either side).

It runs the planning benchmark as shipped (``tabgrasp`` planner, parametric tabs,
``detected-final-look``) and, at the moment of the final look, renders the target from every
pose of :data:`POSES` too (gripper shown, but for two diagnostic poses), detects each pose's
pair on its own, and merges the candidate *strategies* of :data:`STRATEGIES` from those
detections (with the first look's views, as the loop does, or without). The run then goes on
with the loop's own final look, so its outcome is the shipped one; for every strategy the
record keeps the final k5 error (mm), which is the error of its ``p_p``. A strategy
"reaches" when that error is below 1 mm: the tip ends on the goal it is sent to (median 0.07
mm from it on the simulator's goals), so this is the run's success but for the few scenes an
obstacle cable or an unstable contact fails. The strategy that is the run's own rule must
give its ``final_look_k5_error_mm`` back, scene for scene: the summary lists the strategies
that do (``match_the_run``).

    .venv/bin/python benchmarks/final_look_poses.py --scenes 200 --seed 2 \\
        --out results/final-look-poses-s2
    .venv/bin/python benchmarks/final_look_poses.py --reuse --out results/final-look-poses-s2

``final_look_poses.json`` (per strategy: reached, k5 median / p95, edge and middle ports,
won / lost against :data:`BASELINE` with the exact McNemar p), ``strategies.png`` and the
benchmark's own ``summary.json`` and ``scenes.jsonl`` (records with ``final_look_probe``) go to
``--out``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

import tabgrasp.bench.goals as goals
from final_look_runs import loop_arguments, run_final_look_loop
from tabgrasp.bench.planning import SECOND_LOOK_BELOW
from tabgrasp.data.pulltabs import is_edge_port

# (name, working distance m, sideways m, height above the nominal tip m, gripper rendered).
# The key point networks were trained on distances 0.15-0.3 m, sideways +-1 cm, heights
# -1..5 cm (the segmenter up to 8 cm) and never with the gripper in view; z7 lies above the
# key points' training heights. The "no gripper" poses render the same state with the
# gripper's geoms hidden (the cables stay where it pushed them): what the gripper in view
# costs the networks, occlusion and an unseen object together.
POSES = (
    ("d20z3", 0.20, 0.0, 0.03, True),  # the first pose, as shipped
    ("d20z5", 0.20, 0.0, 0.05, True),  # the shipped higher pose
    ("d20z7", 0.20, 0.0, 0.07, True),
    ("d20x-1z3", 0.20, -0.01, 0.03, True),
    ("d20x+1z3", 0.20, 0.01, 0.03, True),
    ("d17z3", 0.17, 0.0, 0.03, True),
    ("d17z5", 0.17, 0.0, 0.05, True),
    ("d20x-1z5", 0.20, -0.01, 0.05, True),
    ("d20x+1z5", 0.20, 0.01, 0.05, True),
    ("d20x-1z3 no gripper", 0.20, -0.01, 0.03, False),
    ("d20x+1z3 no gripper", 0.20, 0.01, 0.03, False),
)
_GRIPPER_SHOWN = tuple(name for name, *_, shown in POSES if shown)
UNSURE_BELOW = SECOND_LOOK_BELOW  # the loop's second-look threshold
REACH_MM = 1.0  # the success check's tolerance on the tip
BASELINE = "d20z3, unsure d20z5"  # the loop's final look before 2026-12-18's sixth session
SHIPPED = "d20 x-1, x+1 at z3"  # its final look since (tabgrasp.bench.planning.FINAL_LOOK_POSES)
_OLD_NAMES = {"shipped": BASELINE}  # the first probe run (seed 2) named the baseline so

# name -> (poses always taken, poses taken when the first of them is unsure, merge the first
# look's views too)
STRATEGIES = {
    "first look only": ((), (), True),
    BASELINE: (("d20z3",), ("d20z5",), True),
    "d20z3": (("d20z3",), (), True),
    "d20z3 alone": (("d20z3",), (), False),
    "d20z3 + d20z5": (("d20z3", "d20z5"), (), True),
    "d20z3 + d20z5, no first look": (("d20z3", "d20z5"), (), False),
    "d20z3, unsure d20z7": (("d20z3",), ("d20z7",), True),
    "d20z3 + d20z7": (("d20z3", "d20z7"), (), True),
    "d20z3 + d20z5 + d20z7": (("d20z3", "d20z5", "d20z7"), (), True),
    "d20z5": (("d20z5",), (), True),
    "d20z7": (("d20z7",), (), True),
    "d20 x-1, x+1 at z3": (("d20x-1z3", "d20x+1z3"), (), True),
    "d20 x-1, 0, x+1 at z3": (("d20x-1z3", "d20z3", "d20x+1z3"), (), True),
    "d20z3, unsure x-1, x+1 at z5": (("d20z3",), ("d20x-1z5", "d20x+1z5"), True),
    "d20 x-1, 0, x+1 at z3 and z5": (
        ("d20x-1z3", "d20z3", "d20x+1z3", "d20x-1z5", "d20z5", "d20x+1z5"),
        (),
        True,
    ),
    "d17z3": (("d17z3",), (), True),
    "d17z3, unsure d17z5": (("d17z3",), ("d17z5",), True),
    "d17z3 + d17z5": (("d17z3", "d17z5"), (), True),
    "all poses": (_GRIPPER_SHOWN, (), True),
    # the first look's views left out (they saw the tab before the cables were pushed down)
    "d20 x-1, x+1 at z3, no first look": (("d20x-1z3", "d20x+1z3"), (), False),
    "d20 x-1, 0, x+1 at z3, no first look": (("d20x-1z3", "d20z3", "d20x+1z3"), (), False),
    "d20 x-1, x+1 at z3 and z5, no first look": (
        ("d20x-1z3", "d20x+1z3", "d20x-1z5", "d20x+1z5"),
        (),
        False,
    ),
    "d20 x-1, x+1 at z3, unsure d20z5, no first look": (
        ("d20x-1z3", "d20x+1z3"),
        ("d20z5",),
        False,
    ),
    "all poses, no first look": (_GRIPPER_SHOWN, (), False),
    # the shipped pair with the gripper hidden (a diagnostic: no real camera can do this)
    "d20 x-1, x+1 at z3, gripper hidden": (
        ("d20x-1z3 no gripper", "d20x+1z3 no gripper"),
        (),
        True,
    ),
    "d20 x-1, x+1 at z3, gripper hidden, no first look": (
        ("d20x-1z3 no gripper", "d20x+1z3 no gripper"),
        (),
        False,
    ),
}

_final_goal = goals.DetectedGoals.final_goal


def detect_poses(scene, models, config) -> dict:
    """Each pose's pair of the target in the scene's current state (gripper shown), detected
    on its own: pose name -> ``(cameras, PullTab)``."""
    import dataclasses

    from tabgrasp.bench.pulltabs import look_and_detect
    from tabgrasp.data.pulltabs import port_hinge

    hinge = port_hinge(scene, scene.target_port)
    appearance = goals.goal_appearance(scene)
    found = {}
    for name, distance, sideways, height, gripper_shown in POSES:
        at = dataclasses.replace(config, distance=distance, show_gripper=gripper_shown)
        look = look_and_detect(scene, hinge, at, appearance, models, offsets=[(sideways, height)])
        found[name] = ([view.camera for view in look.views], look.detection)
    return found


def strategy_k5_errors(scene, first, per_pose: dict, config) -> dict:
    """Strategy name -> the final k5 error (mm; None when the merge lost k1, k2 or k5 and
    the first estimate stands, which is then the error)."""
    from tabgrasp.bench.pulltabs import is_unsure
    from tabgrasp.perception.pulltab import GOAL_KEYPOINTS

    truth = scene.keypoints[scene.target_cable][4]
    first_error = float(first.keypoint_error_m[4] * 1e3)
    errors = {}
    for name, (always, when_unsure, with_first) in STRATEGIES.items():
        poses = list(always)
        if when_unsure and is_unsure(_merged([per_pose[p] for p in always], config), UNSURE_BELOW):
            poses += list(when_unsure)
        looks = [per_pose[pose] for pose in poses]
        if with_first:
            looks.insert(0, ([view.camera for view in first.look.views], first.look.detection))
        if not looks:
            errors[name] = first_error
            continue
        tab = _merged(looks, config)
        if not (tab.found and bool(tab.ok[GOAL_KEYPOINTS].all())):
            errors[name] = first_error  # the loop keeps the first estimate then
            continue
        errors[name] = float(np.linalg.norm(np.asarray(tab.keypoints)[4] - truth) * 1e3)
    return errors


def _merged(looks: list, config):
    """One look's detection, or several ``(cameras, PullTab)`` looks merged."""
    from tabgrasp.perception import merge_detections

    if len(looks) == 1:
        return looks[0][1]
    return merge_detections([t for _, t in looks], [c for c, _ in looks], config.detection)[0]


def probing_final_goal(self, planned):
    """:meth:`DetectedGoals.final_goal` as shipped, after probing every pose and strategy."""
    scene = planned.truth
    per_pose = detect_poses(scene, self.models, self.config)
    probe = strategy_k5_errors(scene, planned.estimate, per_pose, self.config)
    confidence = {
        name: float(np.min(tab.confidence[[0, 1, 4]])) if tab.found else 0.0
        for name, (_, tab) in per_pose.items()
    }
    goal, fields = _final_goal(self, planned)
    fields["final_look_probe"] = probe
    fields["final_look_probe_confidence"] = confidence
    return goal, fields


def probe_table(records: list[dict]) -> tuple[list[dict], dict]:
    """The probed records and strategy name -> (N,) final k5 errors (mm), older names mapped;
    strategies missing from some record are left out."""
    probed = [r for r in records if r.get("final_look_probe")]
    table = {}
    for name in STRATEGIES:
        old = [key for key, new in _OLD_NAMES.items() if new == name]
        keys = [name, *old]
        if not all(any(k in r["final_look_probe"] for k in keys) for r in probed):
            continue  # a strategy added after these records were made
        table[name] = np.array(
            [
                next(r["final_look_probe"][k] for k in keys if k in r["final_look_probe"])
                for r in probed
            ],
            dtype=float,
        )
    return probed, table


def summarize(records: list[dict]) -> dict:
    """Per strategy: reached (< 1 mm), k5 median / p95, by port group, and paired against
    :data:`BASELINE`."""
    from scipy.stats import binomtest

    probed, table = probe_table(records)
    ports = np.array([int(r["target_port"]) for r in probed])
    edge = np.asarray(is_edge_port(ports), dtype=bool)
    baseline_reached = table[BASELINE] < REACH_MM
    run_errors = np.array([r["final_look_k5_error_mm"] for r in probed], dtype=float)
    matching = [n for n, e in table.items() if np.allclose(e, run_errors, atol=1e-6)]
    success = np.array([bool(r["success"]) for r in probed])
    out = {
        "scenes": len(records),
        "probed": len(probed),
        "edge_port_scenes": int(edge.sum()),
        "run_successes": int(sum(bool(r["success"]) for r in records)),
        "baseline": BASELINE,
        "shipped": SHIPPED,
        # the strategies that give the run's own final k5 back (its rule among them)
        "match_the_run": matching,
        # scenes whose run success equals "the run's rule reached" (the rest: obstacle above,
        # unstable, or a tip that lagged its goal)
        "reached_agrees_with_run_success": (
            int(np.sum((table[matching[0]] < REACH_MM) == success)) if matching else None
        ),
        "strategies": {},
    }
    for name, error in table.items():
        reached = error < REACH_MM
        won = int(np.sum(reached & ~baseline_reached))
        lost = int(np.sum(~reached & baseline_reached))
        out["strategies"][name] = {
            "poses_always": list(STRATEGIES[name][0]),
            "poses_when_unsure": list(STRATEGIES[name][1]),
            "with_first_look": STRATEGIES[name][2],
            "reached": int(reached.sum()),
            "reached_edge": int(reached[edge].sum()),
            "reached_middle": int(reached[~edge].sum()),
            "k5_median_mm": round(float(np.median(error)), 3),
            "k5_p95_mm": round(float(np.percentile(error, 95)), 3),
            "edge_k5_p95_mm": round(float(np.percentile(error[edge], 95)), 3)
            if edge.any()
            else None,
            "against_baseline": {
                "won": won,
                "lost": lost,
                "mcnemar_p": float(binomtest(won, won + lost, 0.5).pvalue) if won + lost else 1.0,
            },
        }
    return out


def plot(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary["strategies"])
    reached = [summary["strategies"][n]["reached"] / summary["probed"] for n in names]
    colours = {BASELINE: "C3", SHIPPED: "C2"}
    fig, ax = plt.subplots(figsize=(8, 0.35 * len(names) + 1.2))
    bars = ax.barh(names, reached, color=[colours.get(n, "C0") for n in names])
    ax.bar_label(bars, fmt="%.3f", fontsize=8)
    ax.invert_yaxis()
    ax.set_xlim(min(reached) - 0.05, 1.0)
    ax.set_xlabel(f"share of scenes whose final k5 is within {REACH_MM:g} mm")
    ax.set_title(f"Final look strategies, {summary['probed']} scenes (red: before, green: shipped)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = loop_arguments(__doc__.split("\n\n")[0], seed=2)
    parser.add_argument(
        "--reuse", action="store_true", help="summarise the scenes.jsonl already in --out"
    )
    args = parser.parse_args()
    if not args.reuse:
        goals.DetectedGoals.final_goal = probing_final_goal  # the forked workers inherit it
        run_final_look_loop(args, progress=True)
    path = args.out / "scenes.jsonl"
    records = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    summary = summarize(records)
    summary["poses"] = [
        {"name": n, "distance_m": d, "sideways_m": x, "height_m": z, "gripper_shown": g}
        for n, d, x, z, g in POSES
    ]
    (args.out / "final_look_poses.json").write_text(json.dumps(summary, indent=2))
    plot(summary, args.out / "strategies.png")
    for name, row in summary["strategies"].items():
        vs = row["against_baseline"]
        print(
            f"{name:34s} {row['reached']:4d} (edge {row['reached_edge']:3d}) "
            f"k5 {row['k5_median_mm']:.2f} / {row['k5_p95_mm']:.2f} mm  "
            f"+{vs['won']} -{vs['lost']} p {vs['mcnemar_p']:.3f}"
        )


if __name__ == "__main__":
    main()
