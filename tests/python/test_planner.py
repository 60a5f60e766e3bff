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


CELL = 0.0005  # PlannerConfig.index_cell: the rules resolve points to this voxel size


def _in_box(points, low, high):
    """Three-valued: +1 certainly inside the closed box, -1 certainly outside it (by more
    than one voxel of the planner's point index), 0 too close to a face to tell."""
    points, low, high = np.atleast_2d(points), np.asarray(low, float), np.asarray(high, float)
    inside = np.all((points >= low + 1e-9) & (points <= high - 1e-9), axis=1)
    outside = np.any((points < low - CELL - 1e-9) | (points > high + CELL + 1e-9), axis=1)
    return np.where(inside, 1, np.where(outside, -1, 0))


def independent_verdict(targets, obstacles, a, b, config=None, box=BOX):
    """The three rules of docs/design.md section 5 as plain numpy boxes, written from the
    design text, not from planner.hpp: True refused, False allowed, None undecidable (a
    point within one index voxel of a region's face). No crop: callers keep points in it."""
    config = config or tabgrasp.PlannerConfig()
    e = config.point_inflation
    half = np.array([box[0] / 2, 0.0, box[2] / 2])
    a, b = np.asarray(a, float), np.asarray(b, float)
    every = np.vstack([np.reshape(targets, (-1, 3)), np.reshape(obstacles, (-1, 3))])
    obstacles = np.reshape(obstacles, (-1, 3))
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    regions = []  # (points, low, high): a point in any refuses the move
    swept_low = lo - [half[0] + e, box[1] + e, half[2] + e]
    swept_high = hi + [half[0] + e, e, half[2] + e]
    if config.avoid_contact:
        regions.append((every, swept_low, swept_high))
    else:
        if b[1] > a[1]:  # rule 1: the front face sweeps from a.y to b.y
            regions.append(
                (
                    every,
                    [swept_low[0], a[1] - e, swept_low[2]],
                    [swept_high[0], b[1] + e, swept_high[2]],
                )
            )
            side = half[0] + config.rule2_side_margin + e  # rule 2: ahead of and above a
            top = a[2] + half[2]
            regions.append(
                (
                    obstacles,
                    [a[0] - side, a[1] - e, top - e],
                    [a[0] + side, a[1] + config.rule2_ahead + e, top + config.rule2_above + e],
                )
            )
        if b[2] > a[2]:  # rule 3: the top face rises from a.z + h/2 to b.z + h/2
            regions.append(
                (
                    obstacles,
                    [swept_low[0], swept_low[1], a[2] + half[2] - e],
                    [swept_high[0], swept_high[1], b[2] + half[2] + e],
                )
            )
    verdicts = [_in_box(points, low, high) for points, low, high in regions if len(points)]
    if config.refuse_slide_under and not config.avoid_contact and (a[0], a[1]) != (b[0], b[1]):
        top, sky = max(a[2], b[2]) + half[2], 1.0
        over_b = _in_box(
            obstacles,
            [b[0] - half[0] - e, b[1] - box[1] - e, top],
            [b[0] + half[0] + e, b[1] + e, sky],
        )
        over_a = _in_box(
            obstacles,
            [a[0] - half[0] - e, a[1] - box[1] - e, top],
            [a[0] + half[0] + e, a[1] + e, sky],
        )
        verdicts.append(np.minimum(over_b, -over_a))  # over b and not over a
    if not verdicts:
        return False
    worst = np.concatenate(verdicts)
    if (worst == 1).any():
        return True
    return None if (worst == 0).any() else False


def assert_path_obeys_the_rules(plan, targets, obstacles, config=None):
    for a, b in zip(plan.waypoints[:-1], plan.waypoints[1:]):
        assert independent_verdict(targets, obstacles, a, b, config) is not True, (a, b)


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
    assert_path_obeys_the_rules(plan, NONE, cable)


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


# Diagonal moves: the region of each rule is swept over both ends of the move. The points sit
# in the middle of an index voxel (GOAL is on voxel corners), 0.75 mm or more from any face,
# and inside the planner's crop. Role 'any': rule 1 refuses it as target and as obstacle.
TIP = GOAL + [0.0, 0.0, 0.004]  # the crop keeps y in [GOAL - 35 mm, GOAL + 5 mm]
STEP = 0.002
HX, HZ = BOX[0] / 2, BOX[2] / 2
INFLATE = tabgrasp.PlannerConfig(point_inflation=0.001)
CROP_LOW = GOAL + [
    -0.04,
    -0.035,
    -0.01,
]  # the paper's crop: 8 x 4 x 4 cm, centre GOAL + (0, -15, 10) mm
CROP_HIGH = GOAL + [0.04, 0.005, 0.03]
DIAGONAL_CASES = [
    # (name, move, point relative to TIP, role, config, refused)
    # rule 1, forward + up: in front of the face, above its top at the start, below at the end
    ("rule1 forward-up sweeps z", [0, STEP, STEP], [0, 0.00075, HZ + 0.00125], "any", None, True),
    (
        "rule1 forward-up above the end",
        [0, STEP, STEP],
        [0, 0.00075, HZ + 0.00325],
        "any",
        None,
        False,
    ),
    # rule 1, forward + sideways: beside the start's face, in front of the end's
    ("rule1 forward-side sweeps x", [STEP, STEP, 0], [HX + 0.00125, 0.00075, 0], "any", None, True),
    (
        "rule1 forward-side beyond the end",
        [STEP, STEP, 0],
        [HX + 0.00325, 0.00075, 0],
        "any",
        None,
        False,
    ),
    (
        "rule1 forward-down sweeps z",
        [0, STEP, -STEP],
        [0, 0.00075, -HZ - 0.00125],
        "any",
        None,
        True,
    ),
    # rule 1 with inflation: a point 0.75 mm beyond the swept face is 1 mm thick
    ("rule1 inflated ahead", [STEP, STEP, 0], [0, STEP + 0.00075, 0], "any", INFLATE, True),
    ("rule1 plain ahead", [STEP, STEP, 0], [0, STEP + 0.00075, 0], "any", None, False),
    (
        "rule1 inflated beside",
        [STEP, STEP, STEP],
        [HX + STEP + 0.00075, 0.00125, 0],
        "any",
        INFLATE,
        True,
    ),
    (
        "rule1 plain beside",
        [STEP, STEP, STEP],
        [HX + STEP + 0.00075, 0.00125, 0],
        "any",
        None,
        False,
    ),
    # rule 2 on a diagonal forward move: the region at the start, obstacles only
    ("rule2 forward-up", [0, STEP, STEP], [0, 0.00325, HZ + 0.00725], "obstacle", None, True),
    (
        "rule2 forward-side",
        [-STEP, STEP, 0],
        [HX - 0.00075, 0.00425, HZ + 0.01225],
        "obstacle",
        None,
        True,
    ),
    (
        "rule2 forward-side target",
        [-STEP, STEP, 0],
        [HX - 0.00075, 0.00425, HZ + 0.01225],
        "target",
        None,
        False,
    ),
    (
        "rule2 beyond its height",
        [0, STEP, -STEP],
        [0, 0.00325, HZ + 0.01575],
        "obstacle",
        None,
        False,
    ),
    (
        "rule2 inflated beyond its height",
        [0, STEP, -STEP],
        [0, 0.00325, HZ + 0.01575],
        "obstacle",
        INFLATE,
        True,
    ),
    (
        "rule2 inflated beside",
        [0, STEP, -STEP],
        [HX + 0.00075, 0.00325, HZ + 0.00525],
        "obstacle",
        INFLATE,
        True,
    ),
    (
        "rule2 plain beside",
        [0, STEP, -STEP],
        [HX + 0.00075, 0.00325, HZ + 0.00525],
        "obstacle",
        None,
        False,
    ),
    # rule 3, up + sideways: over the end's footprint, beside the start's, within the rise
    (
        "rule3 up-side sweeps x",
        [STEP, 0, STEP],
        [HX + 0.00125, -0.01025, HZ + 0.00125],
        "obstacle",
        None,
        True,
    ),
    (
        "rule3 up-side target",
        [STEP, 0, STEP],
        [HX + 0.00125, -0.01025, HZ + 0.00125],
        "target",
        None,
        False,
    ),
    (
        "rule3 up-side above the rise",
        [STEP, 0, STEP],
        [HX + 0.00125, -0.01025, HZ + 0.00325],
        "obstacle",
        None,
        False,
    ),
    # rule 3, up + back: behind the start's rear face, over the end's footprint
    (
        "rule3 up-back sweeps y",
        [0, -STEP, STEP],
        [0, -BOX[1] - 0.00125, HZ + 0.00125],
        "obstacle",
        None,
        True,
    ),
    (
        "rule3 up-back behind the end",
        [0, -STEP, STEP],
        [0, -BOX[1] - 0.00325, HZ + 0.00125],
        "obstacle",
        None,
        False,
    ),
    (
        "rule3 inflated up-back",
        [0, -STEP, STEP],
        [0, -BOX[1] - 0.00275, HZ + 0.00125],
        "obstacle",
        INFLATE,
        True,
    ),
    (
        "rule3 inflated above the rise",
        [STEP, 0, STEP],
        [0, -0.01025, HZ + STEP + 0.00075],
        "obstacle",
        INFLATE,
        True,
    ),
    (
        "rule3 plain above the rise",
        [STEP, 0, STEP],
        [0, -0.01025, HZ + STEP + 0.00075],
        "obstacle",
        None,
        False,
    ),
    # down + sideways through a cable: a push, every rule lets it pass
    ("push down-side", [STEP, 0, -STEP], [0, -0.01025, 0.00025], "obstacle", None, False),
]


@pytest.mark.parametrize(
    "move, offset, role, config, refused",
    [case[1:] for case in DIAGONAL_CASES],
    ids=[case[0] for case in DIAGONAL_CASES],
)
def test_each_rule_on_diagonal_moves_with_and_without_inflation(
    move, offset, role, config, refused
):
    point = np.array([TIP + offset])
    targets, obstacles = (NONE, point) if role == "obstacle" else (point, NONE)
    end = TIP + move
    config = config or tabgrasp.PlannerConfig()
    # The hand-made answer, the independent numpy rules and the planner agree.
    assert independent_verdict(targets, obstacles, TIP, end, config) is refused
    assert tabgrasp.move_allowed(targets, obstacles, TIP, end, BOX, GOAL, config) is not refused
    if role == "any" and refused:  # rule 1 spares neither the target nor an obstacle
        assert not tabgrasp.move_allowed(NONE, point, TIP, end, BOX, GOAL, config)


@pytest.mark.parametrize(
    "config",
    [
        tabgrasp.PlannerConfig(),
        INFLATE,
        tabgrasp.PlannerConfig(point_inflation=0.001, refuse_slide_under=True),
        tabgrasp.PlannerConfig(avoid_contact=True, point_inflation=0.0005),
    ],
    ids=["paper", "inflate", "inflate+slide_under", "avoid"],
)
def test_move_allowed_agrees_with_independent_boxes_on_random_moves(config):
    rng = np.random.default_rng(7)
    moves = np.array([m for m in np.ndindex(3, 3, 3) if m != (1, 1, 1)]) - 1
    decided = refused = 0
    for _ in range(250):
        a = GOAL + [0.0, -0.008, 0.004] + STEP * rng.integers(-2, 3, 3)
        b = a + STEP * moves[rng.integers(len(moves))]
        # Voxel centres around the gripper (GOAL lies on voxel corners), inside the crop.
        near = rng.random() < 0.5  # half in front of and above the gripper, where rules 1-3 look
        cell = rng.integers(
            [-14, -4, 2] if near else [-14, -54, -10], [15, 16, 40] if near else [15, 12, 36]
        )
        point = np.array([a + CELL * (cell + 0.5)])
        if not (np.all(point > CROP_LOW + 0.001) and np.all(point < CROP_HIGH - 0.001)):
            continue  # the planner drops points outside its crop
        targets, obstacles = (point, NONE) if rng.random() < 0.3 else (NONE, point)
        expected = independent_verdict(targets, obstacles, a, b, config)
        if expected is None:
            continue
        decided += 1
        refused += expected
        assert tabgrasp.move_allowed(targets, obstacles, a, b, BOX, GOAL, config) is not expected, (
            a - TIP,
            b - a,
            point - a,
            targets.size > 0,
        )
    assert decided > 150 and 10 < refused < decided - 10  # both answers well represented


def test_the_shipped_rules_plan_a_path_that_obeys_them_under_inflation():
    cable = cable_along_x(GOAL[1] - 0.015, GOAL[2] + 0.005)
    over = cable_along_x(GOAL[1] - 0.004, GOAL[2] + BOX[2] / 2 + 0.004)
    config = tabgrasp.PlannerConfig(point_inflation=0.001, refuse_slide_under=True)
    obstacles = np.vstack([cable, over])
    plan = tabgrasp.plan_pregrasp(NONE, obstacles, START, GOAL, BOX, config)
    assert plan.found
    assert_path_obeys_the_rules(plan, NONE, obstacles, config)
    # Some move is diagonal, and some move pushes the cable down.
    steps = np.abs(np.diff(plan.waypoints[1:], axis=0)) > 1e-9
    assert (steps.sum(axis=1) > 1).any()
