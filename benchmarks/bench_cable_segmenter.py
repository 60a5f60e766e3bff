"""Time and agreement of the shipped cable segmenter on each inference runtime, side by side.

Renders the left view of held-out scenes from the benchmark's gantry pose (as the tests'
held-out view), then segments every view with the shipped weights on ONNX Runtime,
TorchScript and eager PyTorch (:mod:`tabgrasp.models.inference`), one torch thread,
``--repeats`` times each. Per runtime: median and p95 ms per image, the IoU against the
simulator's cable mask, and the share of pixels whose mask differs from eager mode's. JSON.

    .venv/bin/python benchmarks/bench_cable_segmenter.py --scenes 4 --repeats 5 \
        --out results/cable-segmenter-runtimes.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from tabgrasp._environment import describe_environment

RUNTIMES = ("onnxruntime", "torchscript", "eager")
_FIRST_HELDOUT_INDEX = 500  # beyond the 10 held-out scenes the shipped record reports


def heldout_views(n_scenes: int) -> list:
    """The left view of held-out scenes 500, 501, ... seen from the benchmark pose."""
    from tabgrasp.datasets.cables import heldout_scene_seed
    from tabgrasp.sim import gantry_pose, make_scene, random_appearance

    views = []
    for index in range(_FIRST_HELDOUT_INDEX, _FIRST_HELDOUT_INDEX + n_scenes):
        scene = make_scene(heldout_scene_seed(index))
        k5 = scene.keypoints[scene.target_cable][4]
        appearance = random_appearance(index, scene.n_cables)
        pose = gantry_pose(k5, distance=0.2, offset=(0.0, 0.05))
        views.append(scene.render(pose, appearance=appearance)[0])
    return views


def time_runtime(segmenter, views: list, repeats: int) -> tuple[list[float], list[np.ndarray]]:
    """Seconds per image over ``repeats`` passes (after one untimed pass that compiles),
    and the masks."""
    masks = [segmenter.predict(view.rgb) for view in views]
    seconds = []
    for _ in range(repeats):
        for view in views:
            started = time.perf_counter()
            segmenter.predict(view.rgb)
            seconds.append(time.perf_counter() - started)
    return seconds, masks


def _iou(mask: np.ndarray, truth: np.ndarray) -> float:
    union = np.logical_or(mask, truth).sum()
    return float(np.logical_and(mask, truth).sum() / union) if union else 1.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path("results/cable-segmenter-runtimes.json"))
    args = parser.parse_args()
    if not 1 <= args.scenes <= 50 or not 1 <= args.repeats <= 50:
        raise SystemExit("--scenes and --repeats must be in [1, 50]")
    import torch

    from tabgrasp.models import CableSegmenter

    torch.set_num_threads(1)  # before the first call: ONNX Runtime takes torch's thread count
    segmenters = {runtime: CableSegmenter.load(runtime=runtime) for runtime in RUNTIMES}
    views = heldout_views(args.scenes)  # after the models load (tabgrasp._runtime, rule 2)
    results, eager_masks = {}, None
    for runtime in reversed(RUNTIMES):  # eager first: the others are compared with it
        seconds, masks = time_runtime(segmenters[runtime], views, args.repeats)
        eager_masks = masks if eager_masks is None else eager_masks
        milliseconds = 1e3 * np.array(seconds)
        results[runtime] = {
            "runtime_used": segmenters[runtime].runtime_used,
            "timed_calls": len(seconds),
            "median_ms": float(np.median(milliseconds)),
            "p95_ms": float(np.percentile(milliseconds, 95)),
            "iou_vs_simulator": [_iou(m, v.cable_mask) for m, v in zip(masks, views)],
            "pixels_unlike_eager": float(
                np.mean([np.mean(m != e) for m, e in zip(masks, eager_masks)])
            ),
        }
        row = results[runtime]
        print(
            f"{runtime} ({row['runtime_used']}): median {row['median_ms']:.1f} ms, "
            f"p95 {row['p95_ms']:.1f} ms, mean IoU {np.mean(row['iou_vs_simulator']):.4f}, "
            f"pixels unlike eager {row['pixels_unlike_eager']:.2e}"
        )
    record = {
        "scenes": args.scenes,
        "repeats": args.repeats,
        "image_shape": list(views[0].rgb.shape),
        "environment": describe_environment(1),
        "results": results,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    main()
