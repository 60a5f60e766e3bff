"""benchmarks/bench_cable_segmenter.py: the views it times and what it counts."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import bench_cable_segmenter  # noqa: E402


def test_iou_of_known_masks():
    a = np.zeros((4, 4), bool)
    b = np.zeros((4, 4), bool)
    a[:2] = True  # 8 pixels
    b[1:3] = True  # 8 pixels, 4 shared
    assert bench_cable_segmenter._iou(a, b) == pytest.approx(4 / 12)
    assert bench_cable_segmenter._iou(a & False, b & False) == 1.0  # no cable, none found


@pytest.mark.slow
def test_each_view_is_timed_once_per_repeat():
    from tabgrasp.models import CableSegmenter

    views = bench_cable_segmenter.heldout_views(1)
    assert views[0].rgb.shape[:2] == views[0].cable_mask.shape and views[0].cable_mask.any()
    segmenter = CableSegmenter.load(runtime="eager")
    seconds, masks = bench_cable_segmenter.time_runtime(segmenter, views, repeats=2)
    assert len(seconds) == 2 and all(s > 0 for s in seconds)
    np.testing.assert_array_equal(masks[0], segmenter.predict(views[0].rgb))
