"""benchmarks/bench_pulltab_detection.py: the tabs it times are seen as the bench sees them,
and every variant times every tab."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import bench_pulltab_detection  # noqa: E402
from tabgrasp.perception import load_pulltab_models  # noqa: E402


def test_every_variant_times_every_shot_and_the_models_keep_their_setting():
    segmenter, shipped = load_pulltab_models()  # before this test's render (see there)
    first = shipped.members[0]
    first.flip_average = False  # a setting of its own, which the timing must give back
    try:
        shots = bench_pulltab_detection.render_tabs(1, 0)[:2]
        variants = {"": {}, "first,": {"keypoints": first, "quick_first_pass": False}}
        results = bench_pulltab_detection.time_detections(shots, 2, variants)
        assert first.flip_average is False and shipped.flip_average is True
    finally:
        first.flip_average = True
    expected = {
        f"{prefix}refine={refine},flip_average={flip}"
        for prefix in variants
        for refine in (True, False)
        for flip in (True, False)
    }
    assert set(results) == expected
    for row in results.values():
        assert row["n"] == 2 * len(shots) and 0 < row["median_ms"] <= row["p95_ms"]


def test_sideways_shots_hold_one_pair_per_sideways_pose():
    plain = bench_pulltab_detection.render_tabs(1, 0)
    sideways = bench_pulltab_detection.render_tabs(1, 0, sideways=(-0.01, 0.01))
    assert len(plain) == len(sideways) >= 1
    for (images, cameras, hinge), (side_images, side_cameras, side_hinge) in zip(plain, sideways):
        assert images.shape[0] == len(cameras) == 2
        assert side_images.shape[0] == len(side_cameras) == 4
        np.testing.assert_allclose(hinge, side_hinge)
        # each sideways pair is the plain pair moved along x by its offset
        for pair, offset in ((side_cameras[:2], -0.01), (side_cameras[2:], 0.01)):
            for camera, plain_camera in zip(pair, cameras):
                np.testing.assert_allclose(
                    camera.center - plain_camera.center, [offset, 0.0, 0.0], atol=1e-9
                )
