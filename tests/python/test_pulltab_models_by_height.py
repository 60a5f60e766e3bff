"""benchmarks/pulltab_models_by_height.py: the height bins, and scores that agree with the
library's own held-out evaluators on a real data set rendered at two height ranges."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import pulltab_models_by_height as by_height  # noqa: E402


def test_height_bins_are_half_open_and_the_last_holds_its_top():
    heights = np.array([-0.02, -0.01, 0.0099, 0.01, 0.05, 0.08, 0.081])
    assert by_height.height_bins(heights, [-1, 1, 5, 8]).tolist() == [-1, 0, 0, 1, 2, 2, -1]
    with pytest.raises(ValueError, match="increasing"):
        by_height.height_bins(heights, [1, 1])


def test_scores_by_height_agree_with_the_library_evaluators(tmp_path):
    from tabgrasp.data import PullTabDataConfig, generate_pulltab_dataset
    from tabgrasp.models.keypoints import KeypointEnsemble
    from tabgrasp.models.pulltab_seg import PullTabSegmenter
    from tabgrasp.models.pulltab_train import (
        PullTabArrays,
        evaluate_keypoints,
        evaluate_segmenter,
    )

    low, high = tmp_path / "low", tmp_path / "high"
    generate_pulltab_dataset(8, 424242, low, PullTabDataConfig(poses_per_scene=2), False)
    config = PullTabDataConfig(poses_per_scene=2, offset_z_range=(0.065, 0.08))
    generate_pulltab_dataset(8, 424243, high, config, False)
    heights = np.concatenate([by_height.camera_heights(low), by_height.camera_heights(high)])
    out = tmp_path / "out"
    argv = [str(low), str(high), "--model", "shipped", "shipped", "shipped", "--out", str(out)]
    assert by_height.main([*argv, "--bins", "-5", "6.5", "8"]) == 0
    result = json.loads((out / "by_height.json").read_text())
    rows = {row["heights"]: row for row in result["models"]["shipped"]}
    # the tabs of a row share their nominal tip height: every camera of the high set is high
    assert np.all(by_height.camera_heights(high) > 0.06)
    assert rows["6.5..8 cm"]["samples"] == int(np.sum(heights >= 0.065))
    assert rows["-5..6.5 cm"]["samples"] + rows["6.5..8 cm"]["samples"] == 16
    segmenter, keypoints = PullTabSegmenter.load(), KeypointEnsemble.load()
    together = [PullTabArrays.load(root) for root in (low, high)]
    iou = [evaluate_segmenter(segmenter, d)["first"]["mean_iou"] for d in together]
    assert rows["all"]["iou_mean"] == pytest.approx(np.mean(iou), abs=1e-6)  # 8 + 8 samples
    first = evaluate_keypoints(keypoints, together[0], segmenter=segmenter)
    low_rows = by_height.summarize(
        by_height.sample_scores(segmenter, keypoints, together[0]),
        np.zeros(8, dtype=int),
        [-5.0, 8.0],
    )
    expected = first["segmenter_masks"]["all"]["median_px"]
    assert low_rows[0]["error_segmenter_masks"]["median_px"] == pytest.approx(expected, abs=1e-4)
    expected = first["all"]["median_px"]  # the true masks
    assert low_rows[0]["error_true_masks"]["median_px"] == pytest.approx(expected, abs=1e-4)
    assert (out / "by_height.png").stat().st_size > 1000
