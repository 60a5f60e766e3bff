"""benchmarks/bench_pulltab_detection.py: the tabs it times are seen as the bench sees them."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import bench_pulltab_detection  # noqa: E402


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
