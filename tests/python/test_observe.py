"""What the planning loop makes of an observation (tabgrasp.planning.loop.observe).

Truths: the simulator's own cables, handed over as traced clouds or as untraced points, and
the simulator's success check after the run.
"""

from __future__ import annotations

import numpy as np
import pytest

from tabgrasp.planning.loop import NothingObserved, observe, run_strategy
from tabgrasp.planning.strategies import strategy
from tabgrasp.sim import make_scene


@pytest.fixture(scope="module")
def scene():
    return make_scene(3)


def test_traced_clouds_give_the_target_nearest_the_tab_tip(scene):
    lines = scene.cable_points()
    target, obstacles, index = observe(
        scene, strategy("paper"), lambda s: (lines, np.zeros((0, 3)))
    )
    assert index == scene.target_cable
    np.testing.assert_array_equal(target, lines[scene.target_cable])
    others = [line for i, line in enumerate(lines) if i != scene.target_cable]
    np.testing.assert_array_equal(obstacles, np.vstack(others))


def test_untraced_points_alone_are_all_obstacles_and_no_target(scene):
    points = np.vstack(scene.cable_points())
    target, obstacles, index = observe(scene, strategy("tabgrasp"), lambda s: ([], points))
    assert index is None and target.shape == (0, 3)
    np.testing.assert_array_equal(obstacles, points)
    with pytest.raises(NothingObserved):
        observe(scene, strategy("tabgrasp"), lambda s: ([], np.zeros((0, 3))))


def test_a_run_on_untraced_points_plans_and_is_judged_by_the_simulator(scene):
    # Nothing traced, so nothing is the target: the planner keeps every cable point out of
    # the gripper's way (the target's own included), and the simulator judges the result
    # (measured on this scene, and on scenes 5 and 8: found, success).
    points = np.vstack(scene.cable_points())
    record = run_strategy(scene, strategy("tabgrasp"), observer=lambda s: ([], points))
    assert (record["plan_status"], record["reason"], record["success"]) == (
        "found",
        "success",
        True,
    )
    empty = run_strategy(scene, strategy("tabgrasp"), observer=lambda s: ([], np.zeros((0, 3))))
    assert (empty["plan_status"], empty["reason"], empty["success"]) == (
        "nothing_observed",
        "nothing_observed",
        False,
    )
