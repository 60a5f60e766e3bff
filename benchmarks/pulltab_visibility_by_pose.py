"""From where can the rig see a pull tab's key points? The simulator's visibility, no networks.

At the switch's edge ports the other ports' cables cross in front of the tab on their way to
the bundle, and the tip is hidden in a view far more often than in the middle. This renders
every tab of the benchmark scenes (``tabgrasp bench pulltabs``'s scenes and appearance) with
the rig at several heights above the nominal tip (``--heights``, cm; ``--distance`` m in
front) and reads each key point's visibility from the render's depth and tab ids
(:func:`tabgrasp.data.pulltabs.keypoint_visibility`, the data set's rule: nothing nearer than
1.5 mm in front of the point). Per pose and port group (edge ports 0-2, 15-17; the middle):
the share of tabs whose k5 is seen in both views of the pair, in at least one, and whose
goal points k1, k2, k5 are all seen in both. ``visibility.json`` and ``visibility.png`` go to
``--out``. The training data's rig heights are -1..5 cm (``PullTabDataConfig``): a pose above
them would need data drawn there before a network could use it.

With ``--after-plan`` (target ports only) each scene first runs the ``tabgrasp`` plan on the
simulator's goals, so the rig looks with the gripper arrived under the tab (rendered) and the
cables it pushed down where they ended: what a final look (``--goals detected-final-look`` of
the planning benchmark) can see. The JSON then also holds the runs' tip errors.

    .venv/bin/python benchmarks/pulltab_visibility_by_pose.py --scenes 20 --seed 0 \\
        --out results/pulltab-visibility-s0
    .venv/bin/python benchmarks/pulltab_visibility_by_pose.py --scenes 200 --seed 0 \\
        --ports target --heights 0 3 5 7 --out results/pulltab-visibility-targets-s0
    .venv/bin/python benchmarks/pulltab_visibility_by_pose.py --scenes 200 --seed 0 \\
        --ports target --heights 3 5 --after-plan --out results/pulltab-visibility-after-plan-s0
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

DEFAULT_HEIGHTS_CM = (-1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0)  # above 8: out of view
GOALS = [0, 1, 4]  # k1, k2, k5: the planner's p_f and p_p


def tab_visibility(views, keypoints: np.ndarray, tab: int) -> np.ndarray:
    """(V, 5) bool: each key point seen in each view."""
    from tabgrasp.data.pulltabs import keypoint_visibility

    seen = []
    for view in views:
        camera = view.camera
        seen.append(
            keypoint_visibility(view, camera.project(keypoints), camera.depth(keypoints), tab)
        )
    return np.array(seen)


def collect(
    n_scenes: int,
    seed: int,
    heights_cm,
    distance: float,
    target_only: bool = False,
    after_plan: bool = False,
) -> dict:
    """Visibility (tabs, poses, 2 views, 5 points) and each tab's port (with ``target_only``
    just each scene's target tab, the one the planning loop reaches for; with ``after_plan``
    seen once the ``tabgrasp`` plan on the simulator's goals has run, its tip errors (m)
    under ``tip_error``)."""
    from tqdm import tqdm

    from tabgrasp.bench.pulltabs import NOMINAL_TIP, PullTabBenchConfig, benchmark_ports
    from tabgrasp.planning.loop import run_strategy
    from tabgrasp.planning.strategies import strategy
    from tabgrasp.sim import gantry_pose

    if after_plan and not target_only:
        raise ValueError("after_plan needs target_only: the plan reaches for the target")
    rig = PullTabBenchConfig().rig
    seen, ports, tip_errors = [], [], []
    for index in tqdm(range(n_scenes), desc="scenes"):
        for scene, tab, hinge, appearance in benchmark_ports(index, seed, None, target_only):
            if after_plan:
                tip_errors.append(run_strategy(scene, strategy("tabgrasp"))["tip_error"])
            per_pose = []
            for height in heights_cm:
                pose = gantry_pose(hinge + NOMINAL_TIP, distance, (0.0, 0.01 * height))
                views = scene.render(pose, rig, appearance, show_gripper=after_plan)
                per_pose.append(tab_visibility(views, scene.keypoints[tab], tab))
            seen.append(per_pose)
            ports.append(int(scene.occupied_ports[tab]))
    data = {"seen": np.array(seen, dtype=bool), "port": np.array(ports)}
    if after_plan:
        data["tip_error"] = np.array(tip_errors, dtype=float)
    return data


def summarize(seen: np.ndarray, ports: np.ndarray, heights_cm) -> dict:
    """Shares per pose for all tabs, the edge ports and the middle ports.

    Parameters
    ----------
    seen : (T, P, 2, 5) bool array
        Tabs, poses, the pair's views, key points.
    ports : (T,) int array
    heights_cm : sequence of P float
    """
    from tabgrasp.data import is_edge_port

    seen, ports = np.asarray(seen, dtype=bool), np.asarray(ports)
    if seen.ndim != 4 or seen.shape[2:] != (2, 5) or seen.shape[1] != len(heights_cm):
        raise ValueError(f"seen must be (tabs, {len(heights_cm)} poses, 2, 5), got {seen.shape}")
    if ports.shape != (len(seen),):
        raise ValueError("one port per tab")
    edge = np.array([is_edge_port(int(p)) for p in ports], dtype=bool)
    groups = {"all": np.ones(len(seen), bool), "edge_ports": edge, "middle_ports": ~edge}
    result = {"heights_cm": list(heights_cm), "groups": {}}
    for name, members in groups.items():
        part = seen[members]
        result["groups"][name] = {
            "tabs": int(members.sum()),
            "k5_both_views": part[..., 4].all(axis=2).mean(axis=0).round(4).tolist(),
            "k5_one_view_or_more": part[..., 4].any(axis=2).mean(axis=0).round(4).tolist(),
            "goals_both_views": part[..., GOALS].all(axis=(2, 3)).mean(axis=0).round(4).tolist(),
        }
    return result


def plot(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    heights = summary["heights_cm"]
    figure, axis = plt.subplots(figsize=(7, 4))
    for (name, group), colour in zip(summary["groups"].items(), ("k", "tab:red", "tab:blue")):
        label = f"{name} ({group['tabs']} tabs)"
        axis.plot(heights, group["k5_both_views"], "o-", color=colour, label=f"{label}: k5, both")
        axis.plot(heights, group["goals_both_views"], "s--", color=colour, label="k1, k2, k5, both")
    axis.axvspan(-1, 5, color="0.9", zorder=0, label="training data heights")
    axis.set_xlabel("rig height above the nominal tip (cm)")
    axis.set_ylabel("share of tabs seen")
    axis.set_ylim(0, 1.02)
    axis.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--distance", type=float, default=0.2, help="rig distance, m")
    parser.add_argument("--heights", type=float, nargs="+", default=list(DEFAULT_HEIGHTS_CM))
    parser.add_argument(
        "--ports",
        choices=["all", "target"],
        default="all",
        help="every tab of each scene, or only its target (uniform over the row's ports)",
    )
    parser.add_argument(
        "--after-plan",
        action="store_true",
        help="look once the tabgrasp plan on the simulator's goals has run (--ports target)",
    )
    parser.add_argument("--out", type=Path, default=Path("results/pulltab-visibility"))
    args = parser.parse_args()
    if args.after_plan and args.ports != "target":
        raise SystemExit("--after-plan needs --ports target")
    if not 1 <= args.scenes <= 1000:
        raise SystemExit("--scenes must be in [1, 1000]")
    if not 0.1 <= args.distance <= 0.5 or not all(abs(h) <= 20 for h in args.heights):
        raise SystemExit("--distance must be in [0.1, 0.5] m and --heights within 20 cm")
    data = collect(
        args.scenes, args.seed, args.heights, args.distance, args.ports == "target", args.after_plan
    )
    summary = summarize(data["seen"], data["port"], args.heights)
    summary.update(seed=args.seed, scenes=args.scenes, distance_m=args.distance, ports=args.ports)
    summary["after_plan"] = args.after_plan
    if args.after_plan:
        errors = data["tip_error"]
        summary["plan_tip_error_mm"] = {
            "median": float(np.nanmedian(errors) * 1e3),
            "within_1_mm": float(np.mean(errors < 1e-3)),
        }
    for name, group in summary["groups"].items():
        print(name, group["tabs"], "k5 both", group["k5_both_views"])
        print("   goals both", group["goals_both_views"])
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "visibility.json").write_text(json.dumps(summary, indent=1) + "\n")
    plot(summary, args.out / "visibility.png")


if __name__ == "__main__":
    main()
