"""tabgrasp kernels against the reference libraries, side by side in one run.

Times (median of repeated runs, same data for both sides):
- triangulation of 10k points: tabgrasp (2 and 6 views, DLT + Gauss-Newton, and DLT alone)
  vs ``cv2.triangulatePoints`` (2 views, DLT only);
- kd-tree radius search r = 15 mm for 1000 queries on a 50k-point cable-like cloud, and the
  tree build: tabgrasp (nanoflann) vs ``scipy.spatial.cKDTree``.

Usage: python benchmarks/bench_kernels.py --out results/kernels [--repeats 15]
Writes ``kernels.json`` and prints a table; benchmarks/RESULTS.md records a run.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial import cKDTree

import tabgrasp


def median_seconds(function, repeats: int) -> float:
    function()  # warm-up: first-touch allocations and imports
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def front_cameras(count: int) -> list[tabgrasp.Camera]:
    """Cameras 0.3 m in front of the switch spanning 30 degrees, looking at the origin."""
    K = np.array([[600.0, 0, 319.5], [0, 600.0, 239.5], [0, 0, 1]])
    cameras = []
    for angle in np.linspace(-0.26, 0.26, count):
        eye = np.array([0.3 * np.sin(angle), -0.3 * np.cos(angle), 0.02])
        forward = -eye / np.linalg.norm(eye)
        right = np.cross(forward, [0, 0, 1])
        right /= np.linalg.norm(right)
        T = np.eye(4)
        T[:3, :3] = np.column_stack([right, np.cross(forward, right), forward])
        T[:3, 3] = eye
        cameras.append(tabgrasp.Camera(K, T, 640, 480))
    return cameras


def cable_cloud(n: int, rng: np.random.Generator) -> np.ndarray:
    """Points 1 mm around 30 wavy cables across a 40 x 10 x 10 cm switch front."""
    t = rng.uniform(0, 1, n)
    cable = np.arange(n) % 30
    centre = np.column_stack(
        [
            0.4 * t - 0.2,
            -0.05 + 0.03 * np.sin(5 * t + cable),
            0.1 * cable / 30 - 0.05 + 0.01 * np.cos(7 * t),
        ]
    )
    return centre + rng.normal(0, 0.001, (n, 3))


def bench_triangulation(rng, repeats):
    points = cable_cloud(10_000, rng) * 0.25
    rows = []
    for views in (2, 6):
        cameras = front_cameras(views)
        pixels = np.stack([c.project(points) for c in cameras]) + rng.normal(
            0, 0.5, (views, 10_000, 2)
        )
        refined = median_seconds(lambda c=cameras, p=pixels: tabgrasp.triangulate(c, p), repeats)
        linear = median_seconds(
            lambda c=cameras, p=pixels: tabgrasp.triangulate(c, p, max_iterations=0), repeats
        )
        row = {
            "views": views,
            "points": 10_000,
            "tabgrasp_refined_s": refined,
            "tabgrasp_dlt_s": linear,
        }
        if views == 2:
            P0, P1 = (c.projection_matrix for c in cameras)
            a, b = pixels[0].T.copy(), pixels[1].T.copy()
            row["opencv_dlt_s"] = median_seconds(
                lambda: cv2.triangulatePoints(P0, P1, a, b),  # noqa: B023 (called at once)
                repeats,
            )
            row["opencv_over_tabgrasp_dlt"] = row["opencv_dlt_s"] / linear
            row["opencv_over_tabgrasp_refined"] = row["opencv_dlt_s"] / refined
        rows.append(row)
    return rows


def bench_kdtree(rng, repeats):
    points = cable_cloud(50_000, rng)
    queries = points[:1000].copy()
    ours, theirs = tabgrasp.KDTree(points), cKDTree(points)
    row = {
        "points": 50_000,
        "queries": 1000,
        "radius_m": 0.015,
        "tabgrasp_build_s": median_seconds(lambda: tabgrasp.KDTree(points), repeats),
        "scipy_build_s": median_seconds(lambda: cKDTree(points), repeats),
        "tabgrasp_radius_s": median_seconds(lambda: ours.radius(queries, 0.015), repeats),
        "scipy_radius_s": median_seconds(lambda: theirs.query_ball_point(queries, 0.015), repeats),
    }
    row["scipy_over_tabgrasp_radius"] = row["scipy_radius_s"] / row["tabgrasp_radius_s"]
    row["scipy_over_tabgrasp_build"] = row["scipy_build_s"] / row["tabgrasp_build_s"]
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results/kernels"))
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    result = {
        "machine": {
            "cpu": platform.processor() or platform.machine(),
            "python": platform.python_version(),
            "opencv": cv2.__version__,
            "numpy": np.__version__,
        },
        "triangulation": bench_triangulation(rng, args.repeats),
        "kdtree": bench_kdtree(rng, args.repeats),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "kernels.json").write_text(json.dumps(result, indent=2))
    for row in result["triangulation"]:
        print(
            f"triangulate {row['views']} views: refined {row['tabgrasp_refined_s'] * 1e3:.2f} ms, "
            f"DLT {row['tabgrasp_dlt_s'] * 1e3:.2f} ms"
            + (f", cv2 DLT {row['opencv_dlt_s'] * 1e3:.2f} ms" if "opencv_dlt_s" in row else "")
        )
    k = result["kdtree"]
    print(
        f"kd-tree radius: tabgrasp {k['tabgrasp_radius_s'] * 1e3:.2f} ms, scipy "
        f"{k['scipy_radius_s'] * 1e3:.2f} ms (ratio {k['scipy_over_tabgrasp_radius']:.2f}); build "
        f"{k['tabgrasp_build_s'] * 1e3:.2f} vs {k['scipy_build_s'] * 1e3:.2f} ms"
    )


if __name__ == "__main__":
    main()
