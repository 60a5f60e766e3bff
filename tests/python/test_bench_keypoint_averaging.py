"""benchmarks/bench_keypoint_averaging.py: the averages and summaries on known arrays."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import bench_keypoint_averaging as averaging  # noqa: E402


def test_each_average_counts_each_evaluation_once():
    rng = np.random.default_rng(0)
    plain = [rng.normal(size=(4, 5, 2)) for _ in range(2)]
    mirror = [rng.normal(size=(4, 5, 2)) for _ in range(2)]
    mirrored = [0.5 * (p + m) for p, m in zip(plain, mirror)]
    result = averaging.averages(plain, mirrored)
    before = result["ensemble: first + its mirror + second (3, shipped before)"]
    np.testing.assert_allclose(before, (plain[0] + mirror[0] + plain[1]) / 3.0, atol=1e-12)
    both = result["both mirror-averaged (4 evaluations, shipped)"]
    np.testing.assert_allclose(both, (plain[0] + mirror[0] + plain[1] + mirror[1]) / 4.0)


def test_summaries_split_by_edge_ports():
    truth = np.zeros((4, 5, 2))
    keypoints = truth.copy()
    keypoints[:2, :, 0] = 3.0  # 3 px off on the two edge samples, exact elsewhere
    edge = np.array([True, True, False, False])
    summary = averaging.summarise(keypoints, truth, edge)
    assert summary["edge_ports"]["median_px"] == 3.0 and summary["middle"]["median_px"] == 0.0
    assert summary["all"]["samples"] == 4 and summary["all"]["median_px"] == 1.5
    # a group with no sample is reported empty, not a crash (a found bug: a short --limit)
    none_at_edges = averaging.summarise(keypoints, truth, np.zeros(4, bool))
    assert none_at_edges["edge_ports"] == {"samples": 0}
