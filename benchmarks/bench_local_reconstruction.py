"""Time the local cable reconstruction (6 views, the benchmark's settings) on rendered scenes.

    .venv/bin/python benchmarks/bench_local_reconstruction.py --scenes 10 --repeat 3

Prints the median over scenes of the best of ``repeat`` runs of the ray casting alone and of
the whole reconstruction (casting plus voxel reductions), ground-truth masks. Rendering is
done once per scene, before the clock starts.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from tabgrasp.bench.perception import (
    PerceptionConfig,
    local_workspace,
    reconstruct_scan,
    render_scan,
)
from tabgrasp.bench.planning import scene_seed
from tabgrasp.sim import make_scene


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=10)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    config = PerceptionConfig()
    casting, whole = [], []
    for index in range(args.scenes):
        scene = make_scene(scene_seed(args.seed + 1000, index))
        views = render_scan(scene, config)
        masks = [view.cable_mask for view in views]
        workspace = local_workspace(scene.keypoints[scene.target_cable][4])
        runs = []
        for _ in range(args.repeat):
            started = time.perf_counter()
            _, cast = reconstruct_scan(views, masks, config, workspace)
            runs.append((cast, time.perf_counter() - started))
        casting.append(min(r[0] for r in runs))
        whole.append(min(r[1] for r in runs))
    result = {
        "scenes": args.scenes,
        "median_ray_casting_ms": 1e3 * float(np.median(casting)),
        "median_reconstruction_ms": 1e3 * float(np.median(whole)),
        "load_average_1min": os.getloadavg()[0],
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
