"""Planning on detected pull tab goals (tabgrasp.planning.goals, ``--goals detected``).

Truths: the scene's own goal rule (Scene.pp / Scene.pf from the simulator's key points) and
the success check on the simulated state, which must keep measuring against the true p_p.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tabgrasp.bench.planning import _keypoint_error_m, run_planning, run_scene, scene_seed
from tabgrasp.grasp_goals import GoalRule, grasp_goals
from tabgrasp.perception.pulltab.look import LookConfig
from tabgrasp.planning.goals import FINAL_LOOK_POSES, GoalEstimate, SceneWithGoals
from tabgrasp.planning.loop import run_strategy
from tabgrasp.planning.strategies import strategy
from tabgrasp.sim import SceneConfig, SimulatedRobot, loop_appearance, make_scene
from tabgrasp.switch import port_hinge

try:  # before any render (see load_pulltab_models); the model tests skip without torch
    import torchvision  # noqa: F401
except ImportError:
    torchvision = None

PARAMETRIC = SceneConfig(tab_model="parametric")
BENCH_SEED = 4242  # tabgrasp.bench.scene_seed keys: never a training scene


@pytest.fixture(scope="module")
def scene():
    return make_scene(scene_seed(BENCH_SEED, 1), PARAMETRIC)


def goals_of(scene, keypoints):
    """The robot's rule on ``keypoints`` at the scene's true hinge: (pp, pf)."""
    hinge = port_hinge(scene, scene.target_port)
    return grasp_goals(keypoints, GoalRule.from_config(scene.config), hinge)


def test_goals_from_true_keypoints_are_the_scenes_goals(scene):
    pp, pf = goals_of(scene, scene.keypoints[scene.target_cable])
    np.testing.assert_allclose(pp, scene.pp, atol=1e-12)
    np.testing.assert_allclose(pf, scene.pf, atol=1e-12)
    # this scene's tab rises to its tip: p_p is at the ceiling under the boot, not 12 mm
    # under k5 (the scene's geometry in closed form: the boot's axis at top_row_z)
    config = scene.config
    ceiling = (
        config.top_row_z
        - config.cable_radius
        - 0.5 * config.gripper_height
        - config.pregrasp_boot_clearance
    )
    k5 = scene.keypoints[scene.target_cable][4]
    assert k5[2] - config.pregrasp_drop > ceiling
    np.testing.assert_allclose(pp, [k5[0], k5[1], ceiling], atol=1e-12)
    with pytest.raises(ValueError, match=r"\(5, 3\)"):
        goals_of(scene, np.zeros((4, 3)))


def test_scene_with_goals_plans_on_the_estimate_and_is_judged_on_the_truth(scene):
    shift = np.array([0.002, 0.0, 0.0])  # a detection 2 mm to the side
    keypoints = scene.keypoints[scene.target_cable] + shift
    pp, pf = goals_of(scene, keypoints)
    estimate = GoalEstimate(True, keypoints, pp, pf, 0.0)
    seen = SceneWithGoals(scene, estimate)
    np.testing.assert_allclose(seen.pp, scene.pp + shift)
    np.testing.assert_allclose(seen.crop_center, scene.crop_center + shift)
    np.testing.assert_allclose(seen.keypoints[seen.target_cable], keypoints)
    others = [i for i in range(scene.n_cables) if i != scene.target_cable]
    np.testing.assert_array_equal(seen.keypoints[others], scene.keypoints[others])
    assert seen.target_port == scene.target_port and seen.p0 is scene.p0
    seen.reset()
    seen.place_gripper(seen.pp)
    outcome = seen.evaluate()
    assert outcome.tip_error == pytest.approx(0.002, abs=2e-4)
    assert not outcome.success  # (teleported into the cables, it is also flagged unstable)
    with pytest.raises(ValueError, match="found"):
        SceneWithGoals(scene, GoalEstimate(False, *([np.nan] * 4)))


def test_detected_goals_need_parametric_tabs():
    with pytest.raises(ValueError, match="parametric"):
        run_planning(1, 0, ["paper"], goals="detected", progress=False)
    for gone in ("seen", "detected-two-poses", "detected-second-look", "detected-final-look"):
        with pytest.raises(ValueError, match="goals"):
            run_planning(1, 0, ["paper"], config=PARAMETRIC, goals=gone, progress=False)


def test_planning_refuses_pull_tab_weights_it_cannot_use(tmp_path):
    weights = tmp_path / "segmenter.pt"
    weights.write_bytes(b"")
    with pytest.raises(ValueError, match="no use"):  # the simulator's goals detect nothing
        run_planning(1, 0, ["paper"], segmenter_weights=weights, progress=False)
    with pytest.raises(ValueError, match="does not exist"):
        run_planning(
            1,
            0,
            ["paper"],
            config=PARAMETRIC,
            goals="detected",
            keypoint_weights=[tmp_path / "missing.pt"],
            progress=False,
        )


@pytest.mark.slow
@pytest.mark.skipif(torchvision is None, reason="needs torch + torchvision")
def test_detected_goals_come_from_the_given_segmenter(tmp_path):
    # Truth: a segmenter whose head marks no pixel as tab cannot find the target, whatever
    # the scene; the summary names the file's own tensors (its payload hash).
    import torch

    from tabgrasp.models import PullTabSegmenter

    blind = PullTabSegmenter.load()
    with torch.no_grad():
        blind.network.head.weight.zero_()
        blind.network.head.bias.fill_(-30.0)
    header = blind.save(tmp_path / "blind.pt")
    summary = run_planning(
        1,
        BENCH_SEED,
        ["paper"],
        config=PARAMETRIC,
        goals="detected",
        segmenter_weights=tmp_path / "blind.pt",
        progress=False,
    )
    assert summary["planners"]["paper"]["failures"] == {"tab_not_found": 1}
    models = summary["run"]["pulltab_models"]
    assert models["segmenter"]["payload_sha256"] == header["payload_sha256"]
    shipped_keypoints = [m["payload_sha256"] for m in models["keypoints"]["members"]]
    from tabgrasp.models import KeypointEnsemble

    assert shipped_keypoints == [
        m.header["payload_sha256"] for m in KeypointEnsemble.load().members
    ]


@pytest.mark.skipif(torchvision is None, reason="needs torch + torchvision")
def test_detected_goals_look_twice_and_record_their_looks():
    from tabgrasp.bench.planning import _goal_source
    from tabgrasp.perception import DetectionConfig
    from tabgrasp.planning.goals import FIRST_LOOK, GOAL_SOURCES, PLANNED_CORRECTION_ABOVE

    assert GOAL_SOURCES == ("truth", "detected")
    assert _goal_source("truth") is None
    source = _goal_source("detected")
    # The first look: a second pair 5 cm above the nominal tip when k1, k2 or k5 is under 0.2.
    assert source.first == FIRST_LOOK
    assert FIRST_LOOK.extra_heights == (0.05,) and FIRST_LOOK.second_look_below == 0.2
    # Every look detects with the default settings.
    assert FIRST_LOOK.detection == DetectionConfig()
    # The final look: the first pose shifted 1 cm to either side, both always taken.
    assert source.final_poses == FINAL_LOOK_POSES == ((-0.01, 0.03), (0.01, 0.03))
    # The planning summary says which looks a detected-goal run took.
    assert source.record() == {
        "first_look": dataclasses.asdict(FIRST_LOOK),
        "final_look_poses_m": [list(p) for p in FINAL_LOOK_POSES],
        "planned_correction_above_m": PLANNED_CORRECTION_ABOVE,
    }
    assert source.record()["first_look"]["detection"] == dataclasses.asdict(DetectionConfig())


@pytest.fixture(scope="module")
def detected_records():
    """One scene planned on detected goals by the paper's planner and ours."""
    seed = scene_seed(BENCH_SEED, 1)
    records = run_scene(seed, ["paper", "tabgrasp"], PARAMETRIC, goals="detected")
    return {record["planner"]: record for record in records}


@pytest.mark.slow
@pytest.mark.skipif(torchvision is None, reason="needs torch + torchvision")
def test_a_scene_planned_on_detected_goals_records_the_detection(detected_records):
    # Pinned on this seed (measured: the tab found after the higher second pair of views,
    # k1..k5 errors 0.24, 0.80, 0.87, 1.62, 1.54 mm; its tab rises, so p_p is at the ceiling
    # under the boot; the paper's rules end 1.17 mm off the true p_p, ours succeed). Both
    # planners share the one detection.
    paper, ours = detected_records["paper"], detected_records["tabgrasp"]
    for record in (paper, ours):
        assert record["goals_found"] is True
        assert record["goal_poses"] == 2  # the first pair was unsure: the higher pair looked too
    assert paper["keypoint_error_mm"] == ours["keypoint_error_mm"]
    # The shipped detector's p95 is under 3 mm on held-out scenes (RESULTS.md section 4);
    # measured max here 1.62 mm, bound with a 0.4 mm margin.
    errors = np.array(paper["keypoint_error_mm"])
    assert np.all(errors < 2.0)
    assert (paper["plan_status"], paper["reason"]) == ("found", "tip_error")
    assert (ours["plan_status"], ours["reason"], ours["success"]) == ("found", "success", True)
    # Judged against the true p_p after the final look re-detected the tab: measured 0.56 mm,
    # below the first look's k5 error (1.54 mm), so the correction did its work.
    assert ours["tip_error"] * 1e3 < errors[4]


@pytest.mark.slow
def test_a_final_goal_moves_the_gripper_there_and_none_leaves_the_run_alone(scene):
    # Truth: the simulated tip after the run, against the goal the hook handed back.
    plain = run_strategy(scene, strategy("tabgrasp"))
    assert plain["plan_status"] == "found"

    def stay(_):
        return None, {"looked": True}

    stayed = run_strategy(scene, strategy("tabgrasp"), final_goal=stay)
    assert stayed.pop("looked") is True
    assert stayed["tip_error"] == pytest.approx(plain["tip_error"], abs=1e-12)
    assert stayed["path_length_m"] == pytest.approx(plain["path_length_m"], abs=1e-12)
    shift = np.array([0.002, 0.0, 0.0])  # a later estimate 2 mm to the side

    def move(now):
        return now.pp + shift, {}

    moved = run_strategy(scene, strategy("tabgrasp"), final_goal=move, keep_path=True)
    assert np.linalg.norm(scene.gripper_tip - (scene.pp + shift)) < 4e-4
    assert moved["tip_error"] > 1.5e-3 and not moved["success"]
    np.testing.assert_allclose(moved["executed_path"][-1], scene.pp + shift, atol=1e-12)
    with pytest.raises(ValueError, match="finite"):
        run_strategy(scene, strategy("tabgrasp"), final_goal=lambda now: (np.full(3, np.nan), {}))


@pytest.mark.slow
def test_a_long_final_correction_is_planned_and_ends_on_the_corrected_goal(scene):
    # Truth: the simulated tip at the end, against the true p_p the hook corrects to. The
    # run plans on a detection 3 mm to the side; the hook then hands over the truth.
    truth = scene.keypoints[scene.target_cable]
    off = truth + np.array([0.003, 0.0, 0.0])
    first = GoalEstimate(True, off, *goals_of(scene, off), 0.0)
    corrected = GoalEstimate(True, truth, *goals_of(scene, truth), 0.0)

    def correct(now):
        now.use(corrected)
        return now.pp, {}

    runs = {}
    for label, above in (("straight", None), ("planned", 0.001), ("short", 0.005)):
        seen = SceneWithGoals(scene, first)
        runs[label] = run_strategy(
            seen, strategy("tabgrasp"), final_goal=correct, plan_correction_above=above
        )
        assert np.linalg.norm(scene.gripper_tip - scene.pp) < 4e-4
    assert runs["planned"]["final_correction_planned"]
    assert not runs["straight"]["final_correction_planned"]
    assert not runs["short"]["final_correction_planned"]  # 3 mm is below its 5 mm
    assert runs["planned"]["expansions"] > runs["straight"]["expansions"]  # one more plan
    assert runs["short"]["expansions"] == runs["straight"]["expansions"]

    def elsewhere(now):  # a goal the scene does not plan to: moved to straight
        return now.pp + np.array([0.002, 0.0, 0.0]), {}

    seen = SceneWithGoals(scene, first)
    moved = run_strategy(
        seen, strategy("tabgrasp"), final_goal=elsewhere, plan_correction_above=0.0
    )
    assert not moved["final_correction_planned"]


def test_scene_with_goals_takes_a_later_estimate(scene):
    truth = scene.keypoints[scene.target_cable]
    first = GoalEstimate(True, truth, *goals_of(scene, truth), 0.0)
    seen = SceneWithGoals(scene, first)
    later_points = truth + np.array([0.0, 0.001, 0.0])
    later = GoalEstimate(True, later_points, *goals_of(scene, later_points), 0.0, 2)
    seen.use(later)
    assert seen.estimate is later and seen.truth is scene
    np.testing.assert_allclose(seen.pp, scene.pp + [0.0, 0.001, 0.0], atol=1e-12)
    np.testing.assert_allclose(seen.keypoints[scene.target_cable], later_points)
    with pytest.raises(ValueError, match="found"):
        seen.use(GoalEstimate(False, *([np.nan] * 4)))
    np.testing.assert_allclose(seen.pp, later.pp)  # a refused estimate changes nothing
    import copy

    assert copy.copy(seen).pp is seen.pp  # no endless __getattr__ before __init__


def _robot_at_the_target(scene):
    """The loop's cameras over ``scene``, the gripper rendered in every look (so a first look
    at p0 sees what a final look sees), and the target's hinge."""
    robot = SimulatedRobot(scene, appearance=loop_appearance(scene), show_gripper=True)
    return robot.capture, port_hinge(scene, scene.target_port)


@pytest.mark.slow
@pytest.mark.skipif(torchvision is None, reason="needs torch + torchvision")
def test_looking_again_at_an_unchanged_scene_changes_nothing(scene):
    # Truth: the same views twice triangulate to the same points (least squares over
    # duplicated rows has the same solution), so the merge must give the first look back.
    from tabgrasp.planning.goals import DetectedGoals

    one_pose = LookConfig()  # the first look from one pose, the final look from that pose
    goals = DetectedGoals(first=one_pose, final_poses=[(0.0, one_pose.height)])
    scene.reset()  # the gripper back at p0 (other tests of the module move it)
    capture, hinge = _robot_at_the_target(scene)
    first = goals.first_look(capture, hinge, GoalRule.from_config(scene.config))
    assert first.found, "the test scene's target should be found from one pose"
    again, merged = goals.final_look(capture, hinge, first, GoalRule.from_config(scene.config))
    assert merged and again.found and again.poses == first.poses + 1
    assert len(again.look.views) == len(first.look.views) + 2
    np.testing.assert_allclose(again.keypoints, first.keypoints, atol=1e-6)
    np.testing.assert_allclose(
        _keypoint_error_m(again, scene), _keypoint_error_m(first, scene), atol=1e-6
    )
    assert again.seconds > first.seconds
    with pytest.raises(ValueError, match="found"):
        goals.final_look(
            capture, hinge, GoalEstimate(False, *([np.nan] * 4)), GoalRule.from_config(scene.config)
        )


@pytest.mark.slow
@pytest.mark.skipif(torchvision is None, reason="needs torch + torchvision")
def test_the_final_look_takes_every_pose_it_is_given(scene):
    from tabgrasp.perception.pulltab.look import look_and_detect
    from tabgrasp.planning.goals import DetectedGoals

    config = LookConfig()
    goals = DetectedGoals(first=config)  # the final look from FINAL_LOOK_POSES
    scene.reset()
    capture, hinge = _robot_at_the_target(scene)
    first = goals.first_look(capture, hinge, GoalRule.from_config(scene.config))
    again, merged = goals.final_look(capture, hinge, first, GoalRule.from_config(scene.config))
    assert merged and again.poses == first.poses + 2
    views = again.look.views
    assert len(views) == len(first.look.views) + 4
    # Truth: the gantry only translates, so each final pair's cameras are the first pair's
    # moved by the pose's offset (sideways along x, the height along z; both 3 cm up here).
    first_centres = np.array([v.camera.T_world_camera[:3, 3] for v in first.look.views])
    for index, (sideways, height) in enumerate(FINAL_LOOK_POSES):
        pair = views[len(first.look.views) + 2 * index :][:2]
        centres = np.array([v.camera.T_world_camera[:3, 3] for v in pair])
        shift = [sideways, 0.0, height - config.height]
        np.testing.assert_allclose(centres - first_centres, [shift, shift], atol=1e-9)

    # Bad poses are refused before anything is rendered.
    def no_capture(pose):
        raise AssertionError("rendered before the poses were checked")

    for bad in [(), [(0.0,)], [(0.0, 0.5)], [(np.nan, 0.03)], [(0.0, 0.03)] * 17, "ab"]:
        with pytest.raises(ValueError, match="offsets"):
            DetectedGoals(final_poses=bad)
        with pytest.raises(ValueError, match="offsets"):
            look_and_detect(no_capture, hinge, config, goals.models, offsets=bad)


@pytest.mark.slow
@pytest.mark.skipif(torchvision is None, reason="needs torch + torchvision")
def test_a_final_look_run_records_what_the_look_changed(detected_records):
    record = detected_records["tabgrasp"]
    assert record["goals_found"], "the test scene's target should be found"
    assert record["plan_status"] == "found"
    final_k5 = record["final_look_k5_error_mm"]
    # Both sideways poses are always taken (the earlier rule's count depended on confidence).
    assert final_k5 < 5.0 and record["final_look_poses"] == len(FINAL_LOOK_POSES) == 2
    # The gripper ends on the final estimate's p_p: its distance to the true p_p is the final
    # k5 error, up to the servo's lag (under 0.2 mm over the 400 scenes of RESULTS.md).
    assert abs(record["tip_error"] * 1e3 - final_k5) < 0.3
