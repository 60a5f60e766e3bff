"""Compare pull tab benchmark runs tab by tab: 3D errors paired, better / worse, Wilcoxon p.

Each run is a ``tabgrasp bench pulltabs`` output folder (its ``tabs.json`` or
``tabs.json.gz``); runs are paired on the tabs both found (by scene seed and tab index), so
two runs of the same scenes with different models or settings compare without the
scene-to-scene spread. Per key point (k1..k5, and ``all``: every point of every tab) the
medians and p95s of both, and for k5 the share within 0.9 mm (about where the planning loop
stops succeeding, ``loop_success_by_k5.py``); tabs where ``after`` is better and worse, and
the two-sided Wilcoxon signed-rank p (SciPy) of the paired errors (for ``all``: of each
tab's mean error over its five points).

    .venv/bin/python benchmarks/compare_pulltab_runs.py results/pulltabs-30-before \\
        results/pulltabs-30-after --out results/pulltabs-compare.json

Runs of several seeds pool when their folders are joined by commas (``s3,s4,s5``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy.stats import wilcoxon

K5_WITHIN_MM = 0.9
POINTS = ("k1", "k2", "k3", "k4", "k5")


def load_tabs(folder: Path) -> dict[tuple[int, int], list[float]]:
    """(scene seed, tab index) -> the five 3D errors (mm) of each tab found in the run."""
    from tabgrasp.bench.pulltabs import read_tab_rows

    found = {}
    for row in read_tab_rows(folder):
        errors = row.get("error_3d_mm")
        if row.get("found") and errors is not None and None not in errors:
            found[(int(row["scene_seed"]), int(row["tab_index"]))] = [float(e) for e in errors]
    return found


def load_pooled(spec: str) -> dict[tuple[int, int], list[float]]:
    """The tabs of one run folder, or of several joined by commas (runs of other seeds,
    pooled: ``a,b,c``); a tab found in two of them is an error (the same scenes twice)."""
    pooled: dict[tuple[int, int], list[float]] = {}
    for folder in (part for part in str(spec).split(",") if part):
        tabs = load_tabs(Path(folder))
        twice = set(tabs) & set(pooled)
        if twice:
            raise ValueError(f"{folder} repeats {len(twice)} tabs of the runs before it in {spec}")
        pooled.update(tabs)
    if not pooled:
        raise ValueError(f"no run folder in {spec!r}")
    return pooled


def _paired(before: np.ndarray, after: np.ndarray) -> dict:
    differs = before != after
    p = float(wilcoxon(before[differs], after[differs]).pvalue) if differs.sum() > 0 else 1.0
    return {
        "median_mm": [float(np.median(before)), float(np.median(after))],
        "p95_mm": [float(np.percentile(before, 95)), float(np.percentile(after, 95))],
        "better": int(np.sum(after < before)),
        "worse": int(np.sum(after > before)),
        "wilcoxon_p": p,
        # a change meant to leave the errors alone (a new runtime) is read from this
        "largest_change_mm": float(np.max(np.abs(after - before))),
    }


def compare(before: dict, after: dict) -> dict:
    """The paired statistics of ``after`` against ``before`` on the tabs both found."""
    shared = sorted(set(before) & set(after))
    if not shared:
        raise ValueError("the two runs share no found tab")
    b = np.array([before[key] for key in shared])  # (T, 5)
    a = np.array([after[key] for key in shared])
    result = {"shared_tabs": len(shared)}
    for index, name in enumerate(POINTS):
        result[name] = _paired(b[:, index], a[:, index])
    # All points: medians and p95 over every point (as bench pulltabs reports them); the
    # better / worse counts and the test over each tab's mean of its five, since the five
    # points of one tab are not independent samples.
    result["all"] = _paired(b.ravel(), a.ravel())
    per_tab = _paired(b.mean(axis=1), a.mean(axis=1))
    result["all"].update({k: per_tab[k] for k in ("better", "worse", "wilcoxon_p")})
    result["k5"]["within_0_9_mm"] = [
        float(np.mean(b[:, 4] < K5_WITHIN_MM)),
        float(np.mean(a[:, 4] < K5_WITHIN_MM)),
    ]
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", help="a run folder, or several joined by commas (pooled)")
    parser.add_argument("after", nargs="+", help="the same for each run to compare")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    before = load_pooled(args.before)
    result = {"before": str(args.before), "comparisons": {}}
    for folder in args.after:
        c = compare(before, load_pooled(folder))
        result["comparisons"][str(folder)] = c
        k5, every = c["k5"], c["all"]
        print(
            f"{folder} ({c['shared_tabs']} tabs): k5 median {k5['median_mm'][0]:.2f} -> "
            f"{k5['median_mm'][1]:.2f} mm, p95 {k5['p95_mm'][0]:.2f} -> {k5['p95_mm'][1]:.2f}, "
            f"within 0.9 mm {k5['within_0_9_mm'][0]:.1%} -> {k5['within_0_9_mm'][1]:.1%}, "
            f"better {k5['better']} / worse {k5['worse']}, Wilcoxon p {k5['wilcoxon_p']:.2g}; "
            f"all points median {every['median_mm'][0]:.2f} -> {every['median_mm'][1]:.2f}, "
            f"p {every['wilcoxon_p']:.2g}"
        )
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
