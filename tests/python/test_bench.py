"""The planning benchmark end to end on a handful of scenes, plus its statistics."""

import json
import re
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from tabgrasp.bench import TABGRASP_RECIPE, run_planning, strategy, wilson_interval
from tabgrasp.cli import main
from tabgrasp.planning.loop import path_prefix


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
    assert ours.recoveries == 2 and ours.config.clear_above and ours.config.refuse_slide_under
    assert strategy("tabgrasp").recoveries == 0
    assert strategy("tabgrasp").config.rear_margin > 0 and strategy("paper").config.rear_margin == 0
    # The shipped recipe is its named improvements over the paper.
    assert strategy(TABGRASP_RECIPE).config == strategy("tabgrasp").config
    with pytest.raises(ValueError, match="unknown planner"):
        strategy("magic")
    with pytest.raises(ValueError, match="unknown improvement"):
        strategy("paper+magic")


def test_path_prefix_cuts_by_length():
    path = np.column_stack([np.linspace(0, 0.05, 51), np.zeros(51), np.zeros(51)])
    prefix, whole = path_prefix(path, 0.0105)
    assert not whole and prefix[-1, 0] == pytest.approx(0.011)
    assert path_prefix(path, 1.0)[1]


@pytest.mark.slow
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
    # Pinned per scene (measured): the first scene of seed 7 ends with obstacle cables 2, 5, 6
    # and 8 over the gripper for both planners, the other two succeed.
    pinned = {
        (1041839916, "paper"): ("obstacle_above", [2, 5, 6, 8]),
        (1041839916, "straight"): ("obstacle_above", [2, 5, 6, 8]),
        (184785996, "paper"): ("success", []),
        (184785996, "straight"): ("success", []),
        (504589498, "paper"): ("success", []),
        (504589498, "straight"): ("success", []),
    }
    assert {(r["seed"], r["planner"]): (r["reason"], r["obstacles_above"]) for r in records} == (
        pinned
    )
    for record in records:
        # The success definition both ways: success exactly when the tip ends within 1 mm of
        # p_p with no obstacle cable above, the reason naming the first check that failed.
        within = record["tip_error"] < 1e-3
        clear = record["obstacles_above"] == []
        assert record["success"] == (record["reason"] == "success")
        assert record["success"] == (within and clear and record["physically_sane"])
        if record["reason"] == "tip_error":
            assert not within
        if record["reason"] == "obstacle_above":
            assert within and not clear
    # The same seed gives the same outcomes (timings aside), also when run in two workers.
    run_planning(3, seed=7, planners=planners, workers=2, out=tmp_path / "again", progress=False)
    repeated = [
        json.loads(line) for line in (tmp_path / "again" / "scenes.jsonl").read_text().splitlines()
    ]

    def untimed(record):
        return {key: value for key, value in record.items() if "time" not in key}

    assert [untimed(r) for r in records] == [untimed(r) for r in repeated]
    assert summary["planners"]["paper"]["scenes"] == 3
    assert saved["run"]["environment"]["cpu"]["model"]  # which machine gave these numbers


@pytest.mark.slow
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


PP = np.array([0.0, -0.05, -0.01])
BOX = np.array([0.01, 0.03, 0.006])
NOTHING = np.zeros((0, 3))


def _over_cables(cable, start, config, target=NOTHING):
    from tabgrasp.planning.pregrasp import plan_over_cables

    return plan_over_cables(
        target, cable, start, PP, BOX, config, cable_radius=0.001, final_goal=PP + [0, 0.03, 0]
    )


def _cable_along_x(y, z):
    return np.column_stack([np.linspace(-0.03, 0.03, 61), np.full(61, y), np.full(61, z)])


def test_clear_above_goes_over_a_cable_and_pushes_it_down():
    from tabgrasp import PlannerConfig

    config = PlannerConfig(point_inflation=0.001, clear_above=True)
    # A cable over the rear of the goal footprint, 8 mm above the top face.
    cable = _cable_along_x(-0.07, -0.004)
    start = PP + [0.0, -0.025, 0.02]
    plan = _over_cables(cable, start, config)
    assert plan is not None and plan.found
    top_over_cable = cable[0, 2] + 0.001 + 0.003
    descent = plan.trajectory[plan.trajectory[:, 2] > top_over_cable]
    # The gripper reaches the pose above the goal higher than the cable, then comes straight down.
    np.testing.assert_allclose(plan.trajectory[-1], PP)
    assert np.allclose(plan.trajectory[-5:, :2], PP[:2])
    assert len(descent) > 0
    # The pose above the goal clears the cable: the gripper's bottom passes above it.
    assert plan.trajectory[:, 2].max() - 0.003 > cable[0, 2] + 0.001
    assert _over_cables(cable + [0, 0, -0.02], start, config) is None
    # The recovery after arrival: the shipped planner's goal handling without a setback.
    scene = SimpleNamespace(
        pp=PP,
        pf=PP + [0, 0.03, 0],
        gripper_size=BOX,
        crop_center=PP + [0.0, -0.015, 0.01],
        crop_size=np.array([0.08, 0.04, 0.04]),
        config=SimpleNamespace(cable_radius=0.001),
    )
    ours = strategy("tabgrasp+recover")
    recovery = ours.plan_recovery(scene, NOTHING, cable, start)
    assert recovery.found and recovery.message.endswith(" 0 mm behind it")
    assert ours.plan_recovery(scene, NOTHING, cable + [0, 0, -0.02], start) is None


def test_push_under_descends_behind_a_cable_on_the_rear_edge_then_advances():
    from tabgrasp import PlannerConfig

    config = PlannerConfig(
        crop_offset=(0.0, -0.03, 0.02),
        crop_size=(0.08, 0.07, 0.06),
        point_inflation=0.001,
        clear_above=True,
        rear_margin=0.005,
    )
    assert strategy("paper+push_under").config.rear_margin == 0.005
    rear = PP[1] - 0.03
    # A cable along x, 1 mm inside the rear face, 8 mm above the top face: pushed down there
    # it rolls off the rear edge, so the descent must happen 4 mm further back (5 mm margin).
    cable = _cable_along_x(rear + 0.001, -0.004)
    start = PP + [0.0, -0.035, 0.02]
    plan = _over_cables(cable, start, config)
    assert plan is not None and plan.found
    bottom = PP - [0.0, 0.004, 0.0]
    trajectory = plan.trajectory
    np.testing.assert_allclose(trajectory[-1], PP)
    at_bottom = np.flatnonzero(np.all(np.abs(trajectory - bottom) < 1e-9, axis=1))
    assert at_bottom.size == 1
    descent, advance = trajectory[: at_bottom[0] + 1], trajectory[at_bottom[0] :]
    # Straight down at the setback from above the cable, then straight forward along +y.
    vertical = descent[descent[:, 2] < cable[0, 2] + 0.001 + 0.003]
    np.testing.assert_allclose(vertical[:, :2], np.tile(bottom[:2], (len(vertical), 1)), atol=1e-9)
    assert descent[:, 2].max() - 0.003 > cable[0, 2] + 0.001
    np.testing.assert_allclose(advance[:, [0, 2]], np.tile(PP[[0, 2]], (len(advance), 1)))
    assert np.all(np.diff(advance[:, 1]) > 0)
    # No margin asked: straight down onto p_p.
    plain = _over_cables(cable, start, replace(config, rear_margin=0.0))
    np.testing.assert_allclose(plain.trajectory[-5:, :2], np.tile(PP[:2], (5, 1)))


def test_push_under_setback_shrinks_when_the_advance_would_slide_under_or_sweep_a_cable():
    from tabgrasp import PlannerConfig

    config = PlannerConfig(
        crop_offset=(0.0, -0.03, 0.02),
        crop_size=(0.08, 0.07, 0.06),
        point_inflation=0.001,
        clear_above=True,
    )
    rear = PP[1] - 0.03
    cable = _cable_along_x(rear + 0.001, -0.004)
    start = PP + [0.0, -0.035, 0.02]

    def setback_mm(obstacles, target=NOTHING, margin=0.005):
        plan = _over_cables(obstacles, start, replace(config, rear_margin=margin), target)
        assert plan.found
        behind = re.fullmatch(r"via the pose above the goal, (\d+) mm behind it", plan.message)
        return int(behind[1])

    assert setback_mm(cable) == 4
    assert setback_mm(cable, margin=0.012) == 10  # capped by max_setback
    assert setback_mm(cable, margin=0.0) == 0
    # An obstacle 1.5 mm behind the front face and above it: any advance slides under it.
    over_front = np.array([[0.0, PP[1] - 0.0015, PP[2] + 0.008]])
    assert setback_mm(np.vstack([cable, over_front])) == 0
    # A target point 3.5 mm behind p_p at gripper height: the front face advancing from 4 or
    # 3 mm back sweeps over it (1 mm inflation), from 2 mm back it does not (rule 1).
    in_path = np.array([[0.0, PP[1] - 0.0035, PP[2]]])
    assert setback_mm(cable, target=in_path) == 2


def test_the_cpu_is_read_from_cpuinfo_and_missing_cpuinfo_is_no_error(tmp_path):
    from tabgrasp._environment import cpu_description, describe_environment

    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text(
        "processor\t: 0\nmodel name\t: Test CPU @ 2.00GHz\nflags\t\t: fpu sse2 avx avx2 fma\n\n"
        "processor\t: 1\nmodel name\t: Other CPU\nflags\t\t: avx512f\n"
    )
    assert cpu_description(cpuinfo) == {
        "model": "Test CPU @ 2.00GHz",
        "simd": ["avx", "avx2", "fma"],
    }
    assert cpu_description(tmp_path / "missing")["simd"] is None
    cpuinfo.write_text("processor\t: 0\nFeatures\t: fp asimd\n")  # ARM: no x86 flags line
    assert cpu_description(cpuinfo)["simd"] is None
    assert describe_environment(3)["threads"] == 3 and "threads" not in describe_environment()


def test_the_environment_names_the_commit_and_a_tree_outside_git_none(tmp_path, monkeypatch):
    import shutil
    import subprocess

    from tabgrasp._environment import code_description, describe_environment

    if shutil.which("git") is None:
        pytest.skip("needs git")
    monkeypatch.delenv("GIT_DIR", raising=False)
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path.parent))  # no repo above
    assert code_description(tmp_path) == {"commit": None, "dirty": None}
    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    (tmp_path / "f").write_text("1")
    git = ["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "add", "f"], check=True)
    subprocess.run([*git, "commit", "-q", "-m", "one"], check=True)
    head = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True).stdout
    assert code_description(tmp_path) == {"commit": head.strip(), "dirty": False}
    (tmp_path / "f").write_text("2")
    assert code_description(tmp_path)["dirty"] is True
    assert set(describe_environment()["code"]) == {"commit", "dirty"}


def test_the_environment_names_the_onnxruntime_the_networks_ran_on():
    from tabgrasp._environment import describe_environment

    onnxruntime = pytest.importorskip("onnxruntime")
    assert describe_environment()["onnxruntime"] == onnxruntime.__version__


def test_the_cli_offers_exactly_the_benchmarks_goal_sources(capsys):
    # The CLI takes the modes from the library's registry, the one the benchmark checks.
    from tabgrasp.bench import planning
    from tabgrasp.cli import main
    from tabgrasp.planning.goals import GOAL_SOURCES

    assert GOAL_SOURCES == ("truth", "detected") and planning.GOAL_SOURCES is GOAL_SOURCES

    with pytest.raises(SystemExit):
        main(["bench", "planning", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "{" + ",".join(GOAL_SOURCES) + "}" in help_text


# Measured with run_planning(4, 0, ["paper", "tabgrasp"]): both planners succeed on each of
# the first four scenes of seed 0, the tip within 0.11 mm of p_p. A planner that got worse on
# any of them fails here.
PINNED_SEED_0 = {
    1484405855: ("success", 0.109, 0.090),
    1982462498: ("success", 0.101, 0.102),
    1570558271: ("success", 0.015, 0.014),
    1306511473: ("success", 0.000, 0.000),
}


@pytest.mark.slow
def test_pinned_outcomes_of_four_scenes(tmp_path):
    summary = run_planning(4, 0, ["paper", "tabgrasp"], workers=1, out=tmp_path, progress=False)
    records = [json.loads(line) for line in (tmp_path / "scenes.jsonl").read_text().splitlines()]
    assert [r["seed"] for r in records[::2]] == list(PINNED_SEED_0)
    for record in records:
        reason, paper_mm, ours_mm = PINNED_SEED_0[record["seed"]]
        expected_mm = paper_mm if record["planner"] == "paper" else ours_mm
        assert (record["reason"], record["success"]) == (reason, True), record["seed"]
        assert record["plan_status"] == "found"
        assert record["tip_error"] * 1e3 == pytest.approx(expected_mm, abs=0.05)
    for name in ("paper", "tabgrasp"):
        assert summary["planners"][name]["successes"] == 4
