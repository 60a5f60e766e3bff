"""Where should the rig stand to see a pull tab, and how should several looks be merged?

``tabgrasp bench pulltabs`` looks at every tab from one rig pose (0.2 m in front of the
nominal tip, 3 cm above it). This renders each tab of the benchmark scenes from several
candidate poses (``--poses heights``: working distance and height; ``--poses sideways``: the
rig shifted 4 cm to either side; ``--poses second-look``: the shipped pose and its second
look only, to retune ``--second-look-below``), runs
:func:`tabgrasp.perception.detect_pulltab` on each pose's stereo pair alone, and then, from
the stored 2D key points, triangulates every
candidate *strategy* side by side on the same tabs and images:

* one pose: its own pair (``pair``: what ``detect_pulltab`` returns; ``first``: the key
  points of the first prompt; ``mean``: the mean of the first and the refined key points);
* two or three poses, least squares over all their views (``lsq``; ``mean`` the same on the
  mean key points);
* a second look (``second-look<c``): the first pose's pair, and both poses (robust merge)
  only for the tabs whose k1, k2 or k5 confidence from the first is below ``c``, as
  ``tabgrasp bench pulltabs --second-look-below c`` does;
* two or three poses, the robust merge (``robust``, :func:`tabgrasp.triangulate_robust`, what
  ``detect_pulltab`` does with more than two views): per key point the views that agree
  within ``--inlier-px`` (the detector's ``max_reprojection_px``, 3 px).

Per strategy: 3D error per key point (median, p95, mm) and the share of k5 within 0.9 mm.
``summary.json``, ``strategies.png`` (those figures as bars) and ``views.npz`` (every tab's
2D key points and cameras, for offline reanalysis) go to ``--out``.

    .venv/bin/python benchmarks/bench_pulltab_poses.py --scenes 30 --seed 1 \
        --out results/pulltab-poses-30-s1
    .venv/bin/python benchmarks/bench_pulltab_poses.py --reuse --out results/pulltab-poses-30-s1

Seed 1 chooses (its scenes are not the 30 of ``bench pulltabs --seed 0``); seed 0 reports.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np

from tabgrasp.perception.pulltab import DetectionConfig, detect_pulltab, load_pulltab_models

# (name, working distance m, sideways m, height above the nominal tip m)
POSES = (
    ("d20z3", 0.20, 0.0, 0.03),  # the benchmark's pose
    ("d20z5", 0.20, 0.0, 0.05),
    ("d18z4", 0.18, 0.0, 0.04),
    ("d16z3", 0.16, 0.0, 0.03),
    ("d16z5", 0.16, 0.0, 0.05),
    ("d20x-4z3", 0.20, -0.04, 0.03),  # sideways: a wider horizontal baseline with the first
    ("d20x+4z3", 0.20, 0.04, 0.03),
)  # level with the tip (z0) the tab is seen edge on: measured much worse, left out
MIN_PAIR_ANGLE = np.radians(DetectionConfig().min_pair_angle_deg)  # the detector's merge
SECOND_LOOK_THRESHOLDS = (0.1, 0.2)  # confidences of the default second-look strategies
POSE_SETS = {
    "heights": ("d20z3", "d20z5", "d18z4", "d16z3", "d16z5"),
    "sideways": ("d20z3", "d20x-4z3", "d20x+4z3"),
    "second-look": ("d20z3", "d20z5"),  # the shipped pose and its second look: for retuning
    "second-look-closer": ("d20z3", "d20z5", "d18z4", "d16z3"),  # the second look from closer
}


def collect(n_scenes: int, seed: int, models: tuple, poses=POSES) -> dict:
    """Render every tab from every pose and detect it per pose with ``models`` (segmenter,
    key point model); arrays keyed by name."""
    import torch
    from tqdm import tqdm

    from tabgrasp.bench.pulltabs import NOMINAL_TIP, PullTabBenchConfig, benchmark_ports
    from tabgrasp.sim import gantry_pose

    torch.set_num_threads(1)
    segmenter, keypoint_model = models
    config = PullTabBenchConfig()
    keys = ("truth", "K", "T", "pixels", "first_pixels", "spread", "found", "meta")
    rows = {k: [] for k in keys}
    for index in tqdm(range(n_scenes), desc="scenes"):
        for scene, tab, hinge, appearance in benchmark_ports(index, seed, None):
            views = []  # every pose under the port's one appearance
            for _, distance, sideways, height in poses:
                pose = gantry_pose(hinge + NOMINAL_TIP, distance, (sideways, height))
                views.extend(scene.render(pose, config.rig, appearance))
            rows["truth"].append(scene.keypoints[tab])
            cameras = [v.camera for v in views]
            rows["K"].append([c.K for c in cameras])
            rows["T"].append([c.T_world_camera for c in cameras])
            pixels, first_pixels, spreads, found = [], [], [], []
            for first in range(0, len(views), 2):  # each pose's pair alone, as shipped
                pair = views[first : first + 2]
                detection = detect_pulltab(
                    np.stack([v.rgb for v in pair]),
                    cameras[first : first + 2],
                    hinge,
                    segmenter,
                    keypoint_model,
                    config.detection,
                )
                pixels.extend(detection.keypoints_2d)
                first_pixels.extend(detection.first_keypoints_2d)
                spread = np.full((2, 5), np.nan)
                if detection.spread.shape == (2, 5):
                    spread = detection.spread
                spreads.extend(spread)
                found.append(detection.found)
            rows["pixels"].append(pixels)
            rows["first_pixels"].append(first_pixels)
            rows["spread"].append(spreads)
            rows["found"].append(found)
            params = scene.tab_params[tab]
            port = int(scene.occupied_ports[tab])
            rows["meta"].append([index, tab, port, params.style == "solid", params.bend_deg])
    return {k: np.array(v, dtype=float) for k, v in rows.items()}


def _cameras(data: dict, tab: int, views) -> list:
    from tabgrasp import Camera

    return [Camera(data["K"][tab, v], data["T"][tab, v], 640, 480) for v in views]


def evaluate(data: dict, strategy: tuple[str, tuple[int, ...]], inlier_px: float) -> dict:
    """3D errors (mm) of one strategy: (rule, pose indices).

    Rules: ``pair`` / ``lsq`` least squares over the poses' views, ``robust``
    :func:`~tabgrasp.triangulation.triangulate_robust`, ``first`` least squares on the key
    points of the first prompt, ``mean`` on the mean of the first and refined key points.
    """
    from tabgrasp.triangulation import triangulate, triangulate_robust

    rule, pose_indices = strategy
    views = [2 * p + side for p in pose_indices for side in (0, 1)]
    errors, lost, second_looks = [], 0, 0
    for tab in range(len(data["truth"])):
        if rule.startswith("second-look"):
            found = _second_look(data, tab, pose_indices, float(rule.split("<")[1]), inlier_px)
            if found is None:
                lost += 1
                continue
            points, looked = found
            second_looks += looked
            errors.append(1e3 * np.linalg.norm(points - data["truth"][tab], axis=1))
            continue
        if not all(data["found"][tab, p] for p in pose_indices):
            lost += 1
            continue
        cameras = _cameras(data, tab, views)
        pixels = data["pixels"][tab, views]
        if rule == "first":
            pixels = data["first_pixels"][tab, views]
        elif rule == "mean":
            pixels = 0.5 * (pixels + data["first_pixels"][tab, views])
        if rule == "robust":
            points = triangulate_robust(
                cameras, pixels, inlier_px=inlier_px, min_pair_angle=MIN_PAIR_ANGLE
            ).points
        else:
            points = triangulate(cameras, pixels).points
        errors.append(1e3 * np.linalg.norm(points - data["truth"][tab], axis=1))
    errors = np.array(errors)
    return {
        "tabs": len(errors),
        "not_found": lost,
        "median_mm": np.nanmedian(errors, axis=0).round(3).tolist(),
        "p95_mm": np.nanpercentile(errors, 95, axis=0).round(3).tolist(),
        "all_median_mm": round(float(np.nanmedian(errors)), 3),
        "all_p95_mm": round(float(np.nanpercentile(errors, 95)), 3),
        "k5_within_0.9mm": round(float(np.mean(errors[:, 4] < 0.9)), 4),
        "unresolved_points": int(np.isnan(errors).sum()),
        "second_looks": second_looks,
    }


def _second_look(data: dict, tab: int, pose_indices, below: float, inlier_px: float):
    """What ``look_and_detect`` does with ``second_look_below``: the first pose's pair; the
    second pose too when the first found nothing or its k1, k2 or k5 confidence is below
    ``below``; the found ones merged robustly. (points, second look taken) or None."""
    from tabgrasp.perception.pulltab import GOAL_KEYPOINTS, keypoint_confidence
    from tabgrasp.triangulation import triangulate_robust

    def pair_views(pose: int) -> list[int]:
        return [2 * pose, 2 * pose + 1]

    first, second = pose_indices
    if data["found"][tab, first]:
        views = pair_views(first)
        result = triangulate_robust(
            _cameras(data, tab, views),
            data["pixels"][tab, views],
            inlier_px=inlier_px,
            min_pair_angle=MIN_PAIR_ANGLE,
        )
        spread = data["spread"][tab, views]
        confidence = keypoint_confidence(
            result.reprojection_error, spread, result.inliers, result.ok
        )
        if confidence[GOAL_KEYPOINTS].min() >= below:  # the rule of bench.pulltabs.is_unsure
            return result.points, 0
    found = [p for p in (first, second) if data["found"][tab, p]]
    if not found:
        return None
    views = [v for p in found for v in pair_views(p)]
    pixels = data["pixels"][tab, views]
    merged = triangulate_robust(
        _cameras(data, tab, views), pixels, inlier_px=inlier_px, min_pair_angle=MIN_PAIR_ANGLE
    )
    return merged.points, 1


def strategies(n_poses: int, second_look_below=SECOND_LOOK_THRESHOLDS) -> list:
    single = [(rule, (p,)) for p in range(n_poses) for rule in ("pair", "first", "mean")]
    pairs = [
        (rule, combo)
        for combo in itertools.combinations(range(n_poses), 2)
        for rule in ("lsq", "robust", "mean")
    ]
    triples = [
        (rule, (0, *combo))  # the benchmark's pose and two more
        for combo in itertools.combinations(range(1, n_poses), 2)
        for rule in ("lsq", "robust")
    ]
    second_looks = [
        (f"second-look<{below}", (0, p))  # str(float) round-trips: evaluate() parses it
        for p in range(1, n_poses)
        for below in sorted(set(second_look_below))
    ]
    return single + pairs + triples + second_looks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=30)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--inlier-px", type=float, default=3.0)
    parser.add_argument("--out", type=Path, default=Path("results/pulltab-poses"))
    parser.add_argument(
        "--poses", choices=sorted(POSE_SETS), default="heights", help="which candidate poses"
    )
    parser.add_argument("--reuse", action="store_true", help="evaluate the stored views.npz")
    parser.add_argument("--segmenter-weights", type=Path, help="default: the shipped segmenter")
    parser.add_argument(
        "--keypoint-weights",
        type=Path,
        action="append",
        help="default: the shipped key points; repeated: their ensemble",
    )
    parser.add_argument(
        "--second-look-below",
        type=float,
        nargs="+",
        default=list(SECOND_LOOK_THRESHOLDS),
        help="confidence thresholds of the second-look strategies",
    )
    args = parser.parse_args()
    if not all(0.0 < below <= 1.0 for below in args.second_look_below):
        raise SystemExit("--second-look-below values must be in (0, 1]")
    if not 1 <= args.scenes <= 1000:
        raise SystemExit("--scenes must be in [1, 1000]")
    args.out.mkdir(parents=True, exist_ok=True)
    if args.reuse and (args.segmenter_weights or args.keypoint_weights):
        raise SystemExit("--reuse evaluates the stored key points: weights have no use there")
    stored = args.out / "views.npz"
    poses = [p for p in POSES if p[0] in POSE_SETS[args.poses]]
    if args.reuse:
        data = dict(np.load(stored))
        # the run's own seed, size and poses (older files lack them: then the options say)
        args.seed = int(data.pop("seed", args.seed))
        args.scenes = int(data.pop("scenes", args.scenes))
        stored_poses = [str(n) for n in data.pop("pose_names", [p[0] for p in poses])]
        if stored_poses != [p[0] for p in poses]:
            raise SystemExit(f"{stored} holds poses {stored_poses}: pass the matching --poses")
        models = json.loads(str(data.pop("models", "null")))  # older files: not recorded
    else:
        from tabgrasp.bench.pulltabs import describe_model

        loaded = load_pulltab_models(args.segmenter_weights, args.keypoint_weights)
        models = [describe_model(model) for model in loaded]
        data = collect(args.scenes, args.seed, loaded, poses)
        names = np.array([p[0] for p in poses])
        np.savez_compressed(
            stored,
            seed=args.seed,
            scenes=args.scenes,
            pose_names=names,
            models=json.dumps(models),
            **data,
        )
    names = [name for name, *_ in poses]
    results = []
    for strategy in strategies(len(poses), args.second_look_below):
        if strategy[0] in ("first", "mean") and "first_pixels" not in data:
            continue  # a file from before the first prompt's key points were stored
        row = evaluate(data, strategy, args.inlier_px)
        row["strategy"] = f"{strategy[0]}:" + "+".join(names[p] for p in strategy[1])
        results.append(row)
        print(
            f"{row['strategy']:28s} k5 {row['median_mm'][4]:.2f}/{row['p95_mm'][4]:.2f} "
            f"all {row['all_median_mm']:.2f}/{row['all_p95_mm']:.2f} "
            f"k1 {row['median_mm'][0]:.2f}/{row['p95_mm'][0]:.2f} "
            f"k3 {row['median_mm'][2]:.2f}/{row['p95_mm'][2]:.2f} "
            f"<0.9 {row['k5_within_0.9mm']:.3f} lost {row['not_found']} "
            f"second looks {row['second_looks']}"
        )
    summary = {
        "poses": [dict(zip(("name", "distance_m", "sideways_m", "height_m"), p)) for p in poses],
        "inlier_px": args.inlier_px,
        "seed": args.seed,
        "scenes": args.scenes,
        "models": models,
        "strategies": results,
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    plot_strategies(results, args.out / "strategies.png", f"seed {args.seed}, {args.scenes} scenes")


def plot_strategies(results: list[dict], path: Path, title: str) -> None:
    """k5 median / p95 and the share within 0.9 mm of each strategy, as bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = [r for r in results if not r["strategy"].startswith(("first:", "mean:"))]
    labels = [r["strategy"] for r in shown]
    rows = np.arange(len(shown))
    figure, (errors, share) = plt.subplots(1, 2, figsize=(11, 0.28 * len(shown) + 1.5), sharey=True)
    errors.barh(rows, [r["p95_mm"][4] for r in shown], color="#c9d7ea", label="k5 p95")
    errors.barh(rows, [r["median_mm"][4] for r in shown], color="#3a6ea5", label="k5 median")
    errors.axvline(1.5, color="k", lw=0.8, ls="--")  # the p95 target
    errors.set_xlabel("3D error, mm (dashed: the 1.5 mm p95 target)")
    errors.legend(loc="lower right", fontsize=8)
    share.barh(rows, [100 * r["k5_within_0.9mm"] for r in shown], color="#6aa56a")
    share.set_xlabel("k5 within 0.9 mm, %")
    share.set_xlim(50, 100)
    errors.set_yticks(rows, labels, fontsize=7)
    errors.invert_yaxis()
    figure.suptitle(f"Pull tab poses and merges ({title})")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


if __name__ == "__main__":
    main()
