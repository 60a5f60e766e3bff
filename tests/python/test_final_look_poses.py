"""benchmarks/final_look_poses.py: the strategy table counts what the records say."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import final_look_poses  # noqa: E402


def _record(port: int, success: bool, baseline: float, other: float) -> dict:
    probe = {name: baseline for name in final_look_poses.STRATEGIES}
    probe["all poses"] = other
    return {
        "target_port": port,
        "success": success,
        "final_look_k5_error_mm": baseline,  # a run made with the baseline rule
        "final_look_probe": probe,
    }


def test_the_summary_counts_reached_scenes_and_pairs_them_with_the_baseline():
    records = [
        _record(0, True, 0.5, 0.4),  # both reach (edge port)
        _record(8, False, 1.5, 0.6),  # won by "all poses"
        _record(9, False, 1.2, 0.8),  # won
        _record(16, True, 0.9, 1.1),  # lost (edge port)
        _record(5, False, 2.0, 3.0),  # neither
    ]
    summary = final_look_poses.summarize(records)
    assert summary["probed"] == 5 and summary["edge_port_scenes"] == 2
    baseline = final_look_poses.BASELINE
    assert baseline in summary["match_the_run"] and "all poses" not in summary["match_the_run"]
    # the run's successes are scenes 1 and 4, the baseline's error reaches in 1 and 4 too
    assert summary["reached_agrees_with_run_success"] == 5
    row = summary["strategies"][baseline]
    assert row["reached"] == 2 and row["against_baseline"] == {
        "won": 0,
        "lost": 0,
        "mcnemar_p": 1.0,
    }
    every = summary["strategies"]["all poses"]
    assert (every["reached"], every["reached_edge"], every["reached_middle"]) == (3, 1, 2)
    assert every["against_baseline"]["won"] == 2 and every["against_baseline"]["lost"] == 1
    assert every["against_baseline"]["mcnemar_p"] == pytest.approx(1.0)  # binomial 2 of 3
    assert every["k5_median_mm"] == pytest.approx(0.8)


def test_records_of_the_first_probe_run_name_the_baseline_shipped():
    record = _record(3, True, 0.5, 0.4)
    probe = record["final_look_probe"]
    probe["shipped"] = probe.pop(final_look_poses.BASELINE)
    _, table = final_look_poses.probe_table([record])
    assert table[final_look_poses.BASELINE].tolist() == [0.5]


def test_every_strategy_names_known_poses_and_the_shipped_poses_are_the_loops():
    from tabgrasp.bench.planning import FINAL_LOOK_POSES

    names = {name for name, *_ in final_look_poses.POSES}
    for always, when_unsure, _ in final_look_poses.STRATEGIES.values():
        assert set(always) | set(when_unsure) <= names
        assert not when_unsure or always  # the unsure rule reads the first pose's pair
    assert final_look_poses.STRATEGIES[final_look_poses.BASELINE] == (("d20z3",), ("d20z5",), True)
    always, when_unsure, with_first = final_look_poses.STRATEGIES[final_look_poses.SHIPPED]
    offsets = {name: (x, z) for name, _, x, z, _ in final_look_poses.POSES}
    assert [offsets[name] for name in always] == list(FINAL_LOOK_POSES)
    assert not when_unsure and with_first
    shown = {name: gripper for name, *_, gripper in final_look_poses.POSES}
    assert all(shown[name] for name in always)  # the loop renders the gripper
    hidden = final_look_poses.STRATEGIES["d20 x-1, x+1 at z3, gripper hidden"][0]
    assert [offsets[name] for name in hidden] == list(FINAL_LOOK_POSES)
    assert not any(shown[name] for name in hidden)
