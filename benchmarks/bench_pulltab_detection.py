"""Wall time of one pull tab detection (segment, key points, refine, triangulate), quiet.

``tabgrasp bench pulltabs`` times every detection too, but between renders and beside whatever
else runs; this renders a few tabs first, then times only
:func:`tabgrasp.perception.detect_pulltab` on them, repeated, with one torch thread (the
fastest setting, see its docstring), for the four combinations of refinement and mirror
averaging, with the shipped key point ensemble (its quick first pass) and, side by side in the
same run, its first network alone on both passes as shipped before
(``keypoints=first,quick_first_pass=False``), the ensemble with only the first network
mirror-averaged, as shipped until 2026-12-20 (``mirrored=[True,False]``), the triangulation
without the spread weights (``spread_weighted=False``) and the shipped models on TorchScript
instead of ONNX Runtime (``runtime=torchscript``, :mod:`tabgrasp.models.inference`). Median and
p95 in ms, as JSON, with the runtime each model ran on; also each network's time per call on
either runtime (``per_call_ms``: random batches of 2 and 4 ROIs). The variants are
interleaved, each tab detected by all of them in turn, so their ratios hold while the
machine's speed drifts (since 2026-12-20; before, each variant was timed in its own block).

    .venv/bin/python benchmarks/bench_pulltab_detection.py --scenes 3 --repeats 4 \
        --extra-height 0.05 --out results/pulltab-detection-timing.json

With ``--extra-height`` the same tabs are also timed seen from a second rig pose, as
``tabgrasp bench pulltabs`` looks: each pose's pair detected on its own, then merged
(:func:`tabgrasp.perception.merge_detections`).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from tabgrasp._environment import describe_environment
from tabgrasp.perception.pulltab import (
    DetectionConfig,
    detect_pulltab,
    load_pulltab_models,
    merge_detections,
)

_TABS_PER_SCENE = 4
_WARMUP = 3  # the first calls trace and freeze the networks


def render_tabs(n_scenes: int, seed: int, extra_heights: tuple[float, ...] = ()) -> list[tuple]:
    """(images, cameras, hinge) of the first tabs of benchmark scenes, as the bench looks
    (with ``extra_heights``: from those rig poses too, 2 more views each)."""
    from tabgrasp.bench.pulltabs import PullTabBenchConfig, benchmark_views

    config = PullTabBenchConfig(extra_heights=extra_heights)
    return [
        (np.stack([v.rgb for v in views]), [v.camera for v in views], hinge)
        for index in range(n_scenes)
        for _, _, hinge, views in benchmark_views(index, seed, config, _TABS_PER_SCENE)
    ]


def detect_pose_by_pose(images, cameras, hinge, segmenter, keypoints, config=None):
    """What a look from several poses does: each pose's pair alone, then the merge."""
    looks = [
        detect_pulltab(images[i : i + 2], cameras[i : i + 2], hinge, segmenter, keypoints, config)
        for i in range(0, len(cameras), 2)
    ]
    pairs = [cameras[i : i + 2] for i in range(0, len(cameras), 2)]
    return merge_detections(looks, pairs, config)[0]


def time_detections(shots: list[tuple], repeats: int, variants: dict | None = None) -> dict:
    """Times of :func:`detect_pose_by_pose` per variant and combination of refinement and
    mirror averaging.

    ``variants`` maps a name prefix to the settings that differ from the shipped detection
    (``keypoints``, ``segmenter``: models; ``quick_first_pass``, ``spread_weighted``); the
    default is the shipped detection alone (prefix ``""``). Each shot is detected by every
    variant in turn, so the machine's drift (more than 2 ms from one block of calls to the
    next on a shared 2-core machine) falls on all of them alike and their ratios hold.
    """
    import torch

    torch.set_num_threads(1)
    shipped_segmenter, shipped = load_pulltab_models()
    runs = []
    for prefix, settings in (variants or {"": {}}).items():
        keypoints = settings.get("keypoints") or shipped
        segmenter = settings.get("segmenter") or shipped_segmenter
        options = {k: settings.get(k, True) for k in ("quick_first_pass", "spread_weighted")}
        runs.append((prefix, segmenter, keypoints, options))
        for shot in shots[:_WARMUP]:
            detect_pose_by_pose(*shot, segmenter, keypoints)
    flips_before = {id(run[2]): (run[2], run[2].flip_average) for run in runs}
    results = {}
    try:
        for refine in (True, False):
            for flip in (True, False):
                seconds = {run[0]: [] for run in runs}
                for _ in range(repeats):
                    for shot in shots:
                        for prefix, segmenter, keypoints, options in runs:
                            keypoints.flip_average = flip
                            config = DetectionConfig(refine=refine, **options)
                            started = time.perf_counter()
                            detect_pose_by_pose(*shot, segmenter, keypoints, config)
                            seconds[prefix].append(time.perf_counter() - started)
                for prefix, times in seconds.items():
                    milliseconds = 1e3 * np.array(times)
                    results[f"{prefix}refine={refine},flip_average={flip}"] = {
                        "n": len(times),
                        "median_ms": float(np.median(milliseconds)),
                        "p95_ms": float(np.percentile(milliseconds, 95)),
                    }
    finally:
        for keypoints, flip_before in flips_before.values():
            keypoints.flip_average = flip_before  # the models are shared (cached)
    return results


def time_network_calls(networks: dict, runtimes=("onnxruntime", "torchscript"), repeats=30):
    """Median ms of one forward call per network and runtime, on random ROI batches of 2
    and 4 (the mirror-averaged batch), one torch thread; ``networks``: name -> module."""
    import torch

    from tabgrasp.models.inference import CompiledForward
    from tabgrasp.models.roi import ROI_SIZE

    torch.set_num_threads(1)
    results = {}
    for name, network in networks.items():
        for runtime in runtimes:
            forward = CompiledForward(network, runtime)
            forward.prepare(ROI_SIZE)
            (shape,) = forward.compiled_shapes  # (C, ROI_SIZE, ROI_SIZE)
            for batch in (2, 4):
                x = torch.rand(batch, *shape)
                seconds = []
                with torch.inference_mode():
                    for _ in range(_WARMUP):
                        forward(x)
                    for _ in range(repeats):
                        started = time.perf_counter()
                        forward(x)
                        seconds.append(time.perf_counter() - started)
                key = f"{name},runtime={forward.runtime_used},batch={batch}"
                results[key] = float(1e3 * np.median(seconds))
    return results


def _runtimes(segmenter, keypoints) -> dict:
    """The runtime that served each model's calls."""
    return {
        "segmenter": segmenter.runtime_used,
        "keypoints": [m.runtime_used for m in keypoints.members],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=4)
    parser.add_argument(
        "--extra-height",
        type=float,
        action="append",
        help="also time detections with a second rig pose at this height (m); repeatable",
    )
    parser.add_argument("--out", type=Path, default=Path("results/pulltab-detection-timing.json"))
    args = parser.parse_args()
    if not 1 <= args.scenes <= 100 or not 1 <= args.repeats <= 100:
        raise SystemExit("--scenes and --repeats must be in [1, 100]")
    import torch

    from tabgrasp.models import KeypointEnsemble, PullTabSegmenter

    torch.set_num_threads(1)  # before the first call: ONNX Runtime takes torch's thread count
    # before the first render (tabgrasp._runtime, rule 2)
    first_alone = load_pulltab_models()[1].members[0]
    # the ensemble as shipped before 2026-12-20: the second network not mirror-averaged
    three_evaluations = KeypointEnsemble.load(mirrored=[True, False])
    # the shipped models on TorchScript, the runtime before 2026-12-18's ninth session
    torchscript = (
        PullTabSegmenter.load(runtime="torchscript"),
        KeypointEnsemble.load(runtime="torchscript"),
    )
    shots = render_tabs(args.scenes, args.seed)
    segmenter, keypoints = torchscript
    variants = {
        "": {},
        # the first network alone on both passes, as shipped before the ensemble (2026-12-13)
        "keypoints=first,quick_first_pass=False,": {
            "keypoints": first_alone,
            "quick_first_pass": False,
        },
        "mirrored=[True,False],": {"keypoints": three_evaluations},
        # the robust merge's plain least squares, as before 2026-12-18's seventh session
        "spread_weighted=False,": {"spread_weighted": False},
        "runtime=torchscript,": {"keypoints": keypoints, "segmenter": segmenter},
    }
    results = time_detections(shots, args.repeats, variants)
    if args.extra_height:
        extra = tuple(args.extra_height)
        shots = render_tabs(args.scenes, args.seed, extra)
        prefix = f"extra_heights={list(extra)},"
        results.update(time_detections(shots, args.repeats, {prefix: {}}))
    shipped = load_pulltab_models()
    networks = {"segmenter": shipped[0].network}
    networks.update({f"keypoints_{i}": m.network for i, m in enumerate(shipped[1].members)})
    per_call = time_network_calls(networks)
    for name, milliseconds in per_call.items():
        print(f"one call, {name}: {milliseconds:.2f} ms")
    for name, row in results.items():
        print(f"{name}: median {row['median_ms']:.1f} ms, p95 {row['p95_ms']:.1f} ms")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "scenes": args.scenes,
        "seed": args.seed,
        "torch_threads": 1,
        "environment": describe_environment(1),  # the CPU decides these times
        "runtimes": {
            "shipped": _runtimes(*shipped),
            "mirrored=[True,False]": _runtimes(shipped[0], three_evaluations),
            "runtime=torchscript": _runtimes(*torchscript),
        },
        "results": results,
        "per_call_ms": per_call,
    }
    args.out.write_text(json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    main()
