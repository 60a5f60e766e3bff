"""The pushing planner on hand-made clouds whose answers follow from the rules."""

import numpy as np
import pytest

import tabgrasp

GOAL = np.array([0.0, -0.05, -0.01])
BOX = np.array([0.01, 0.03, 0.006])  # width x, length y, height z
START = GOAL + [0.0, -0.03, 0.015]
NONE = np.zeros((0, 3))


def cable_along_x(y, z, n=81):
    return np.column_stack([np.linspace(-0.04, 0.04, n), np.full(n, y), np.full(n, z)])


def box_contains(tip, points):
    low = tip - [BOX[0] / 2, BOX[1], BOX[2] / 2]
    high = tip + [BOX[0] / 2, 0.0, BOX[2] / 2]
    return np.all((points >= low) & (points <= high), axis=1)


def test_free_space_gives_a_straight_shortest_path():
    plan = tabgrasp.plan_pregrasp(NONE, NONE, START, GOAL, BOX)
    assert plan.found
    np.testing.assert_allclose(plan.waypoints[0], START)
    np.testing.assert_allclose(plan.waypoints[-1], GOAL)
    # With diagonals the lattice optimum between these nodes has a closed form.
    entry = plan.waypoints[1]  # the lattice node the start steps onto (a corner of its cell)
    assert np.all(np.abs(entry - START) <= 0.002)
    steps = np.abs(np.round((GOAL - entry) / 0.002)).astype(int)
    s = np.sort(steps)
    expected = 0.002 * (s[0] * np.sqrt(3) + (s[1] - s[0]) * np.sqrt(2) + (s[2] - s[1]))
    assert plan.cost == pytest.approx(expected)
    np.testing.assert_allclose(plan.trajectory[-1], GOAL)


def test_cable_across_the_approach_is_pushed_down():
    cable = cable_along_x(GOAL[1] - 0.015, GOAL[2] + 0.005)
    plan = tabgrasp.plan_pregrasp(NONE, cable, START, GOAL, BOX)
    assert plan.found
    # The cable lies between the start height and the goal height, so the gripper must pass
    # through it; it does so on a downward move (a push), and every move obeys the rules.
    pushes = [
        b[2] < a[2] and box_contains(b, cable).any()
        for a, b in zip(plan.waypoints[:-1], plan.waypoints[1:])
    ]
    assert any(pushes)
    for a, b in zip(plan.waypoints[:-1], plan.waypoints[1:]):
        assert tabgrasp.move_allowed(NONE, cable, a, b, BOX, GOAL)


def test_cable_over_the_goal_blocks_the_upward_move():
    cable = cable_along_x(GOAL[1] - 0.005, GOAL[2] + BOX[2] / 2 - 0.001)
    below = GOAL - [0.0, 0.0, 0.002]
    above = GOAL + [0.0, 0.0, 0.004]
    assert not tabgrasp.move_allowed(NONE, cable, below, GOAL, BOX, GOAL)
    assert tabgrasp.move_allowed(NONE, cable, above, GOAL, BOX, GOAL)  # pushing down is fine
    # The same cable as the target may end above the gripper: rule 3 spares it.
    assert tabgrasp.move_allowed(cable, NONE, below, GOAL, BOX, GOAL)


def test_rule_two_refuses_sliding_under_an_obstacle():
    tip = GOAL + [0.0, -0.02, 0.0]
    ahead_above = np.array([[0.0, tip[1] + 0.005, tip[2] + BOX[2] / 2 + 0.005]])
    forward = tip + [0.0, 0.002, 0.0]
    assert not tabgrasp.move_allowed(NONE, ahead_above, tip, forward, BOX, GOAL)
    assert tabgrasp.move_allowed(ahead_above, NONE, tip, forward, BOX, GOAL)
    assert tabgrasp.move_allowed(NONE, NONE, tip, forward, BOX, GOAL)
    # Outside the configured region the same point does not matter.
    narrow = tabgrasp.PlannerConfig(rule2_above=0.003)
    assert tabgrasp.move_allowed(NONE, ahead_above, tip, forward, BOX, GOAL, narrow)


def test_rule_one_refuses_pushing_forward_into_any_cable():
    tip = GOAL + [0.0, -0.02, 0.0]
    in_front = np.array([[0.0, tip[1] + 0.001, tip[2]]])
    forward = tip + [0.0, 0.002, 0.0]
    assert not tabgrasp.move_allowed(in_front, NONE, tip, forward, BOX, GOAL)
    assert not tabgrasp.move_allowed(NONE, in_front, tip, forward, BOX, GOAL)
    assert tabgrasp.move_allowed(NONE, in_front, tip, tip + [0.0, 0.0, -0.002], BOX, GOAL)


def test_unreachable_goal_gives_no_path_within_budget():
    xs, zs = np.meshgrid(np.linspace(-0.05, 0.05, 101), np.linspace(-0.03, 0.05, 81))
    wall = np.column_stack([xs.ravel(), np.full(xs.size, GOAL[1] - 0.01), zs.ravel()])
    config = tabgrasp.PlannerConfig()
    plan = tabgrasp.plan_pregrasp(NONE, wall, START, GOAL, BOX, config)
    assert plan.status == "no_path"
    assert 0 < plan.expansions <= config.max_expansions
    small = tabgrasp.PlannerConfig(max_expansions=50)
    assert tabgrasp.plan_pregrasp(NONE, wall, START, GOAL, BOX, small).status == "budget_exhausted"


def test_start_outside_the_crop_is_invalid_input():
    plan = tabgrasp.plan_pregrasp(NONE, NONE, GOAL + [0.0, -0.2, 0.0], GOAL, BOX)
    assert plan.status == "invalid_input" and "crop" in plan.message


def test_six_connectivity_moves_along_axes_only():
    plan = tabgrasp.plan_pregrasp(
        NONE, NONE, START, GOAL, BOX, tabgrasp.PlannerConfig(connectivity=6)
    )
    steps = np.abs(np.diff(plan.waypoints[1:], axis=0)) > 1e-12
    assert plan.found and np.all(steps.sum(axis=1) == 1)


def test_final_segment_is_straight_to_the_grasp():
    final = GOAL + [0.0, 0.03, 0.0]
    plan = tabgrasp.plan_pregrasp(NONE, NONE, START, GOAL, BOX, final_goal=final)
    np.testing.assert_allclose(plan.final_segment[[0, -1]], [GOAL, final])
    assert np.allclose(plan.final_segment[:, [0, 2]], GOAL[[0, 2]])


def test_select_target_cable_picks_the_closest_spline():
    k5 = np.array([0.0, -0.05, 0.0])
    t = np.linspace(0, 1, 12)[:, None]
    near = k5 + [0.0, -0.002, -0.004] + t * [0.1, -0.01, 0.0]
    far = k5 + [-0.05, 0.0, -0.01] + t * [0.02, 0.0, -0.05]
    assert tabgrasp.select_target_cable([far, near], k5) == 1
    assert tabgrasp.select_target_cable([near[:2], far], k5) == 0


def test_densify_polyline_spacing():
    dense = tabgrasp.densify_polyline([[0, 0, 0], [0.01, 0, 0], [0.01, 0.005, 0]], 0.002)
    assert np.max(np.linalg.norm(np.diff(dense, axis=0), axis=1)) <= 0.002 + 1e-12
    np.testing.assert_allclose(dense[[0, -1]], [[0, 0, 0], [0.01, 0.005, 0]])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"target_points": [[np.nan, 0, 0]]}, "NaN"),
        ({"obstacle_points": np.zeros((3, 2))}, "shape"),
        ({"start": [0.0, 0.0]}, "shape"),
        ({"box": [0.01, -0.03, 0.006]}, "gripper_size"),
    ],
)
def test_invalid_inputs_raise(kwargs, message):
    arguments = {
        "target_points": NONE,
        "obstacle_points": NONE,
        "start": START,
        "goal": GOAL,
        "box": BOX,
    }
    arguments.update(kwargs)
    with pytest.raises(ValueError, match=message):
        tabgrasp.plan_pregrasp(**arguments)


@pytest.mark.parametrize(
    "field, value",
    [
        ("resolution", 0.0),
        ("connectivity", 8),
        ("max_expansions", 0),
        ("max_expansions", 2.5),
        ("contact_weight", -1.0),
        ("crop_size", (0.08, 0.04)),
        ("crop_growth", (0.0, -0.01, 0.0)),
        ("rear_margin", np.nan),
        ("max_setback", 1.0),
    ],
)
def test_invalid_config_raises(field, value):
    with pytest.raises(ValueError, match=field):
        tabgrasp.PlannerConfig(**{field: value})


def test_config_defaults_and_the_shipped_recipe_come_from_the_header():
    from tabgrasp import _core

    native = _core.PlannerConfig.paper()
    paper = tabgrasp.PlannerConfig.paper()
    assert paper == tabgrasp.PlannerConfig()
    assert paper.resolution == native.resolution and paper.max_setback == native.max_setback
    np.testing.assert_array_equal(paper.crop_offset, native.crop_offset)
    shipped = tabgrasp.PlannerConfig.shipped()
    assert shipped.clear_above and shipped.refuse_slide_under and not paper.clear_above
    np.testing.assert_array_equal(shipped.crop_growth, _core.PlannerConfig.shipped().crop_growth)
    assert shipped.to_native().rear_margin == shipped.rear_margin > 0


def test_plan_approach_with_the_paper_config_is_plan_pregrasp():
    from tabgrasp.planning.pregrasp import plan_approach

    cable = cable_along_x(GOAL[1] - 0.015, GOAL[2] + 0.005)
    direct = tabgrasp.plan_pregrasp(NONE, cable, START, GOAL, BOX)
    approach = plan_approach(
        NONE, cable, START, GOAL, BOX, tabgrasp.PlannerConfig(), cable_radius=0.001
    )
    np.testing.assert_array_equal(approach.trajectory, direct.trajectory)
    with pytest.raises(ValueError, match="cable_radius"):
        plan_approach(NONE, cable, START, GOAL, BOX, tabgrasp.PlannerConfig(), cable_radius=-1.0)


def test_sliding_sideways_under_an_obstacle_is_refused_on_request():
    tip = GOAL + [0.0, -0.02, 0.0]
    beside_above = np.array([[tip[0] + BOX[0] / 2 + 0.001, tip[1] - 0.01, tip[2] + 0.01]])
    sideways = tip + [0.002, 0.0, 0.0]
    strict = tabgrasp.PlannerConfig(refuse_slide_under=True)
    # The paper's rule 2 looks only ahead of the front face, so it lets this move pass.
    assert tabgrasp.move_allowed(NONE, beside_above, tip, sideways, BOX, GOAL)
    assert not tabgrasp.move_allowed(NONE, beside_above, tip, sideways, BOX, GOAL, strict)
    # Moving away, or with the point already over the footprint, brings nothing new above.
    away = tip - [0.002, 0.0, 0.0]
    assert tabgrasp.move_allowed(NONE, beside_above, tip, away, BOX, GOAL, strict)
    assert tabgrasp.move_allowed(
        NONE, beside_above, sideways, sideways + [0.0, 0.002, 0.0], BOX, GOAL, strict
    )
    # The target cable may come above the gripper: that is the goal.
    assert tabgrasp.move_allowed(beside_above, NONE, tip, sideways, BOX, GOAL, strict)
    # Pushing down through a cable is not sliding under it.
    inside = np.array([[tip[0], tip[1] - 0.01, tip[2] + 0.002]])
    assert tabgrasp.move_allowed(NONE, inside, tip + [0, 0, 0.004], tip, BOX, GOAL, strict)


def test_avoid_contact_never_touches_a_cable():
    cable = cable_along_x(GOAL[1] - 0.015, GOAL[2] + 0.005)
    avoid = tabgrasp.PlannerConfig(avoid_contact=True)
    plan = tabgrasp.plan_pregrasp(NONE, cable, START, GOAL, BOX, avoid)
    assert plan.found
    assert not any(box_contains(tip, cable).any() for tip in plan.waypoints)
    # Pushing down through the cable, fine for the pushing planner, is refused here.
    above, below = GOAL + [0, -0.01, 0.012], GOAL + [0, -0.01, 0.0]
    assert tabgrasp.move_allowed(NONE, cable, above, below, BOX, GOAL)
    assert not tabgrasp.move_allowed(NONE, cable, above, below, BOX, GOAL, avoid)


def test_the_step_onto_the_lattice_obeys_the_rules():
    # Regression: the move from the off-lattice start to its nearest node was never checked.
    start = GOAL + [0.0, -0.0281, 0.014]  # nearest node is 0.1 mm ahead (+y)
    blocker = np.array([start + [0.0, 0.00005, 0.0]])  # right in front of the face
    plan = tabgrasp.plan_pregrasp(NONE, blocker, start, GOAL, BOX)
    assert plan.found
    assert plan.waypoints[1][1] <= start[1]  # it entered the lattice backwards, not through
    assert tabgrasp.move_allowed(NONE, blocker, plan.waypoints[0], plan.waypoints[1], BOX, GOAL)
