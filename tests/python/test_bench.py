"""The planning benchmark end to end on a handful of scenes, plus its statistics."""

import json

import numpy as np
import pytest

from tabgrasp.bench import run_planning, strategy, wilson_interval
from tabgrasp.bench.strategies import path_prefix
from tabgrasp.cli import main


def test_wilson_interval_closed_forms():
    z = 1.959963984540054
    low, high = wilson_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(z * z / (10 + z * z))
    low, high = wilson_interval(5, 10)
    assert (low + high) / 2 == pytest.approx(0.5)
    assert wilson_interval(926, 1000)[0] == pytest.approx(0.9085, abs=1e-3)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_strategy_names():
    assert strategy("paper").config.point_inflation == 0.0
    combined = strategy("paper+inflate+closed_loop")
    assert combined.closed_loop and combined.config.point_inflation > 0
    assert strategy("avoid").config.avoid_contact
    ours = strategy("tabgrasp+recover")
    assert ours.recoveries == 2 and ours.clear_above and ours.config.refuse_slide_under
    assert strategy("tabgrasp").recoveries == 0
    with pytest.raises(ValueError, match="unknown planner"):
        strategy("magic")
    with pytest.raises(ValueError, match="unknown improvement"):
        strategy("paper+magic")


def test_path_prefix_cuts_by_length():
    path = np.column_stack([np.linspace(0, 0.05, 51), np.zeros(51), np.zeros(51)])
    prefix, whole = path_prefix(path, 0.0105)
    assert not whole and prefix[-1, 0] == pytest.approx(0.011)
    assert path_prefix(path, 1.0)[1]


def test_short_run_writes_results_and_is_deterministic(tmp_path):
    planners = ["paper", "straight"]
    summary = run_planning(3, seed=7, planners=planners, workers=1, out=tmp_path, progress=False)
    records = [json.loads(line) for line in (tmp_path / "scenes.jsonl").read_text().splitlines()]
    assert len(records) == 6 and {r["planner"] for r in records} == set(planners)
    assert (tmp_path / "summary.png").stat().st_size > 0
    saved = json.loads((tmp_path / "summary.json").read_text())
    for name in planners:
        row = saved["planners"][name]
        mine = [r for r in records if r["planner"] == name]
        assert row["successes"] == sum(r["success"] for r in mine)
        assert sum(row["failures"].values()) == 3 - row["successes"]
        assert row["wilson_95"][0] <= row["success_rate"] <= row["wilson_95"][1]
    for record in records:
        # Outcomes come from the simulator: a success is within 1 mm with nothing above.
        if record["success"]:
            assert record["tip_error"] < 1e-3 and record["obstacles_above"] == []
    # The same seed gives the same outcomes (timings aside), also when run in two workers.
    run_planning(3, seed=7, planners=planners, workers=2, out=tmp_path / "again", progress=False)
    repeated = [
        json.loads(line) for line in (tmp_path / "again" / "scenes.jsonl").read_text().splitlines()
    ]

    def untimed(record):
        return {key: value for key, value in record.items() if "time" not in key}

    assert [untimed(r) for r in records] == [untimed(r) for r in repeated]
    assert summary["planners"]["paper"]["scenes"] == 3


def test_cli_bench_and_show(tmp_path, capsys):
    assert (
        main(
            [
                "bench",
                "planning",
                "--scenes",
                "2",
                "--planner",
                "tabgrasp",
                "--workers",
                "2",
                "--out",
                str(tmp_path / "run"),
                "--quiet",
            ]
        )
        == 0
    )
    assert (tmp_path / "run" / "summary.json").exists()
    assert (
        main(["show", "--seed", "3", "--planner", "paper", "--out", str(tmp_path / "scene.png")])
        == 0
    )
    assert (tmp_path / "scene.png").stat().st_size > 10_000
    assert main(["bench", "planning", "--scenes", "0", "--out", str(tmp_path / "x")]) == 2
    assert "n_scenes" in capsys.readouterr().err


def test_clear_above_goes_over_a_cable_and_pushes_it_down():
    from types import SimpleNamespace

    from tabgrasp import PlannerConfig
    from tabgrasp.bench.strategies import cables_above_goal, plan_over_cables

    pp = np.array([0.0, -0.05, -0.01])
    scene = SimpleNamespace(
        pp=pp,
        pf=pp + [0, 0.03, 0],
        gripper_size=np.array([0.01, 0.03, 0.006]),
        config=SimpleNamespace(cable_radius=0.001),
    )
    config = PlannerConfig(crop_offset=(0.0, -0.015, 0.01), point_inflation=0.001)
    # A cable over the rear of the goal footprint, 8 mm above the top face.
    cable = np.column_stack([np.linspace(-0.03, 0.03, 61), np.full(61, -0.07), np.full(61, -0.004)])
    assert len(cables_above_goal(cable, scene, config)) > 0
    start = pp + [0.0, -0.025, 0.02]
    plan = plan_over_cables(np.zeros((0, 3)), cable, start, scene, config)
    assert plan is not None and plan.found
    top_over_cable = cable[0, 2] + 0.001 + 0.003
    descent = plan.trajectory[plan.trajectory[:, 2] > top_over_cable]
    # The gripper reaches the pose above the goal higher than the cable, then comes straight down.
    np.testing.assert_allclose(plan.trajectory[-1], pp)
    assert np.allclose(plan.trajectory[-5:, :2], pp[:2])
    assert len(descent) > 0
    # The pose above the goal clears the cable: the gripper's bottom passes above it.
    assert plan.trajectory[:, 2].max() - 0.003 > cable[0, 2] + 0.001
    assert cables_above_goal(cable + [0, 0, -0.02], scene, config).size == 0
    assert plan_over_cables(np.zeros((0, 3)), cable + [0, 0, -0.02], start, scene, config) is None
