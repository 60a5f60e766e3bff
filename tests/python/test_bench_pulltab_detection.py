"""benchmarks/bench_pulltab_detection.py: the tabs it times are seen as the bench sees them,
and every variant times every tab."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import bench_pulltab_detection  # noqa: E402
from tabgrasp.perception import load_pulltab_models  # noqa: E402


@pytest.mark.slow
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


@pytest.mark.slow
def test_extra_height_shots_hold_one_pair_per_rig_pose():
    plain = bench_pulltab_detection.render_tabs(1, 0)
    higher = bench_pulltab_detection.render_tabs(1, 0, extra_heights=(0.05,))
    assert len(plain) == len(higher) >= 1
    for (images, cameras, hinge), (both_images, both_cameras, both_hinge) in zip(plain, higher):
        assert images.shape[0] == len(cameras) == 2
        assert both_images.shape[0] == len(both_cameras) == 4
        np.testing.assert_allclose(hinge, both_hinge)
        np.testing.assert_array_equal(both_images[:2], images)  # the first pose's pair first
        # the second pair is the first moved up from 3 to 5 cm above the nominal tip
        for camera, plain_camera in zip(both_cameras[2:], cameras):
            np.testing.assert_allclose(
                camera.center - plain_camera.center, [0.0, 0.0, 0.02], atol=1e-9
            )
