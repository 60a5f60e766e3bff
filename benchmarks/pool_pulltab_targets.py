"""The pull tab targets on several benchmark seeds pooled, with bootstrap confidence intervals.

A p95 of one ``tabgrasp bench pulltabs`` run (30 scenes, 270 tabs) is the 14th-worst tab:
from one seed to the next it moves by more than the target's margin. This pools runs of
several seeds (each a ``bench pulltabs`` output folder, its ``tabs.json``) per *group* (one
setting, e.g. one pose or the second look), and reports per key point (k1..k5, and ``all``:
every point of every found tab) the median and p95 with 95 % bootstrap intervals, per run
and pooled, against the targets (median <= 0.5 mm, p95 <= 1.5 mm), and pooled for the loop
and the solid tabs and for the edge and the middle ports (``tabgrasp.data.is_edge_port``).
The bootstrap resamples whole tabs (a tab's five points are not independent), 2,000 times,
with a fixed seed.
``pooled.json`` and ``pooled.png`` (p95 and median per key point, intervals as bars, the
targets as lines) go to ``--out``.

    .venv/bin/python benchmarks/pool_pulltab_targets.py \\
        --group "one pose" results/pool/one-s3 results/pool/one-s4 \\
        --group "second look" results/pool/second-s3 results/pool/second-s4 \\
        --out results/pool
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

POINTS = ("k1", "k2", "k3", "k4", "k5")
TARGET_MEDIAN_MM = 0.5
TARGET_P95_MM = 1.5
RESAMPLES = 2000
CONFIDENCE = 0.95


def load_run(folder: Path) -> dict:
    """One run: its seed, the (N, 5) 3D errors (mm) of the tabs found, the count not found."""
    folder = Path(folder)
    from tabgrasp.bench.pulltabs import read_tab_rows

    summary_path = folder / "summary.json"
    if not summary_path.is_file():
        raise ValueError(f"{folder} holds no summary.json: not a bench pulltabs run")
    rows = read_tab_rows(folder)
    run = json.loads(summary_path.read_text())["run"]
    found = [r for r in rows if r.get("found") and r.get("error_3d_mm")]
    errors = np.array([r["error_3d_mm"] for r in found], dtype=float).reshape(-1, len(POINTS))
    if not np.isfinite(errors).all():
        raise ValueError(f"{folder}: a found tab without all five errors")
    return {
        "folder": str(folder),
        "seed": int(run["seed"]),
        "scenes": int(run["scenes"]),
        "errors": errors,
        "style": np.array([r.get("style", "") for r in found]),
        "port": np.array([int(r.get("port", -1)) for r in found]),
        "not_found": len(rows) - len(errors),
    }


def _subsets(runs: list[dict]) -> dict:
    """Pooled statistics of the loop / solid tabs and of the edge / middle ports."""
    from tabgrasp.data import is_edge_port

    style = np.concatenate([run["style"] for run in runs])
    port = np.concatenate([run["port"] for run in runs])
    edge = np.array([p >= 0 and is_edge_port(int(p)) for p in port], dtype=bool)
    masks = {
        "loop": style == "loop",
        "solid": style == "solid",
        "edge_ports": edge,
        "middle_ports": (port >= 0) & ~edge,
    }
    errors = np.concatenate([run["errors"] for run in runs])
    return {
        name: {"tabs_found": int(mask.sum()), "statistics": describe(errors[mask])}
        for name, mask in masks.items()
        if mask.sum() >= 2
    }


def _statistics(errors: np.ndarray) -> np.ndarray:
    """(6, 2): median and p95 of k1..k5 and of all points, for (N, 5) errors."""
    columns = [errors[:, i] for i in range(errors.shape[1])] + [errors.ravel()]
    return np.array([[np.median(c), np.percentile(c, 95)] for c in columns])


def bootstrap_intervals(errors: np.ndarray, seed: int = 0) -> np.ndarray:
    """(6, 2, 2): the percentile interval (low, high) of each statistic of :func:`_statistics`,
    resampling whole tabs (rows of ``errors``) ``RESAMPLES`` times."""
    if len(errors) < 2:
        raise ValueError("a bootstrap needs at least two tabs")
    rng = np.random.default_rng(seed)
    draws = np.empty((RESAMPLES, len(POINTS) + 1, 2))
    for i in range(RESAMPLES):
        draws[i] = _statistics(errors[rng.integers(len(errors), size=len(errors))])
    tail = 50.0 * (1.0 - CONFIDENCE)
    return np.moveaxis(np.percentile(draws, [tail, 100.0 - tail], axis=0), 0, -1)


def describe(errors: np.ndarray, seed: int = 0) -> dict:
    """Median and p95 with their intervals per key point and for all points; targets met?"""
    values, intervals = _statistics(errors), bootstrap_intervals(errors, seed)
    result = {}
    for name, value, interval in zip((*POINTS, "all"), values, intervals):
        result[name] = {
            "median_mm": round(float(value[0]), 4),
            "median_interval_mm": np.round(interval[0], 4).tolist(),
            "p95_mm": round(float(value[1]), 4),
            "p95_interval_mm": np.round(interval[1], 4).tolist(),
            "median_met": bool(value[0] <= TARGET_MEDIAN_MM),
            "p95_met": bool(value[1] <= TARGET_P95_MM),
        }
    return result


def pool_group(runs: list[dict]) -> dict:
    """Per run and pooled statistics of one group's runs (distinct seeds)."""
    seeds = [run["seed"] for run in runs]
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"a group holds the same seed twice: {seeds}")
    pooled = np.concatenate([run["errors"] for run in runs])
    return {
        "runs": [
            {
                "folder": run["folder"],
                "seed": run["seed"],
                "scenes": run["scenes"],
                "tabs_found": len(run["errors"]),
                "not_found": run["not_found"],
                "statistics": describe(run["errors"]),
            }
            for run in runs
        ],
        "pooled": {
            "seeds": seeds,
            "tabs_found": len(pooled),
            "not_found": sum(run["not_found"] for run in runs),
            "statistics": describe(pooled),
            "subsets": _subsets(runs),
        },
    }


def plot(groups: dict, path: Path) -> None:
    """p95 and median per key point, pooled, each group's interval as an error bar."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = (*POINTS, "all")
    figure, axes = plt.subplots(1, 2, figsize=(11, 4))
    width = 0.8 / max(len(groups), 1)
    for g, (label, group) in enumerate(groups.items()):
        stats = group["pooled"]["statistics"]
        x = np.arange(len(names)) + (g - 0.5 * (len(groups) - 1)) * width
        for axis, key in zip(axes, ("p95", "median")):
            value = np.array([stats[n][f"{key}_mm"] for n in names])
            interval = np.array([stats[n][f"{key}_interval_mm"] for n in names])
            error = np.abs(interval.T - value)
            seeds = group["pooled"]["seeds"]
            axis.bar(x, value, width, yerr=error, capsize=3, label=f"{label} (seeds {seeds})")
    for axis, key, target in zip(axes, ("p95", "median"), (TARGET_P95_MM, TARGET_MEDIAN_MM)):
        axis.axhline(target, color="k", linestyle="--", linewidth=1, label=f"target {target} mm")
        axis.set_xticks(np.arange(len(names)), names)
        axis.set_ylabel(f"3D error {key} (mm), 95 % bootstrap interval")
        axis.legend(fontsize=7)
    figure.suptitle("pull tab key points, benchmark seeds pooled")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--group",
        nargs="+",
        action="append",
        required=True,
        metavar=("NAME", "RUN"),
        help="a group's name, then its bench pulltabs output folders (one per seed)",
    )
    parser.add_argument("--out", type=Path, default=Path("results/pulltab-targets-pooled"))
    args = parser.parse_args()
    groups = {}
    for name, *folders in args.group:
        if not folders:
            raise SystemExit(f"--group {name!r} names no run folder")
        groups[name] = pool_group([load_run(Path(f)) for f in folders])
        stats = groups[name]["pooled"]["statistics"]
        print(f"{name} ({groups[name]['pooled']['tabs_found']} tabs):")
        for point in (*POINTS, "all"):
            s = stats[point]
            print(
                f"  {point:3s} median {s['median_mm']:.2f} {s['median_interval_mm']}  "
                f"p95 {s['p95_mm']:.2f} {s['p95_interval_mm']}"
            )
        for subset, part in groups[name]["pooled"]["subsets"].items():
            stats = part["statistics"]
            line = "  ".join(
                f"{p} {stats[p]['median_mm']:.2f}/{stats[p]['p95_mm']:.2f}"
                for p in (*POINTS, "all")
            )
            print(f"  {subset} ({part['tabs_found']} tabs), median/p95: {line}")
    args.out.mkdir(parents=True, exist_ok=True)
    summary = {
        "targets_mm": {"median": TARGET_MEDIAN_MM, "p95": TARGET_P95_MM},
        "bootstrap": {"resamples": RESAMPLES, "confidence": CONFIDENCE, "unit": "tab"},
        "groups": groups,
    }
    (args.out / "pooled.json").write_text(json.dumps(summary, indent=1) + "\n")
    plot(groups, args.out / "pooled.png")


if __name__ == "__main__":
    main()
