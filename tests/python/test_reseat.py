"""The reseat task: latches against the forces they are built to, jaws, stages, harm.

Truths: the configured extraction, connector and cage forces (a module must move exactly
when the applied force crosses them), the end stop, and scenes built so that the answer is
known (no obstacle cable at all; an obstacle cable placed between the open jaws).
"""

from __future__ import annotations

import numpy as np
import pytest

from tabgrasp.planning.loop import run_strategy
from tabgrasp.planning.strategies import strategy
from tabgrasp.sim import SceneConfig, make_scene
from tabgrasp.sim.reseat import STAGES, run_reseat
from tabgrasp.sim.reseat_config import ReseatConfig

RESEAT = ReseatConfig()


@pytest.fixture(scope="module")
def scene():
    return make_scene(0, SceneConfig(reseat=RESEAT))


def _push_module(scene, force_out: float, seconds: float) -> None:
    """Apply ``force_out`` (N, positive: out of the port, -y) to the target module."""
    body = scene.model.body(f"module{scene.target_cable}_body").id
    scene.data.xfrc_applied[body, :3] = [0.0, -force_out, 0.0]
    scene.wait(seconds)
    scene.data.xfrc_applied[body, :3] = 0.0


def test_seated_module_holds_below_the_extraction_force_and_breaks_away_above(scene):
    scene.reset()
    target = scene.target_cable
    _push_module(scene, 0.6 * RESEAT.extraction_force, 0.3)
    assert scene.module_out()[target] < 5e-5
    assert scene.module_latched()[target]
    _push_module(scene, -0.6 * RESEAT.extraction_force, 0.3)  # pushed in: the seat holds
    assert abs(scene.module_out()[target]) < 5e-5
    _push_module(scene, 1.5 * RESEAT.extraction_force, 0.5)
    out = scene.module_out()[target]
    assert not scene.module_latched()[target]
    # out, and the stop holds (a 30 N pull presses the 20 g body 0.5 mm into the stop)
    assert RESEAT.connector_travel < out <= RESEAT.end_stop + 1e-3
    others = np.delete(scene.module_out(), target)
    assert np.abs(others).max() < 1e-4  # nothing else moved


def test_connector_resists_and_reinsertion_latches(scene):
    scene.reset()
    target = scene.target_cable
    _push_module(scene, 1.5 * RESEAT.extraction_force, 0.4)
    assert scene.module_out()[target] > 2.0 * RESEAT.connector_travel
    assert not scene.module_latched()[target]
    # at rest halfway into the connector travel (a free 20 g module pushed over centimetres
    # would arrive with momentum; the gripper drives it slowly)
    address = scene.model.joint(f"module{target}_slide").qposadr[0]
    scene.data.qpos[address] = 0.5 * RESEAT.connector_travel
    scene.data.qvel[scene.model.joint(f"module{target}_slide").dofadr[0]] = 0.0
    between = 0.5 * (RESEAT.cage_friction + RESEAT.connector_force)
    for direction in (-1.0, 1.0):  # neither in nor out below the connector force
        _push_module(scene, direction * between, 0.3)
        assert abs(scene.module_out()[target] - 0.5 * RESEAT.connector_travel) < 5e-5
    assert not scene.module_latched()[target]
    _push_module(scene, -1.3 * RESEAT.connector_force, 0.4)
    assert scene.module_out()[target] <= RESEAT.seated_tolerance
    assert scene.module_latched()[target]
    _push_module(scene, 0.6 * RESEAT.extraction_force, 0.3)  # latched again: it holds
    assert scene.module_out()[target] <= RESEAT.seated_tolerance
    assert scene.module_latched()[target]


def test_reseat_model_leaves_the_planning_scene_alone():
    """The same seed without ``reseat`` has no module joints and no jaws."""
    plain = make_scene(0)
    with_task = make_scene(0, SceneConfig(reseat=RESEAT))
    assert plain.model.neq + plain.n_cables == with_task.model.neq
    assert plain.model.nu + 3 == with_task.model.nu
    with pytest.raises(ValueError, match="no jaws"):
        plain.command_jaws(grip="close")
    assert plain.module_latched().all() and not plain.module_out().any()


def test_trial_without_obstacle_cables_passes_every_stage():
    scene = make_scene(1, SceneConfig(n_occupied=1, reseat=RESEAT))
    record = run_strategy(scene, strategy("straight"), keep_path=True)
    outcome = run_reseat(scene, scene.evaluate(), record["executed_path"])
    assert outcome.stages == dict.fromkeys(STAGES, True), outcome
    assert outcome.success and outcome.first_failure is None
    assert outcome.module_max_out_m >= RESEAT.pull_distance
    assert outcome.module_max_out_m <= RESEAT.end_stop
    assert outcome.module_final_out_m <= RESEAT.seated_tolerance and outcome.latched_final
    # the module moved against the latch: the pull needed at least its extraction force
    # less the servo's share through the tab's friction (measured on the servo)
    assert outcome.pull_force_n > RESEAT.cage_friction
    record_fields = outcome.to_dict()
    assert record_fields["stage_reseated"] and "reseat_first_failure" in record_fields


def test_a_grip_too_weak_to_pull_neither_disconnects_nor_reseats():
    """6 N per pad hold 12 N along the tab, below the 20 N the latch needs: the pads slip,
    the module stays seated, and a seated module is not 'reseated'."""
    weak = RESEAT.replace(grip_force=6.0)
    scene = make_scene(1, SceneConfig(n_occupied=1, reseat=weak))
    record = run_strategy(scene, strategy("straight"), keep_path=True)
    outcome = run_reseat(scene, scene.evaluate(), record["executed_path"])
    assert outcome.stages["grasped"]
    assert outcome.module_max_out_m < RESEAT.connector_travel
    assert not outcome.stages["disconnected"] and not outcome.stages["reseated"]
    assert outcome.first_failure == "disconnected"


def test_cable_between_the_jaws_is_pinched():
    """Open jaws placed astride an obstacle cable (6 mm beside the box centre, at the pads'
    height): closing them catches it, and the trial says so."""
    scene = make_scene(2, SceneConfig(n_occupied=2, reseat=RESEAT))
    scene.reset()
    obstacle = 1 - scene.target_cable
    points = scene.cable_points()[obstacle]
    middle = points[len(points) // 2]
    lift = 0.010
    pad_offset = RESEAT.pad_setback + 0.5 * RESEAT.pad_size[1]
    tip = middle + np.array([-0.006, pad_offset, -lift])
    scene.place_gripper(tip)
    flat_tab = np.tile(middle, (5, 1))  # the robot's key points: the tab line at the cable
    flat_tab[:2, 1] += 0.01  # a hinge behind the front corners, as on a tab
    outcome = run_reseat(scene, scene.evaluate(), tip[None], pf=tip, keypoints=flat_tab)
    assert obstacle in outcome.pinched_cables
    assert not outcome.stages["no_harm"]
    assert f"pinched:cable{obstacle}" in outcome.harm_events
    assert not outcome.stages["grasped"]  # the pads met the cable, not the target's tab


def test_bad_input_is_refused(scene):
    with pytest.raises(ValueError):
        ReseatConfig(pull_distance=0.02)  # beyond the end stop
    with pytest.raises(ValueError):
        ReseatConfig(grip_force=float("nan"))
    with pytest.raises(ValueError):
        ReseatConfig(max_pull_force=10.0)  # below the extraction force
    with pytest.raises(ValueError):
        SceneConfig(reseat="yes")
    with pytest.raises(ValueError):
        scene.command_jaws(grip="squeeze")
    with pytest.raises(ValueError):
        scene.command_jaws(lift=1.0)
    with pytest.raises(ValueError):
        run_reseat(make_scene(0), None, np.zeros((1, 3)))
    with pytest.raises(ValueError):
        run_reseat(scene, scene.evaluate(), np.full((2, 3), np.nan))


def test_video_has_a_frame_per_tick_of_sim_time(tmp_path):
    import imageio.v2 as imageio

    from tabgrasp.sim.video import TrialVideo

    scene = make_scene(1, SceneConfig(n_occupied=1, reseat=RESEAT))
    scene.reset()
    fps = 20.0
    with TrialVideo(scene, tmp_path / "trial.gif", fps=fps, size=(64, 48)) as video:
        scene.move_gripper(scene.p0[None] + [[0.0, 0.0, 0.005]], hold_time=0.2)
    seconds = scene._steps * scene.model.opt.timestep
    # frame k at the first step at or after k / fps (k = 0: the first step)
    assert video.frames == int(np.floor(seconds * fps + 1e-6)) + 1
    frames = imageio.mimread(tmp_path / "trial.gif")
    assert len(frames) == video.frames and frames[0].shape[:2] == (48, 64)
    assert scene.step_observer is None
    with pytest.raises(ValueError, match="mp4 or .gif"):
        TrialVideo(scene, tmp_path / "trial.avi")


def test_goal_error_moves_every_goal_by_the_same_offset():
    from tabgrasp.bench.reseat import _goals_with_error, goal_offset

    offset = goal_offset(7, 0.002)
    assert np.linalg.norm(offset) == pytest.approx(0.002)
    assert np.array_equal(offset, goal_offset(7, 0.002))  # the same seed, the same error
    assert not np.array_equal(offset, goal_offset(8, 0.002))
    scene = make_scene(1, SceneConfig(n_occupied=1, reseat=RESEAT))
    planned, estimate = _goals_with_error(scene, offset)
    assert np.allclose(planned.pp - scene.pp, offset) and np.allclose(planned.pf - scene.pf, offset)
    assert np.allclose(
        planned.keypoints[scene.target_cable] - scene.keypoints[scene.target_cable], offset
    )
    assert _goals_with_error(scene, np.zeros(3)) == (scene, None)


@pytest.mark.slow
def test_bench_reseat_writes_rows_funnel_and_resumes(tmp_path):
    import json

    from tabgrasp.bench.reseat import run_reseat_bench
    from tabgrasp.bench.runner import read_rows

    config = SceneConfig(n_occupied=1)
    summary = run_reseat_bench(2, 3, ["straight"], config=config, out=tmp_path, progress=False)
    rows = read_rows(tmp_path / "scenes.jsonl")
    assert len(rows) == 2 and (tmp_path / "funnel.png").stat().st_size > 0
    row = summary["planners"]["straight"]
    funnel = [row["funnel"][stage]["reached"] for stage in STAGES]
    assert funnel == sorted(funnel, reverse=True)  # a funnel only narrows
    assert row["successes"] == sum(r["reseat_success"] for r in rows) <= row["job_done"]
    assert summary["run"]["reseat"]["pull_distance"] == RESEAT.pull_distance
    again = run_reseat_bench(
        2, 3, ["straight"], config=config, out=tmp_path, progress=False, resume=True
    )
    assert len(read_rows(tmp_path / "scenes.jsonl")) == 2  # nothing run twice
    assert again["planners"]["straight"]["funnel"] == row["funnel"]
    assert json.loads((tmp_path / "summary.json").read_text())["stages"] == list(STAGES)


def test_pregrasp_stage_is_the_papers_check_without_harm():
    """Under 'faithful' a bent target cable makes the pre-grasp outcome 'harm'; the reseat's
    first stage is the paper's check alone (harm is judged once, on obstacles, by no_harm)."""
    from tabgrasp.sim.outcome import Outcome

    scene = make_scene(1, SceneConfig(n_occupied=1, reseat=RESEAT))
    record = run_strategy(scene, strategy("straight"), keep_path=True)
    outcome = scene.evaluate()
    fields = {k: getattr(outcome, k) for k in Outcome.__dataclass_fields__}
    harmed = Outcome(**{**fields, "success": False, "reason": "harm", "harm": True})
    trial = run_reseat(scene, harmed, record["executed_path"])
    assert trial.stages["reached_pregrasp"] and trial.success
