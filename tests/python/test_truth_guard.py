"""The integrated mode's leak test: perception and planning on estimates only.

Truths: the simulator's key points, switch pose and cameras, read here only to score what
the guarded run estimated; inside the run every truth accessor raises (``TruthLeak``).
"""

from __future__ import annotations

import numpy as np
import pytest

from tabgrasp.camera import Camera
from tabgrasp.grasp_goals import GoalRule
from tabgrasp.perception.cables import PerceptionConfig, PerceptionObserver
from tabgrasp.planning.goals import PLANNED_CORRECTION_ABOVE, DetectedGoals, SceneWithGoals
from tabgrasp.planning.loop import observe, perceived_start, run_strategy
from tabgrasp.planning.strategies import strategy
from tabgrasp.rig import StereoRig, gantry_pose
from tabgrasp.sim import SceneConfig, make_scene
from tabgrasp.sim.calibration_run import simulate_calibration
from tabgrasp.sim.calibration_scene import Lens
from tabgrasp.sim.truth_guard import ALLOWED, GUARDED, CapturedView, TruthGuardedScene, TruthLeak
from tabgrasp.switch import port_hinge

try:  # before any render (see load_pulltab_models); the model tests skip without torch
    import torchvision  # noqa: F401
except ImportError:
    torchvision = None

SEED = 3  # examples/python/run_on_robot.py's scene: every stage passes on it


@pytest.fixture(scope="module")
def rig():
    # The task scenes' switch stands at the identity: calibrate against that one.
    calibrated, _ = simulate_calibration(0, boards=12, T_world_switch=np.eye(4))
    return calibrated


@pytest.fixture(scope="module")
def scene():
    return make_scene(SEED, SceneConfig(tab_model="parametric"))


@pytest.fixture
def guarded(scene, rig):
    return TruthGuardedScene(scene, rig)


@pytest.mark.parametrize("name", sorted(GUARDED))
def test_every_truth_accessor_raises(guarded, name):
    with pytest.raises(TruthLeak, match=name):
        getattr(guarded, name)


def test_unknown_names_and_writes_raise_too(guarded):
    with pytest.raises(TruthLeak, match="not on the robot's side"):
        _ = guarded.settle_steps
    with pytest.raises(TruthLeak, match="read-only"):
        guarded.pp = np.zeros(3)
    assert not hasattr(guarded, "__len__")  # dunder lookups stay plain AttributeErrors


def test_a_robots_inputs_pass(guarded, scene):
    for name in ALLOWED:
        getattr(guarded, name)
    np.testing.assert_array_equal(guarded.gripper_tip, scene.gripper_tip)
    before = guarded.observation_key()
    guarded.move_gripper(np.array([scene.p0, scene.p0 + [0.0, 0.0, 0.001]]))
    assert guarded.observation_key() != before
    guarded.reset()
    assert guarded.observation_key() == before


def test_the_start_is_the_robots_own_once_it_has_chosen_one(scene, rig):
    guarded = TruthGuardedScene(scene, rig)
    true_start = scene.p0.copy()
    with pytest.raises(TruthLeak, match="p0"):
        _ = guarded.p0  # the scene's start is chosen from the true cables
    chosen = true_start + np.array([0.0, -0.004, 0.002])
    try:
        guarded.set_start(chosen)
        np.testing.assert_array_equal(guarded.p0, chosen)
        guarded.reset()
        np.testing.assert_allclose(guarded.gripper_tip, chosen, atol=1e-12)
        with pytest.raises(ValueError, match="finite"):
            guarded.set_start([np.nan, 0.0, 0.0])
        np.testing.assert_array_equal(guarded.p0, chosen)  # a refused start changes nothing
    finally:
        scene.set_start(true_start)
        scene.reset()


def test_the_hinge_comes_from_the_estimated_switch_pose(guarded, scene, rig):
    port = guarded.target_port
    estimated = guarded.port_hinge(port)
    np.testing.assert_allclose(
        estimated, rig.T_world_switch[:3, :3] @ port_hinge(scene, port) + rig.T_world_switch[:3, 3]
    )
    # The calibration's switch error (docs/calibration.md: at most 0.5 mm) and no more.
    assert np.linalg.norm(estimated - port_hinge(scene, port)) < 0.0005


def test_captures_carry_the_calibrated_cameras_and_no_segmentation(guarded, scene, rig):
    pose = gantry_pose(guarded.port_hinge(guarded.target_port), 0.2, (0.0, 0.03))
    views = guarded.capture(pose)
    assert [type(view) for view in views] == [CapturedView, CapturedView]
    calibrated = rig.pinhole_cameras(pose)
    # The true cameras: the rig's poses with the lens's own K (its principal point is off
    # centre), which the undistorted images project into.
    true = [
        Camera(Lens().K(StereoRig(), side), T, 640, 480)
        for side, T in enumerate(StereoRig().camera_poses(pose))
    ]
    k5 = scene.target_tip
    for view, camera, truth in zip(views, calibrated, true):
        assert view.rgb.shape == (480, 640, 3)
        np.testing.assert_array_equal(view.camera.K, camera.K)
        # Not the true camera, but within the calibration's projection error (< 1 px).
        offset = np.linalg.norm(view.camera.project(k5[None]) - truth.project(k5[None]))
        assert 0.0 < offset < 1.5
        with pytest.raises(TruthLeak, match="segmentation"):
            _ = view.cable_mask


def test_a_planted_truth_read_fails(guarded):
    # The loop's target choice on the bare guarded scene reads the true k5: refused.
    def observer(_scene):
        return [np.zeros((3, 3))], np.zeros((0, 3))

    with pytest.raises(TruthLeak, match="target_tip"):
        observe(guarded, strategy("tabgrasp"), observer)
    with pytest.raises(TruthLeak, match="p0"):
        run_strategy(guarded, strategy("tabgrasp"))  # the start the scene chose from truth
    true_start = guarded.unguarded().p0.copy()
    try:
        guarded.set_start(true_start)
        with pytest.raises(TruthLeak, match="cable_points"):
            run_strategy(guarded, strategy("tabgrasp"))  # the default observer: the simulator
    finally:
        guarded.unguarded().set_start(true_start)


@pytest.mark.slow
@pytest.mark.skipif(torchvision is None, reason="the pull tab models need torch")
def test_the_detected_goal_loop_runs_on_estimates_only(scene, rig):
    from tabgrasp.models import CableSegmenter

    guarded = TruthGuardedScene(scene, rig)
    goals = DetectedGoals()
    rule = GoalRule.from_config(guarded.config)
    hinge = guarded.port_hinge(guarded.target_port)
    estimate = goals.first_look(guarded.capture, hinge, rule)
    assert estimate.found
    cables = PerceptionObserver(
        PerceptionConfig(scan="local", masks="learned"),
        capture_for=lambda planned: planned.scan_capture,
        segmenter=CableSegmenter.load(),
    )
    planned = SceneWithGoals(guarded, estimate)
    true_start = scene.p0.copy()
    try:
        p0, _ = perceived_start(planned, cables)  # the robot's own start, from its scan
        guarded.set_start(p0)
        record = run_strategy(
            planned,
            strategy("tabgrasp"),
            observer=cables,
            final_goal=goals.final_goal_hook(guarded.capture, hinge, rule),
            plan_correction_above=PLANNED_CORRECTION_ABOVE,
        )
    finally:
        scene.set_start(true_start)  # the module's scene, as the other tests expect it
    # Scored against the truth only now, outside the guard.
    truth = scene.keypoints[scene.target_cable]
    error_mm = 1e3 * np.linalg.norm(planned.estimate.keypoints - truth, axis=1)
    assert record["plan_status"] == "found", record
    assert error_mm[4] < 3.0, error_mm
    assert record["success"], record
