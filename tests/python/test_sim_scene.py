"""Tests of the simulated scene (tabgrasp.sim) against the paper's protocol.

Each test checks the scene against a truth computed independently of the code under test:
the config's numbers, the compiled MuJoCo model, or brute-force dense sampling of capsules.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from tabgrasp.sim import Scene, SceneConfig, make_scene
from tabgrasp.sim.layout import sample_layout

CONFIG = SceneConfig()
SEEDS = (0, 3, 11)


@pytest.fixture(scope="module")
def scenes() -> dict[int, Scene]:
    return {seed: make_scene(seed) for seed in SEEDS}


@pytest.fixture(scope="module")
def scene(scenes) -> Scene:
    return scenes[SEEDS[1]]


def geoms_named(model: mujoco.MjModel, prefix: str) -> list[int]:
    return [g for g in range(model.ngeom) if model.geom(g).name.startswith(prefix)]


def dense_capsule_samples(points: np.ndarray, spacing: float = 2e-4) -> np.ndarray:
    """Centre-line samples of a chain, independent of the scene's clipping code."""
    samples = [points[:1]]
    for a, b in zip(points[:-1], points[1:]):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / spacing)) + 1)
        samples.append(a + np.linspace(0.0, 1.0, n)[1:, None] * (b - a))
    return np.vstack(samples)


def in_footprint(samples: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    return (
        (samples[:, 0] >= low[0])
        & (samples[:, 0] <= high[0])
        & (samples[:, 1] >= low[1])
        & (samples[:, 1] <= high[1])
    )


def box_corners(tip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w, length, h = CONFIG.gripper_size
    return tip - [w / 2, length, h / 2], tip + [w / 2, 0.0, h / 2]


def box_is_clear(scene: Scene, tip: np.ndarray) -> bool:
    """No capsule (radius included) overlaps the gripper box at `tip` (dense samples)."""
    low, high = box_corners(tip)
    r = CONFIG.cable_radius
    for points in scene.cable_points():
        s = dense_capsule_samples(points)
        if np.any(np.all((s >= low - r) & (s <= high + r), axis=1)):
            return False
    return True


def cables_over_footprint(scene: Scene, tip: np.ndarray) -> set[int]:
    """Cables with a centre-line sample inside the footprint above top - radius."""
    low, high = box_corners(tip)
    found = set()
    for index, points in enumerate(scene.cable_points()):
        s = dense_capsule_samples(points)
        if np.any(in_footprint(s, low, high) & (s[:, 2] > high[2] - CONFIG.cable_radius)):
            found.add(index)
    return found


def tip_under_cable(scene: Scene, cable: int, want_alone: bool) -> np.ndarray | None:
    """A clear gripper tip whose box top is 2 mm below a segment midpoint of `cable`."""
    w, length, h = CONFIG.gripper_size
    points = scene.cable_points()[cable]
    for a, b in zip(points[3:-2], points[4:-1]):  # skip the static boot and the held end
        mid = 0.5 * (a + b)
        tip = mid + np.array([0.0, length / 2, -CONFIG.cable_radius - 0.002 - h / 2])
        if not box_is_clear(scene, tip):
            continue
        over = cables_over_footprint(scene, tip)
        if want_alone and over == {cable}:
            return tip
        if not want_alone and cable in over:
            return tip
    return None


# ---------------------------------------------------------------- protocol
def test_switch_has_36_ports_and_9_consecutive_occupied_in_top_row(scenes):
    for scene in scenes.values():
        model = scene.model
        assert len(geoms_named(model, "port_")) == 36
        occupied = scene.occupied_ports
        assert len(occupied) == 9
        assert occupied == list(range(occupied[0], occupied[0] + 9))
        assert 0 <= occupied[0] and occupied[-1] <= 17
        assert scene.target_port in occupied
        assert occupied[scene.target_cable] == scene.target_port
        for index, column in enumerate(occupied):
            module = model.geom(f"module{index}")
            expected_x = (column - 8.5) * 0.021
            assert module.pos[0] == pytest.approx(expected_x)
            assert module.pos[2] == pytest.approx(0.007)  # top row centre
        red = model.geom(f"tab{scene.target_cable}_tip").rgba
        assert red[0] > 0.8 and red[1] < 0.2 and red[2] < 0.2


def test_target_and_run_are_uniform_over_valid_choices():
    targets, starts_for_middle = [], []
    for seed in range(600):
        layout = sample_layout(seed, CONFIG)
        targets.append(layout.target_port)
        assert layout.target_port in layout.occupied_ports
        if layout.target_port == 9:
            starts_for_middle.append(layout.occupied_ports[0])
    counts = np.bincount(targets, minlength=18)
    assert counts.min() > 10  # every top-row column is drawn (expected 33 each)
    assert set(starts_for_middle) == set(range(1, 10))  # every run containing column 9


def test_capsules_are_1cm_by_1mm_in_the_compiled_model(scene):
    model = scene.model
    capsules = geoms_named(model, "cable")
    assert len(capsules) > 9 * 3
    for g in capsules:
        assert model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
        assert model.geom_size[g, 0] == pytest.approx(0.001)
        assert 2.0 * model.geom_size[g, 1] == pytest.approx(0.01)
    chain_bodies = [b for b in range(model.nbody) if "_seg" in model.body(b).name]
    for b in chain_bodies:
        if "_seg0" in model.body(b).name:
            continue
        assert np.linalg.norm(model.body_pos[b]) == pytest.approx(0.01)  # joint to joint
        assert model.jnt_type[model.body_jntadr[b]] == mujoco.mjtJoint.mjJNT_BALL


def test_cable_points_are_joint_positions_1cm_apart_from_the_module_front(scene):
    points = scene.cable_points()
    assert len(points) == 9
    for index, chain in enumerate(points):
        column_x = (scene.occupied_ports[index] - 8.5) * 0.021
        assert chain[0] == pytest.approx([column_x, -0.015, 0.007])
        spacing = np.linalg.norm(np.diff(chain, axis=0), axis=1)
        assert np.allclose(spacing, 0.01, atol=1e-6)


def test_cable_ends_lie_in_their_nearest_bundle_cylinder_after_settling(scenes):
    edge = 18 * 0.021 / 2
    for scene in scenes.values():
        assert scene.settle_steps > 0
        for index, chain in enumerate(scene.cable_points()):
            column_x = (scene.occupied_ports[index] - 8.5) * 0.021
            center = scene.bundle_centers[0 if column_x < 0 else 1]
            assert abs(center[0]) == pytest.approx(edge)
            assert np.sign(center[0]) == np.sign(column_x)
            assert abs(center[2] - 0.007) <= 0.01
            end = chain[-1]
            radial = np.hypot(end[1] - center[1], end[2] - center[2])
            assert radial <= 0.015 + 1e-3  # equality constraints are soft: 1 mm slack
            assert abs(end[0] - center[0]) <= CONFIG.bundle_half_length + 1e-3


def test_keypoints_and_goals_follow_the_tab_geometry(scene):
    k = scene.keypoints[scene.target_cable]
    column_x = (scene.target_port - 8.5) * 0.021
    top = 0.007 + 0.0085 / 2
    assert k[0] == pytest.approx([column_x - 0.005, -0.015, top])
    assert k[1] == pytest.approx([column_x + 0.005, -0.015, top])
    tip_distance = np.linalg.norm(k[4] - 0.5 * (k[0] + k[1]))
    assert tip_distance == pytest.approx(0.035)
    assert k[4][2] < k[0][2]  # the tab droops
    assert scene.pp == pytest.approx(k[4] - [0.0, 0.0, 0.012])
    assert scene.pf == pytest.approx([column_x, -0.015, scene.pp[2]])
    assert scene.pp[2] + 0.003 < 0.007 - 0.001  # gripper top below the target cable exit


def test_start_is_free_and_inside_the_crop(scenes):
    for scene in scenes.values():
        low = scene.pp + np.array([-0.04, -0.035, -0.01])
        high = scene.pp + np.array([0.04, 0.005, 0.03])
        assert np.all(scene.p0 >= low) and np.all(scene.p0 <= high)
        scene.reset()
        assert scene.p0_is_free
        assert box_is_clear(scene, scene.p0)
        assert scene.gripper_tip == pytest.approx(scene.p0)


def test_same_seed_is_bit_identical_and_seeds_differ(scenes):
    seed = SEEDS[0]
    again = make_scene(seed)
    first = scenes[seed]
    assert again.occupied_ports == first.occupied_ports
    for name in ("body_pos", "body_quat", "geom_size", "qpos0", "eq_data"):
        assert np.array_equal(getattr(again.model, name), getattr(first.model, name))
    first.reset()
    assert np.array_equal(again.data.qpos, first.data.qpos)
    assert np.array_equal(again.keypoints, first.keypoints)
    assert np.array_equal(again.p0, first.p0)
    other = scenes[SEEDS[2]]
    assert other.occupied_ports != first.occupied_ports or not np.array_equal(
        other.keypoints, first.keypoints
    )


# ---------------------------------------------------------------- success check
def test_obstacle_cable_above_the_gripper_fails(scene):
    obstacles = [i for i in range(9) if i != scene.target_cable]
    for cable in obstacles:
        tip = tip_under_cable(scene, cable, want_alone=False)
        if tip is not None:
            break
    assert tip is not None, "no clear spot under any obstacle cable"
    scene.reset()
    scene.place_gripper(tip)
    outcome = scene.evaluate(goal=tip)
    assert outcome.physically_sane
    assert outcome.tip_error == pytest.approx(0.0, abs=1e-9)
    assert outcome.reason == "obstacle_above"
    assert not outcome.success
    assert set(outcome.obstacles_above) == cables_over_footprint(scene, tip) - {scene.target_cable}


def test_target_cable_alone_above_passes(scenes):
    tip = None
    for scene in scenes.values():
        tip = tip_under_cable(scene, scene.target_cable, want_alone=True)
        if tip is not None:
            break
    assert tip is not None, "no clear spot under the target cable alone"
    scene.reset()
    scene.place_gripper(tip)
    outcome = scene.evaluate(goal=tip)
    assert outcome.reason == "success" and outcome.success
    assert outcome.obstacles_above == []


def test_tip_far_from_the_goal_fails_with_tip_error(scene):
    scene.reset()
    outcome = scene.evaluate()
    expected = np.linalg.norm(scene.p0 - scene.pp)
    assert expected > 1e-3
    assert outcome.reason == "tip_error" and not outcome.success
    assert outcome.tip_error == pytest.approx(expected, abs=1e-9)
    d = outcome.to_dict()
    assert set(d) == {f.name for f in dataclasses.fields(outcome)}


def test_execute_reaches_the_goal_and_is_repeatable(scene):
    path = np.array([scene.pp + [0.0, 0.0, 0.02], scene.pp])
    first = scene.execute(path)
    tip = scene.gripper_tip
    second = scene.execute(path)
    assert first.to_dict() == second.to_dict()
    assert np.array_equal(tip, scene.gripper_tip)
    assert first.physically_sane
    assert first.tip_error < 1e-3  # the servo tracks to well under the success tolerance
    length = np.linalg.norm(path[0] - scene.p0) + 0.02
    expected_steps = np.ceil(length / (CONFIG.gripper_speed * CONFIG.timestep)) + np.ceil(
        CONFIG.hold_time / CONFIG.timestep
    )
    assert abs(first.sim_steps - expected_steps) <= 2
    assert first.sim_time_s == pytest.approx(first.sim_steps * CONFIG.timestep)
    assert first.max_obstacle_displacement >= 0.0
    scene.move_gripper(path[::-1])  # closed-loop style continuation accumulates steps
    assert scene.evaluate().sim_steps > first.sim_steps


# ---------------------------------------------------------------- input validation
@pytest.mark.parametrize("seed", [-1, 1.5, True, "3", None])
def test_bad_seed_raises(seed):
    with pytest.raises(ValueError):
        make_scene(seed)


@pytest.mark.parametrize(
    "changes",
    [
        {"n_occupied": 0},
        {"n_occupied": 19},
        {"timestep": -0.001},
        {"cable_radius": float("nan")},
        {"solver": "magic"},
        {"crop_size": (0.08, 0.04)},
    ],
)
def test_bad_config_raises(changes):
    with pytest.raises(ValueError):
        SceneConfig(**changes)


@pytest.mark.parametrize(
    "path",
    [
        np.zeros((3, 2)),
        np.zeros((0, 3)),
        np.zeros(3),
        np.array([[0.0, np.nan, 0.0]]),
        np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]]),  # longer than max_path_length
    ],
)
def test_bad_path_raises(scene, path):
    scene.reset()
    with pytest.raises(ValueError):
        scene.move_gripper(path)


def test_reset_forgets_warnings_of_an_earlier_run(scene):
    # Regression: mj_setState kept MuJoCo's warning counters, so one planner's bad-acceleration
    # warning made every later planner on the same scene "unstable".
    scene.reset()
    scene.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number = 1
    assert not scene.is_physically_sane()
    scene.reset()
    assert scene.evaluate().physically_sane


def test_an_insane_state_names_the_check_it_fails(scene):
    # Truth: each state is made to fail one check, directly in MuJoCo's data.
    scene.reset()
    assert scene.unstable_cause() is None and scene.evaluate().unstable_cause is None
    scene.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number = 1
    assert scene.unstable_cause() == "bad_qacc"
    outcome = scene.evaluate()
    assert (outcome.reason, outcome.unstable_cause) == ("unstable", "bad_qacc")
    assert outcome.to_dict()["unstable_cause"] == "bad_qacc"
    scene.reset()
    scene.data.qvel[scene._cable_dofs[0]] = 60.0  # over 50 rad/s
    assert scene.unstable_cause() == "cable_speed"
    scene.data.qvel[scene._cable_dofs[0]] = np.nan
    assert scene.unstable_cause() == "non_finite"
    scene.reset()
    # a gripper contact deeper than a cable's radius (the run's deepest, as recorded per step)
    scene._min_gripper_contact_dist = -1.5 * scene.config.cable_radius
    assert scene.unstable_cause() == "gripper_penetration"
    scene.reset()
    line = scene.cable_points()[0]
    middle = 0.5 * (line[len(line) // 2] + line[len(line) // 2 + 1])
    # the tip a little in front of a cable's centre: its centre line runs through the box
    scene.place_gripper(middle + [0.0, 0.002, 0.0])
    assert scene.unstable_cause() == "cable_in_gripper"
    scene.reset()


def test_end_drift_measures_the_held_ends_against_their_bundle_points(scene):
    scene.reset()
    settled = scene.evaluate()
    ends = np.array([points[-1] for points in scene.cable_points()])
    # Independent of the Outcome code: the ends against the layout's bundle points.
    expected = np.linalg.norm(ends - scene.cable_ends, axis=1).max()
    assert settled.max_end_drift == pytest.approx(expected)
    assert settled.max_end_drift < 1e-3  # the ends settle onto their bundle points


def test_a_stiffer_bundle_hold_keeps_the_settled_ends_closer():
    soft = make_scene(5, CONFIG)
    stiff = make_scene(5, dataclasses.replace(CONFIG, bundle_hold_timeconst=0.002))
    assert stiff.evaluate().max_end_drift < 0.5 * soft.evaluate().max_end_drift
    with pytest.raises(ValueError, match="bundle_hold_timeconst"):
        dataclasses.replace(CONFIG, bundle_hold_timeconst=0.0)


# The success check on planted cables: straight chains, 1 cm joints as in the simulator, put
# next to the gripper box at the tip of the settled state; every other cable far away.
def planted_cables(real: list[np.ndarray], cable: int, points: np.ndarray) -> list[np.ndarray]:
    """The chains of ``real`` (their shapes: the Outcome compares them) moved 1 m away, and
    cable ``cable`` replaced by a straight chain through ``points``."""
    far = [c + [0.0, -1.0, 0.0] for c in real]
    offsets = np.linspace(-0.06, 0.06, len(real[cable]))[:, None]
    far[cable] = points[0] + offsets * (points[-1] - points[0]) / 0.12
    return far


def chain_along(axis: int, at: np.ndarray, half_length: float = 0.06) -> np.ndarray:
    offsets = np.linspace(-half_length, half_length, 13)
    points = np.repeat(np.asarray(at, dtype=float)[None, :], 13, axis=0)
    points[:, axis] += offsets
    return points


def planted_cases(tip: np.ndarray, size: np.ndarray, radius: float):
    """(name, chain, counts as above) from the definition in docs/design.md: a capsule whose
    centre line passes over the footprint higher than top - radius is above the gripper."""
    width, length, height = size
    top = tip[2] + height / 2
    middle = tip + [0.0, -length / 2, 0.0]
    over = top + 0.0005  # centre 0.5 mm above the top face: the capsule overlaps the face
    return [
        (
            "just above the face",
            chain_along(0, middle * [1, 1, 0] + [0, 0, top - radius + 2e-4]),
            True,
        ),
        (
            "just below the face",
            chain_along(0, middle * [1, 1, 0] + [0, 0, top - radius - 2e-4]),
            False,
        ),
        (
            "just inside the left edge",
            chain_along(1, [tip[0] - width / 2 + 2e-4, middle[1], over]),
            True,
        ),
        (
            "just outside the left edge",
            chain_along(1, [tip[0] - width / 2 - 2e-4, middle[1], over]),
            False,
        ),
        (
            "just inside the right edge",
            chain_along(1, [tip[0] + width / 2 - 2e-4, middle[1], over]),
            True,
        ),
        (
            "just outside the right edge",
            chain_along(1, [tip[0] + width / 2 + 2e-4, middle[1], over]),
            False,
        ),
        ("just behind the tip", chain_along(0, [tip[0], tip[1] - 2e-4, over]), True),
        ("just in front of the tip", chain_along(0, [tip[0], tip[1] + 2e-4, over]), False),
        ("just inside the rear", chain_along(0, [tip[0], tip[1] - length + 2e-4, over]), True),
        ("just behind the rear", chain_along(0, [tip[0], tip[1] - length - 2e-4, over]), False),
        ("far above", chain_along(0, middle * [1, 1, 0] + [0, 0, top + 0.03]), True),
    ]


def test_obstacles_above_on_planted_cables_inside_and_outside_the_footprint(scene, monkeypatch):
    scene.reset()
    tip, real = scene.gripper_tip.copy(), scene.cable_points()
    obstacle = next(i for i in range(scene.n_cables) if i != scene.target_cable)
    for name, chain, above in planted_cases(tip, scene.gripper_size, CONFIG.cable_radius):
        monkeypatch.setattr(
            scene, "cable_points", lambda c=chain: planted_cables(real, obstacle, c)
        )
        assert scene.obstacles_above(tip) == ([obstacle] if above else []), name
        # The target cable is exempt wherever it lies.
        monkeypatch.setattr(
            scene, "cable_points", lambda c=chain: planted_cables(real, scene.target_cable, c)
        )
        assert scene.obstacles_above(tip) == [], name


def test_outcome_on_planted_cables_and_goals_near_the_1mm_tolerance(scene, monkeypatch):
    scene.reset()
    tip, real = scene.gripper_tip.copy(), scene.cable_points()
    top = tip[2] + scene.gripper_size[2] / 2
    over = chain_along(0, [tip[0], tip[1] - 0.01, top + 0.0005])  # above, not penetrating
    obstacle = next(i for i in range(scene.n_cables) if i != scene.target_cable)
    cases = [  # (cable holding the chain, goal offset along x, reason)
        (obstacle, 0.0, "obstacle_above"),
        (scene.target_cable, 0.0, "success"),
        (scene.target_cable, 0.0009, "success"),
        (scene.target_cable, 0.0011, "tip_error"),
        (obstacle, 0.0011, "tip_error"),  # the tip error is reported before the cable above
    ]
    for cable, shift, reason in cases:
        monkeypatch.setattr(scene, "cable_points", lambda c=cable: planted_cables(real, c, over))
        outcome = scene.evaluate(goal=tip + [shift, 0.0, 0.0])
        assert outcome.physically_sane
        assert (outcome.reason, outcome.success) == (reason, reason == "success"), (cable, shift)
        assert outcome.tip_error == pytest.approx(shift, abs=1e-12)
        assert outcome.obstacles_above == ([obstacle] if cable == obstacle else [])


def test_end_drift_is_the_largest_planted_end_offset(scene, monkeypatch):
    """max_end_drift against ends planted at known offsets from their bundle points (the
    earlier check recomputed the Outcome code line for line)."""
    scene.reset()
    offsets = np.zeros((scene.n_cables, 3))
    offsets[1] = [0.0, 0.0015, 0.0]
    offsets[4] = [0.002, 0.0, -0.0015]  # the largest: 2.5 mm
    offsets[6] = [-0.001, 0.001, 0.001]
    real = scene.cable_points()
    planted = [np.vstack([c[:-1], scene.cable_ends[i] + offsets[i]]) for i, c in enumerate(real)]
    monkeypatch.setattr(scene, "cable_points", lambda: planted)
    assert scene.evaluate().max_end_drift == pytest.approx(0.0025, abs=1e-12)
    monkeypatch.setattr(scene, "cable_points", lambda: [c.copy() for c in real])
    # Settled ends lie within 1 mm of their bundle points.
    assert scene.evaluate().max_end_drift < 1e-3
