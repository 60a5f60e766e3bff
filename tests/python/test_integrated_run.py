"""``tabgrasp run``: the integrated job's records, summary and files.

Truths: the funnel's own definition (each stage counts the trials that passed it and every
stage before), checked on hand-made records; one scene end to end through the CLI.
"""

from __future__ import annotations

import json

import pytest

from tabgrasp.bench.integrated import INTEGRATED_STAGES, _failed_record, summarize_integrated
from tabgrasp.cli import main
from tabgrasp.sim.reseat import STAGES

try:  # before any render (see load_pulltab_models); the model tests skip without torch
    import torchvision  # noqa: F401
except ImportError:
    torchvision = None


def _passed(seed: int, port: int) -> dict:
    record = _failed_record("tabgrasp", "success", seed)
    record.update({f"stage_{stage}": True for stage in STAGES}, stage_tab_found=True)
    record.update(success=True, reseat_success=True, reseat_first_failure=None)
    record.update(target_port=port, target_chosen_right=True, hinge_error_mm=0.2)
    record.update(first_look_error_mm=[0.5] * 5, final_error_mm=[0.4] * 5, pp_error_mm=0.3)
    record["timings_s"] = {"first_look": 1.0, "reseat": 2.0}
    return record


def test_the_funnel_puts_the_tab_first_and_counts_each_stage_cumulatively():
    lost = _failed_record("tabgrasp", "tab_not_found", 1)
    lost["target_port"] = 4
    records = [_passed(0, 3), lost, _passed(2, 4)]
    row = summarize_integrated(records, "tabgrasp")["planners"]["tabgrasp"]
    assert list(row["funnel"]) == list(INTEGRATED_STAGES)
    assert [row["funnel"][s]["reached"] for s in INTEGRATED_STAGES] == [2] * len(INTEGRATED_STAGES)
    assert row["successes"] == 2 and row["target_chosen_right"]["count"] == 2
    low, high = row["target_chosen_right"]["wilson_95"]
    assert low < 2 / 3 < high
    assert row["errors_mm"]["final_k5"]["median"] == pytest.approx(0.4)
    assert row["median_stage_time_s"]["reseat"]["median"] == pytest.approx(2.0)
    assert row["success_per_port"] == {"3": 1.0, "4": 0.5}


@pytest.mark.slow
@pytest.mark.skipif(torchvision is None, reason="the pull tab models need torch")
def test_tabgrasp_run_writes_the_records_the_summary_and_the_funnel(tmp_path):
    assert (
        main(["run", "--scenes", "1", "--seed", "0", "--out", str(tmp_path), "--no-progress"]) == 0
    )
    for name in ("rig.json", "rig.errors.json", "scenes.jsonl", "summary.json", "funnel.png"):
        assert (tmp_path / name).exists(), name
    (record,) = [json.loads(line) for line in (tmp_path / "scenes.jsonl").read_text().splitlines()]
    assert record["stage_tab_found"] and record["hinge_error_mm"] < 0.5
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stages"] == list(INTEGRATED_STAGES)


def test_target_choice_with_nothing_observed_is_not_right():
    """A scan that traced no cable chose nothing (select_target_cable refuses empty clouds:
    the run once died here)."""
    import numpy as np

    from tabgrasp.bench.integrated import target_chosen_right

    k5 = np.array([0.0, -0.05, 0.01])
    assert target_chosen_right(None, k5, 0) is False
    assert target_chosen_right(([], []), k5, 0) is False
    near = np.array([[0.0, -0.05, 0.0], [0.0, -0.04, 0.0]])
    far = near + [0.05, 0.0, 0.0]
    assert target_chosen_right(([far, near], [3, 5]), k5, 5) is True
    assert target_chosen_right(([far, near], [3, 5]), k5, 3) is False


def test_truth_input_names_are_checked():
    from tabgrasp.bench.truth_inputs import check_truth_inputs

    assert check_truth_inputs(["keypoints", "cables", "keypoints"]) == ("cables", "keypoints")
    with pytest.raises(ValueError, match="truth inputs"):
        check_truth_inputs(["switch"])


def test_the_true_rig_projects_like_the_simulated_cameras():
    import numpy as np

    from tabgrasp.camera import Camera
    from tabgrasp.rig import StereoRig, gantry_pose
    from tabgrasp.sim.calibration_run import true_rig
    from tabgrasp.sim.calibration_scene import Lens

    pose = gantry_pose(np.array([0.02, -0.03, 0.0]), 0.2, (0.0, 0.03))
    points = np.array([[0.02, -0.03, 0.0], [0.0, -0.06, 0.01], [0.05, -0.02, -0.01]])
    simulated = [
        Camera(Lens().K(StereoRig(), side), T, 640, 480)
        for side, T in enumerate(StereoRig().camera_poses(pose))
    ]
    for ours, theirs in zip(true_rig().pinhole_cameras(pose), simulated):
        np.testing.assert_allclose(ours.project(points), theirs.project(points), atol=1e-9)


@pytest.mark.slow
def test_with_every_input_true_the_run_is_the_reseat_benchmark():
    """Cameras, cables and key points all from the simulator: the integrated scene must give
    the reseat benchmark's stages on the same scene (truth goals, the scene's own start)."""
    from tabgrasp.bench.integrated import run_integrated_scene
    from tabgrasp.bench.planning import scene_seed
    from tabgrasp.bench.reseat import run_reseat_scene
    from tabgrasp.sim import SceneConfig
    from tabgrasp.sim.reseat_config import ReseatConfig

    config = SceneConfig(tab_model="parametric", reseat=ReseatConfig())
    seed = scene_seed(0, 1)
    truths = ("cameras", "cables", "keypoints")
    (ours,) = run_integrated_scene(seed, "unused.json", config, "local", "tabgrasp", truths)
    (reference,) = run_reseat_scene(seed, ["tabgrasp"], config)
    assert ours["target_chosen_right"] and ours["hinge_error_mm"] == 0.0
    assert ours["pp_error_mm"] < 1e-9 and ours["p0_error_mm"] < 1e-9
    stages = [key for key in reference if key.startswith("stage_")]
    assert stages and {k: ours[k] for k in stages} == {k: reference[k] for k in stages}
    assert ours["reseat_first_failure"] == reference["reseat_first_failure"]
    assert ours["success"] == reference["success"]


def test_a_resume_with_other_settings_is_refused(tmp_path):
    from tabgrasp.bench.integrated import _check_resumed_rows

    rows = tmp_path / "scenes.jsonl"
    row = {"index": 0, "truth_inputs": ["cables"], "rest_shape": "routing", "reason": "success"}
    rows.write_text(json.dumps(row) + "\n")
    _check_resumed_rows(rows, ("cables",), "routing")  # the same settings: fine
    with pytest.raises(ValueError, match="truth inputs"):
        _check_resumed_rows(rows, (), "routing")
    with pytest.raises(ValueError, match="rest shape"):
        _check_resumed_rows(rows, ("cables",), "straight")
