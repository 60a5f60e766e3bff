"""The start pose rule (:func:`tabgrasp.start_pose.choose_start`).

Truths: closed-form cases on hand-placed cables (the frontmost 0.5 mm grid step in front of a
cable crossing the lane), and the scene's own start, which the same rule chose from its true
cables.
"""

from __future__ import annotations

import numpy as np
import pytest

from tabgrasp.sim import make_scene
from tabgrasp.start_pose import SEARCH_STEP, StartRule, choose_start

RULE = StartRule(
    gripper_size=(0.010, 0.030, 0.006),
    cable_radius=0.001,
    start_height=0.015,
    start_clearance_x=0.003,
)
PP = np.array([0.01, -0.02, 0.03])
CROP_SIZE = np.array([0.08, 0.04, 0.04])
CROP_CENTER = PP + np.array([0.0, -0.015, 0.01])


def _cable_across_lane(y: float, z: float) -> np.ndarray:
    """A straight cable along x through the lane at (y, z), 0.5 mm samples."""
    x = np.arange(PP[0] - 0.03, PP[0] + 0.03, 0.0005)
    return np.column_stack([x, np.full_like(x, y), np.full_like(x, z)])


def test_with_no_cable_the_start_is_straight_above_pp():
    p0, free = choose_start(PP, CROP_CENTER, CROP_SIZE, [], RULE)
    assert free
    np.testing.assert_allclose(p0, PP + [0.0, 0.0, RULE.start_height])


def test_the_start_is_the_frontmost_grid_step_in_front_of_a_cable_in_the_lane():
    cable_y = PP[1] - 0.0063
    line = _cable_across_lane(cable_y, PP[2])  # in the lane: at p_p's height
    p0, free = choose_start(PP, CROP_CENTER, CROP_SIZE, [line], RULE)
    assert free
    # Largest y = pp.y - k * step with y + r < cable_y (the lane rule); the box, 15 mm up,
    # clears the cable, so nothing else decides.
    k = int(np.floor((PP[1] - (cable_y - RULE.cable_radius)) / SEARCH_STEP)) + 1
    assert PP[1] - k * SEARCH_STEP + RULE.cable_radius < cable_y
    np.testing.assert_allclose(p0, [PP[0], PP[1] - k * SEARCH_STEP, PP[2] + RULE.start_height])


def test_loose_points_count_like_a_traced_cable():
    line = _cable_across_lane(PP[1] - 0.0063, PP[2])
    as_line, _ = choose_start(PP, CROP_CENTER, CROP_SIZE, [line], RULE)
    as_points, _ = choose_start(PP, CROP_CENTER, CROP_SIZE, [], RULE, points=line)
    np.testing.assert_array_equal(as_line, as_points)


def test_a_cable_along_the_lane_just_above_the_box_raises_the_start():
    # Along y over the whole crop depth, at x = pp.x, half a radius above the box's top at
    # the first height: every start there overlaps it (inflated by r), at the second height
    # too; at the third the box clears it, but it then lies in the lane and reaches p_p, so
    # only the pass without the lane rule finds a start: straight above p_p, 8 mm higher.
    z0 = PP[2] + RULE.start_height
    z = z0 + 0.5 * RULE.gripper_size[2] + 0.5 * RULE.cable_radius
    y = np.arange(CROP_CENTER[1] - 0.5 * CROP_SIZE[1], PP[1] + 1e-9, 0.0005)
    line = np.column_stack([np.full_like(y, PP[0]), y, np.full_like(y, z)])
    p0, free = choose_start(PP, CROP_CENTER, CROP_SIZE, [line], RULE)
    assert free
    np.testing.assert_allclose(p0, [PP[0], PP[1], z0 + 2 * 0.004], atol=1e-12)


def test_the_scene_start_is_the_rule_on_its_true_cables():
    scene = make_scene(5)
    # The start the scene's own search chose before the rule moved here (kept bit for bit).
    np.testing.assert_array_equal(
        scene.p0, [0.07350000000000001, -0.049975358801949706, 0.012936882840383402]
    )
    p0, free = choose_start(
        scene.pp,
        scene.crop_center,
        scene.crop_size,
        scene.cable_points(),
        StartRule.from_config(scene.config),
    )
    np.testing.assert_array_equal(p0, scene.p0)
    assert free == scene.p0_is_free


@pytest.mark.parametrize("pp", [[np.nan, 0.0, 0.0], [0.0, 0.0]])
def test_bad_input_is_refused(pp):
    with pytest.raises(ValueError, match="p_p"):
        choose_start(pp, CROP_CENTER, CROP_SIZE, [], RULE)
    with pytest.raises(ValueError, match="finite"):
        choose_start(PP, CROP_CENTER, CROP_SIZE, [np.array([[0.0, np.inf, 0.0]])], RULE)
