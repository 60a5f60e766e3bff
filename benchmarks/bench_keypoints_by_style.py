"""Held-out 2D key point errors of a key point model, split by tab style and by cause.

Runs the shipped detector (or ``--weights``) on every sample of one or more pull tab data
sets with their true masks (mirror averaging as shipped) and writes, per data set: the median
and p95 error (crop px) of k1..k5 for all, loop and solid tabs; and for the loops' k3, k4 the
error along the tab (hinge midpoint to k5, in the image) and across it, and k3's error when
it is visible or hidden and on black or other tabs. Data sets of an older format version
are read too (their labels are what is being compared), shard by shard.

    .venv/bin/python benchmarks/bench_keypoints_by_style.py results/pulltabs/val_s1 \
        results/pulltabs/val_s1_v2 --out results/pulltab-heldout-by-style.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

_FIELDS = ("image", "mask", "keypoints", "prompt_box", "params", "visible")
_BLACK_BELOW = 0.25  # brightest rgb parameter of a black tab (palette black times gain)


def load_samples(root: Path) -> dict[str, np.ndarray]:
    """Every shard's arrays of ``_FIELDS`` (any format version)."""
    manifest_path = Path(root) / "manifest.json"
    if not manifest_path.is_file():
        raise ValueError(f"{manifest_path} does not exist: not a pull tab data set")
    manifest = json.loads(manifest_path.read_text())
    parts: dict[str, list[np.ndarray]] = {name: [] for name in _FIELDS}
    for shard in manifest["shards"]:
        with np.load(Path(root) / shard["file"]) as arrays:
            for name in _FIELDS:
                parts[name].append(arrays[name])
    return {name: np.concatenate(chunks) for name, chunks in parts.items()}


def predict(detector, data: dict, chunk: int = 64) -> np.ndarray:
    """(N, 5, 2) key points of every sample, true masks."""
    return np.concatenate(
        [
            detector.predict(
                data["image"][a : a + chunk],
                data["mask"][a : a + chunk],
                data["prompt_box"][a : a + chunk],
            )[0]
            for a in range(0, len(data["image"]), chunk)
        ]
    )


def _stats(errors: np.ndarray) -> dict:
    return {
        "n": int(len(errors)),
        "median": np.median(errors, axis=0).round(3).tolist(),
        "p95": np.percentile(errors, 95, axis=0).round(3).tolist(),
    }


def summarise(data: dict, predicted: np.ndarray) -> dict:
    offsets = predicted - data["keypoints"]
    errors = np.linalg.norm(offsets, axis=-1)
    loop = data["params"][:, 0] == 0
    black = data["params"][:, 9:12].max(axis=1) < _BLACK_BELOW
    axis = data["keypoints"][:, 4] - 0.5 * (data["keypoints"][:, 0] + data["keypoints"][:, 1])
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    across = np.stack([-axis[:, 1], axis[:, 0]], axis=1)
    corners = {}
    for k, name in ((2, "k3"), (3, "k4")):
        along = np.abs((offsets[:, k] * axis).sum(axis=1))[loop]
        sideways = np.abs((offsets[:, k] * across).sum(axis=1))[loop]
        corners[name] = {
            "median_abs_along_px": float(np.median(along)),
            "median_abs_across_px": float(np.median(sideways)),
        }
    visible = data["visible"][:, 2]
    k3 = errors[:, 2]
    corners["k3_median_px"] = {
        "visible": float(np.median(k3[loop & visible])),
        "hidden": float(np.median(k3[loop & ~visible])) if (loop & ~visible).any() else None,
        "hidden_samples": int((loop & ~visible).sum()),
        "black": float(np.median(k3[loop & black])) if (loop & black).any() else None,
        "not_black": float(np.median(k3[loop & ~black])),
    }
    return {
        "all": _stats(errors),
        "loop": _stats(errors[loop]),
        "solid": _stats(errors[~loop]),
        "loop_far_corners": corners,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path, nargs="+", help="pull tab data set folders")
    parser.add_argument("--weights", type=Path, help="key point weights (default: shipped)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    import torch

    from tabgrasp.models.keypoints import KeypointDetector

    torch.set_num_threads(args.threads)
    detector = KeypointDetector.load(args.weights)
    result = {"weights": str(args.weights or "shipped"), "data": {}}
    for root in args.data:
        data = load_samples(root)
        result["data"][str(root)] = summarise(data, predict(detector, data))
        print(root, "k1..k5 median px:", result["data"][str(root)]["all"]["median"])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
