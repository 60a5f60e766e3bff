"""benchmarks/final_look_corrections.py's counts on records whose answer is known."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import final_look_corrections as corrections  # noqa: E402


def _record(success: bool, reason: str, tip_mm: float, planned: bool = False) -> dict:
    return {
        "success": success,
        "reason": reason,
        "tip_error": tip_mm * 1e-3,
        "final_correction_planned": planned,
    }


def test_planned_outcomes_replace_the_stored_ones_of_the_rerun_scenes_only():
    stored = {
        1: _record(True, "success", 0.4),
        2: _record(False, "obstacle_above", 0.3),  # rerun: planned wins it
        3: _record(True, "success", 0.6),  # rerun: planned loses it
        4: _record(False, "tip_error", 2.0),  # not rerun: stays a failure
        5: _record(True, "success", 0.5),  # rerun, same either way
    }
    reruns = {
        2: {"straight": stored[2], "planned": _record(True, "success", 0.3, True)},
        3: {
            "straight": _record(True, "success", 0.7),
            "planned": _record(False, "tip_error", 1.2, True),
        },
        5: {"straight": stored[5], "planned": stored[5]},
    }
    counts = corrections.summarise_run(stored, reruns)
    assert counts["scenes"] == 5 and counts["rerun_scenes"] == 3
    assert counts["straight_reproduces_stored"] == 2  # scene 3's tip moved by 0.1 mm
    assert counts["planned_corrections"] == 2
    assert (counts["won"], counts["lost"]) == (1, 1)
    assert (counts["successes_straight"], counts["successes_planned"]) == (3, 3)
    low, high = counts["wilson_95_planned"]
    assert low < 0.6 < high


def test_a_rerun_matches_only_with_the_same_outcome_and_tip():
    stored = _record(False, "tip_error", 1.5)
    assert corrections.same_outcome(stored, dict(stored))
    assert not corrections.same_outcome(stored, _record(False, "unstable", 1.5))
    assert not corrections.same_outcome(stored, _record(False, "tip_error", 1.5 + 0.02))
    assert corrections.same_outcome(stored, _record(False, "tip_error", 1.5 + 0.006))  # 6 um


class _Source:
    def describe(self) -> dict:
        return {"segmenter": "a"}


def _run(**fields) -> dict:
    return {"run": {"goals": "detected-final-look", "perception": None} | fields}


def test_a_run_already_planned_or_made_with_other_models_is_refused(capsys):
    folder = Path("run")
    straight = _run(pulltab_models={"segmenter": "a"}, goal_looks={"final_look": True})
    corrections.check_run(straight, folder, _Source())  # straight corrections, same models
    unrecorded = _run(goal_looks={"final_look": True})  # the v9 runs: models not recorded
    corrections.check_run(unrecorded, folder, _Source())
    assert "no pulltab_models record" in capsys.readouterr().err
    planned = _run(goal_looks={"final_look": True, "planned_correction_above_m": 0.001})
    with pytest.raises(SystemExit, match="already planned"):
        corrections.check_run(planned, folder, _Source())
    other = _run(pulltab_models={"segmenter": "b"}, goal_looks={})
    with pytest.raises(SystemExit, match="other pull tab models"):
        corrections.check_run(other, folder, _Source())
    for mode in ({"goals": "detected-second-look"}, {"perception": "local"}):
        with pytest.raises(SystemExit, match="not a detected-final-look run"):
            corrections.check_run(_run(**mode), folder, _Source())
