"""Pieces of the perception benchmark against closed-form and brute-force answers."""

from types import SimpleNamespace

import numpy as np
import pytest

from tabgrasp.bench.observers import make_observer
from tabgrasp.bench.perception import mask_iou, reconstruction_metrics, tracing_metrics
from tabgrasp.perception.cables import (
    PerceptionConfig,
    global_view_groups,
    perception_config,
    thin_mask,
    voxel_reduce,
)


def test_voxel_reduce_matches_a_direct_grouping(rng):
    points = rng.uniform(-0.01, 0.01, size=(2000, 3))
    reduced = voxel_reduce(points, 0.004, min_count=3)
    groups: dict = {}
    for point in points:
        groups.setdefault(tuple(np.floor(point / 0.004).astype(int)), []).append(point)
    expected = [np.mean(g, axis=0) for key, g in sorted(groups.items()) if len(g) >= 3]
    np.testing.assert_allclose(reduced, np.array(expected), atol=1e-15)
    assert voxel_reduce(np.zeros((0, 3)), 0.001).shape == (0, 3)


def test_global_groups_confirm_each_pose_from_above_and_below():
    heights = (-0.06, -0.03, 0.0, 0.03, 0.06)
    groups = global_view_groups(heights, 3)
    assert len(groups) == 15
    for index, group in enumerate(groups):
        poses = [view // 2 for view in group[::2]]
        assert group[0] == 2 * index and len(set(group)) == 6
        assert len({pose // 5 for pose in poses}) == 1  # one column
        offsets = [heights[pose % 5] - heights[index % 5] for pose in poses[1:]]
        assert all(0 < abs(o) <= 0.06 + 1e-12 for o in offsets)
        if 0 < index % 5 < 4:  # inner rows see the pose from both sides
            assert min(offsets) < 0 < max(offsets)
    with pytest.raises(ValueError):
        global_view_groups((0.0, 0.2, 0.4), 1)


def test_metrics_of_a_shifted_line_are_closed_form():
    line = np.column_stack([np.linspace(0, 0.1, 201), np.zeros(201), np.zeros(201)])
    near = line[:, 0] < 0.05
    one_mm = reconstruction_metrics(line + [0, 0.001, 0], [line], near)
    assert one_mm["chamfer_mm"] == pytest.approx(1.0)
    assert one_mm["completeness"] == 1.0 and one_mm["completeness_near"] == 1.0
    far = reconstruction_metrics(line[:100] + [0, 0.003, 0], [line], near)
    assert far["completeness"] == 0.0


def test_purity_counts_points_of_the_majority_cable():
    a = np.column_stack([np.linspace(0, 0.1, 101), np.zeros(101), np.zeros(101)])
    b = a + [0, 0, 0.02]
    mixed = np.vstack([a[:75], b[:25]])  # a traced cable that jumped onto b
    tracing = SimpleNamespace(
        cables=[SimpleNamespace(points=mixed), SimpleNamespace(points=b)],
        obstacles=np.zeros((4, 3)),
    )
    metrics = tracing_metrics(tracing, [a, b])
    assert metrics["purity"] == pytest.approx((75 + 101) / 201)
    assert metrics["traced"] == 2 and metrics["count_error"] == 0


def test_mask_iou_and_configuration_checks():
    a = np.zeros((4, 4), bool)
    a[:2] = True
    b = np.zeros((4, 4), bool)
    b[1:3] = True
    assert mask_iou(a, b) == pytest.approx(4 / 12)
    with pytest.raises(ValueError):
        PerceptionConfig(scan="nowhere")
    with pytest.raises(ValueError):
        PerceptionConfig(masks="guessed")
    with pytest.raises(ValueError):
        make_observer("local-guessed")


def test_a_perception_mode_is_checked_without_loading_a_network(monkeypatch):
    """Bug fixed: ``run_planning`` checked the mode by building its observer, so the parent
    loaded the learned cable segmenter (and torch) only to throw it away."""
    from tabgrasp.bench import planning

    def no_loading(*args, **kwargs):
        raise AssertionError("the check built an observer")

    config = perception_config("global-learned")
    assert (config.scan, config.masks) == ("global", "learned")
    assert perception_config("local").masks == "truth"
    assert perception_config(None) is None and perception_config("truth") is None
    for bad in ("local-guessed", "nowhere", "global-", 3):
        with pytest.raises(ValueError):
            perception_config(bad)
    monkeypatch.setattr(planning, "make_observer", no_loading)
    # the goals check comes after the perception check: reaching it proves nothing loaded
    with pytest.raises(ValueError, match="goals must be one of"):
        planning.run_planning(1, 0, ["tabgrasp"], perception="local-learned", goals="guessed")


def test_thin_mask_keeps_every_second_pixel_of_the_mask(rng):
    mask = rng.random((7, 9)) > 0.3
    thinned = thin_mask(mask, 2)
    rows, cols = np.nonzero(thinned)
    assert (rows % 2 == 0).all() and (cols % 2 == 0).all()
    np.testing.assert_array_equal(thinned[::2, ::2], mask[::2, ::2])
    assert thin_mask(mask, 1) is mask
