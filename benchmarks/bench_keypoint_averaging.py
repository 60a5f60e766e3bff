"""Held-out 2D key point errors of the shipped networks alone, mirrored and averaged together.

For each held-out pull tab data set, every sample's key points from the two shipped key point
networks (``tabgrasp.models.SHIPPED_KEYPOINT_ENSEMBLE``), each on its own and with the mirror image,
on two kinds of masks: the true ones, and the shipped segmenter's answers to the first prompt (what
detection feeds the first pass). From those four answers per sample the averages detection could
use: one network mirror-averaged (shipped first), the ensemble shipped next (the first network and
its mirror image, the second once: three evaluations), both mirror-averaged (four: shipped since
2026-12-20), both without the mirror (two). Median and p95 (crop px) for all samples, per key point,
and split by where the port lies (the three ports at either edge of the switch against the others).
JSON.

    .venv/bin/python benchmarks/bench_keypoint_averaging.py results/pulltabs/val_s1_v2 \
        --limit 1000 --out results/pulltab-heldout-averaging.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def predict(detector, data, masks: np.ndarray, chunk: int = 64) -> np.ndarray:
    """(N, 5, 2) key points of ``detector`` (as its ``flip_average`` says)."""
    return np.concatenate(
        [
            detector.predict(
                data.image[a : a + chunk],
                masks[a : a + chunk],
                data.prompt_box[a : a + chunk],
            )[0]
            for a in range(0, len(masks), chunk)
        ]
    )


def averages(plain: list[np.ndarray], mirrored: list[np.ndarray]) -> dict[str, np.ndarray]:
    """The averaging strategies from each network's plain and mirror-averaged answers."""
    mirror_only = [2.0 * m - p for p, m in zip(plain, mirrored)]  # mirrored = (plain + mirror)/2
    return {
        "first network": plain[0],
        "first network mirror-averaged (shipped first)": mirrored[0],
        "second network mirror-averaged": mirrored[1],
        "both networks, no mirror (2 evaluations)": 0.5 * (plain[0] + plain[1]),
        "ensemble: first + its mirror + second (3, shipped before)": (
            plain[0] + mirror_only[0] + plain[1]
        )
        / 3.0,
        "both mirror-averaged (4 evaluations, shipped)": 0.5 * (mirrored[0] + mirrored[1]),
    }


def summarise(keypoints: np.ndarray, truth: np.ndarray, edge: np.ndarray) -> dict:
    errors = np.linalg.norm(keypoints - truth, axis=-1)  # (N, 5)

    def row(chosen: np.ndarray) -> dict:
        e = errors[chosen]
        if len(e) == 0:  # e.g. no sample at an edge port among the first few
            return {"samples": 0}
        return {
            "samples": int(chosen.sum()),
            "median_px": float(np.median(e)),
            "p95_px": float(np.percentile(e, 95)),
            "per_keypoint_median_px": np.round(np.median(e, axis=0), 4).tolist(),
            "per_keypoint_p95_px": np.round(np.percentile(e, 95, axis=0), 3).tolist(),
        }

    return {"all": row(np.ones(len(errors), bool)), "edge_ports": row(edge), "middle": row(~edge)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path, nargs="+", help="held-out pull tab data set dirs")
    parser.add_argument("--limit", type=int, help="first samples of each data set only")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument(
        "--networks",
        type=Path,
        nargs=2,
        help="two key point weights files, first and second (default: the shipped pair)",
    )
    parser.add_argument("--out", type=Path, default=Path("results/pulltab-heldout-averaging.json"))
    args = parser.parse_args()
    if args.limit is not None and not 1 <= args.limit <= 100_000:
        raise SystemExit("--limit must be in [1, 100000]")
    import torch

    from tabgrasp.data import is_edge_port
    from tabgrasp.models import SHIPPED_KEYPOINT_ENSEMBLE, KeypointDetector, PullTabSegmenter
    from tabgrasp.models.pulltab_train import PullTabArrays, first_prompt_masks

    torch.set_num_threads(args.threads)
    segmenter = PullTabSegmenter.load()
    paths = SHIPPED_KEYPOINT_ENSEMBLE if args.networks is None else args.networks
    networks = [(KeypointDetector.load(p, False), KeypointDetector.load(p, True)) for p in paths]
    record = {"networks": [str(p) for p in paths], "data": {}}
    for root in args.data:
        data = PullTabArrays.load(root, args.limit)
        port = data.port.astype(int)
        edge = is_edge_port(port)
        results = {}
        for mask_name, masks in (
            ("true masks", data.mask),
            ("segmenter masks, first prompt", first_prompt_masks(segmenter, data)),
        ):
            plain = [predict(p, data, masks) for p, _ in networks]
            mirrored = [predict(m, data, masks) for _, m in networks]
            results[mask_name] = {
                name: summarise(keypoints, data.keypoints, edge)
                for name, keypoints in averages(plain, mirrored).items()
            }
            for name, summary in results[mask_name].items():
                s = summary["all"]
                print(f"{root} {mask_name}, {name}: {s['median_px']:.3f} / {s['p95_px']:.2f} px")
        record["data"][str(root)] = {"samples": len(port), "edge_share": float(edge.mean())}
        record["data"][str(root)]["results"] = results
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    main()
