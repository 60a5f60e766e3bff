"""Planning on detected pull tab goals (tabgrasp.bench.goals, ``--goals detected``).

Truths: the scene's own goal rule (Scene.pp / Scene.pf from the simulator's key points) and
the success check on the simulated state, which must keep measuring against the true p_p.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tabgrasp.bench.goals import GoalEstimate, SceneWithGoals, goals_from_keypoints
from tabgrasp.bench.planning import FINAL_LOOK_POSES, run_planning, run_scene, scene_seed
from tabgrasp.planning.loop import run_strategy
from tabgrasp.planning.strategies import strategy
from tabgrasp.sim import SceneConfig, make_scene

try:  # before any render (see load_pulltab_models); the model tests skip without torch
    import torchvision  # noqa: F401
except ImportError:
    torchvision = None

PARAMETRIC = SceneConfig(tab_model="parametric")
BENCH_SEED = 4242  # tabgrasp.bench.scene_seed keys: never a training scene


@pytest.fixture(scope="module")
def scene():
    return make_scene(scene_seed(BENCH_SEED, 1), PARAMETRIC)


def test_goals_from_true_keypoints_are_the_scenes_goals(scene):
    pp, pf = goals_from_keypoints(scene.keypoints[scene.target_cable], scene.config.pregrasp_drop)
    np.testing.assert_allclose(pp, scene.pp, atol=1e-12)
    np.testing.assert_allclose(pf, scene.pf, atol=1e-12)
    with pytest.raises(ValueError, match=r"\(5, 3\)"):
        goals_from_keypoints(np.zeros((4, 3)), 0.012)


def test_scene_with_goals_plans_on_the_estimate_and_is_judged_on_the_truth(scene):
    shift = np.array([0.0, 0.0, 0.002])  # a detection 2 mm too high
    keypoints = scene.keypoints[scene.target_cable] + shift
    pp, pf = goals_from_keypoints(keypoints, scene.config.pregrasp_drop)
    estimate = GoalEstimate(True, keypoints, pp, pf, np.full(5, 0.002), 0.0)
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
        SceneWithGoals(scene, GoalEstimate(False, *([np.nan] * 5)))


def test_detected_goals_need_parametric_tabs():
    with pytest.raises(ValueError, match="parametric"):
        run_planning(1, 0, ["paper"], goals="detected", progress=False)
    with pytest.raises(ValueError, match="parametric"):
        run_planning(1, 0, ["paper"], goals="detected-two-poses", progress=False)
    with pytest.raises(ValueError, match="goals"):
        run_planning(1, 0, ["paper"], config=PARAMETRIC, goals="seen", progress=False)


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
def test_two_pose_goals_look_from_the_second_height_too():
    from tabgrasp.bench.planning import (
        PLANNED_CORRECTION_ABOVE,
        SECOND_LOOK_BELOW,
        SECOND_LOOK_HEIGHT,
        _goal_looks_record,
        _goal_source,
    )

    assert _goal_source("detected").config.extra_heights == ()
    assert _goal_source("detected-two-poses").config.extra_heights == (SECOND_LOOK_HEIGHT,)
    assert _goal_source("detected-two-poses").config.second_look_below is None
    unsure_only = _goal_source("detected-second-look").config
    assert unsure_only.extra_heights == (SECOND_LOOK_HEIGHT,)
    assert unsure_only.second_look_below == SECOND_LOOK_BELOW
    assert _goal_source("truth") is None
    # The planning summary says which looks a detected-goal run took.
    assert _goal_looks_record("detected-second-look") == {
        "extra_heights_m": [SECOND_LOOK_HEIGHT],
        "second_look_below": SECOND_LOOK_BELOW,
        "final_look": False,
        "planned_correction_above_m": None,
        "final_look_poses_m": None,
        "final_look_second_look": False,
        "detection": dataclasses.asdict(_goal_source("detected-second-look").config.detection),
    }
    final = _goal_looks_record("detected-final-look")
    # the record states the default settings: every detected mode must detect with them
    from tabgrasp.bench.planning import GOAL_SOURCES
    from tabgrasp.perception import DetectionConfig

    for mode in GOAL_SOURCES:
        if mode != "truth":
            assert _goal_source(mode).config.detection == DetectionConfig()
            assert _goal_looks_record(mode)["detection"] == dataclasses.asdict(DetectionConfig())
    assert final["final_look"] and final["second_look_below"] == SECOND_LOOK_BELOW
    assert final["planned_correction_above_m"] == PLANNED_CORRECTION_ABOVE
    # The record says what the source does: the two sideways poses, no higher second look.
    source = _goal_source("detected-final-look")
    assert final["final_look_poses_m"] == [list(p) for p in source.final_poses]
    assert source.final_poses == FINAL_LOOK_POSES == ((-0.01, 0.03), (0.01, 0.03))
    assert not final["final_look_second_look"]
    assert _goal_looks_record("truth") is None


@pytest.mark.skipif(torchvision is None, reason="needs torch + torchvision")
def test_a_scene_planned_on_detected_goals_records_the_detection():
    seed = scene_seed(BENCH_SEED, 1)
    (record,) = run_scene(seed, ["paper"], PARAMETRIC, goals="detected")
    assert record["goals_found"] in (True, False)
    assert record["goal_poses"] == 1  # one rig pose in this mode
    if record["goals_found"]:
        # The shipped detector's p95 is under 3 mm on held-out scenes (RESULTS.md section 4).
        errors = np.array(record["keypoint_error_mm"])
        assert np.all(errors < 5.0)
        # Judged against the true p_p: the tip error is at least the k5 error less the servo's.
        if record["plan_status"] == "found":
            assert record["tip_error"] * 1e3 > errors[4] - 0.3
    else:
        assert record["reason"] == "tab_not_found"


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


def test_a_long_final_correction_is_planned_and_ends_on_the_corrected_goal(scene):
    # Truth: the simulated tip at the end, against the true p_p the hook corrects to. The
    # run plans on a detection 3 mm to the side; the hook then hands over the truth.
    drop = scene.config.pregrasp_drop
    truth = scene.keypoints[scene.target_cable]
    off = truth + np.array([0.003, 0.0, 0.0])
    first = GoalEstimate(True, off, *goals_from_keypoints(off, drop), np.full(5, 0.003), 0.0)
    corrected = GoalEstimate(True, truth, *goals_from_keypoints(truth, drop), np.zeros(5), 0.0)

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
    drop = scene.config.pregrasp_drop
    truth = scene.keypoints[scene.target_cable]
    first = GoalEstimate(True, truth, *goals_from_keypoints(truth, drop), np.zeros(5), 0.0)
    seen = SceneWithGoals(scene, first)
    later_points = truth + np.array([0.0, 0.001, 0.0])
    later = GoalEstimate(
        True, later_points, *goals_from_keypoints(later_points, drop), np.full(5, 0.001), 0.0, 2
    )
    seen.use(later)
    assert seen.estimate is later and seen.truth is scene
    np.testing.assert_allclose(seen.pp, scene.pp + [0.0, 0.001, 0.0], atol=1e-12)
    np.testing.assert_allclose(seen.keypoints[scene.target_cable], later_points)
    with pytest.raises(ValueError, match="found"):
        seen.use(GoalEstimate(False, *([np.nan] * 5)))
    np.testing.assert_allclose(seen.pp, later.pp)  # a refused estimate changes nothing
    import copy

    assert copy.copy(seen).pp is seen.pp  # no endless __getattr__ before __init__


@pytest.mark.skipif(torchvision is None, reason="needs torch + torchvision")
def test_looking_again_at_an_unchanged_scene_changes_nothing(scene):
    # Truth: the same views twice triangulate to the same points (least squares over
    # duplicated rows has the same solution), so the merge must give the first look back.
    from tabgrasp.bench.goals import detect_goals, look_again
    from tabgrasp.bench.pulltabs import PullTabBenchConfig
    from tabgrasp.perception import load_pulltab_models

    models = load_pulltab_models()
    scene.reset()  # the gripper back at p0 (other tests of the module move it)
    # The final look renders the gripper; the first look here does too, so both see the
    # same images.
    first = detect_goals(scene, models, PullTabBenchConfig(show_gripper=True))
    assert first.found, "the test scene's target should be found from one pose"
    again, merged = look_again(scene, models, first)
    assert merged and again.found and again.poses == first.poses + 1
    assert len(again.look.views) == len(first.look.views) + 2
    np.testing.assert_allclose(again.keypoints, first.keypoints, atol=1e-6)
    np.testing.assert_allclose(again.keypoint_error_m, first.keypoint_error_m, atol=1e-6)
    assert again.seconds > first.seconds
    with pytest.raises(ValueError, match="found"):
        look_again(scene, models, GoalEstimate(False, *([np.nan] * 5)))


@pytest.mark.skipif(torchvision is None, reason="needs torch + torchvision")
def test_the_final_look_takes_the_higher_pose_as_the_first_look_does(scene):
    from tabgrasp.bench.goals import detect_goals, look_again
    from tabgrasp.bench.pulltabs import PullTabBenchConfig
    from tabgrasp.perception import load_pulltab_models

    models = load_pulltab_models()
    scene.reset()
    always = PullTabBenchConfig(extra_heights=(0.02,), show_gripper=True)  # the higher pair too
    first = detect_goals(scene, models, always)
    assert first.found and first.poses == 2
    again, merged = look_again(scene, models, first, always)
    assert merged and again.poses == first.poses + 2
    assert len(again.look.views) == len(first.look.views) + 4
    # Truth as in the unchanged-scene test: the same views twice give the first look back.
    np.testing.assert_allclose(again.keypoints, first.keypoints, atol=1e-6)
    alone, _ = look_again(scene, models, first, always, second_look=False)
    assert alone.poses == first.poses + 1
    assert len(alone.look.views) == len(first.look.views) + 2


@pytest.mark.skipif(torchvision is None, reason="needs torch + torchvision")
def test_the_final_look_takes_every_pose_it_is_given(scene):
    from tabgrasp.bench.goals import detect_goals, look_again
    from tabgrasp.bench.pulltabs import PullTabBenchConfig
    from tabgrasp.perception import load_pulltab_models

    models = load_pulltab_models()
    scene.reset()
    config = PullTabBenchConfig(show_gripper=True)
    first = detect_goals(scene, models, config)
    again, merged = look_again(scene, models, first, config, poses=FINAL_LOOK_POSES)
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
    for bad in [(), [(0.0,)], [(0.0, 0.5)], [(np.nan, 0.03)], [(0.0, 0.03)] * 17, "ab"]:
        with pytest.raises(ValueError, match="offsets"):
            look_again(scene, models, first, config, poses=bad)


@pytest.mark.skipif(torchvision is None, reason="needs torch + torchvision")
def test_a_final_look_run_records_what_the_look_changed():
    seed = scene_seed(BENCH_SEED, 1)
    (record,) = run_scene(seed, ["tabgrasp"], PARAMETRIC, goals="detected-final-look")
    assert record["goals_found"], "the test scene's target should be found"
    assert record["plan_status"] == "found"
    final_k5 = record["final_look_k5_error_mm"]
    # Both sideways poses are always taken (the earlier rule's count depended on confidence).
    assert final_k5 < 5.0 and record["final_look_poses"] == len(FINAL_LOOK_POSES) == 2
    # The gripper ends on the final estimate's p_p: its distance to the true p_p is the final
    # k5 error, up to the servo's lag (under 0.2 mm over the 400 scenes of RESULTS.md).
    assert abs(record["tip_error"] * 1e3 - final_k5) < 0.3
