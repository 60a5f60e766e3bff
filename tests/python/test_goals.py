"""Planning on detected pull tab goals (tabgrasp.bench.goals, ``--goals detected``).

Truths: the scene's own goal rule (Scene.pp / Scene.pf from the simulator's key points) and
the success check on the simulated state, which must keep measuring against the true p_p.
"""

from __future__ import annotations

import numpy as np
import pytest

from tabgrasp.bench.goals import GoalEstimate, SceneWithGoals, goals_from_keypoints
from tabgrasp.bench.planning import run_planning, run_scene, scene_seed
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


@pytest.mark.skipif(torchvision is None, reason="needs torch + torchvision")
def test_two_pose_goals_look_from_the_second_height_too():
    from tabgrasp.bench.planning import (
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
    }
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
