"""benchmarks/compare_planning_runs.py: pooled runs, won / lost, paired final k5 errors."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import compare_planning_runs  # noqa: E402


def _write_run(folder: Path, rows: list[tuple[int, int, bool, float | None]]) -> Path:
    """A bench planning folder with one record per (seed, target port, success, final k5)."""
    folder.mkdir(parents=True)
    lines = [
        json.dumps(
            {
                "planner": "tabgrasp",
                "seed": seed,
                "target_port": port,
                "success": success,
                "reason": "success" if success else "tip_error",
                "final_look_k5_error_mm": k5,
                "keypoint_error_mm": None if k5 is None else [0.1, 0.1, 0.5, 0.5, 2.0],
            }
        )
        for seed, port, success, k5 in rows
    ]
    (folder / "scenes.jsonl").write_text("\n".join(lines) + "\n")
    return folder


def test_joined_runs_pool_their_scenes_and_pair_the_final_k5(tmp_path):
    before_a = _write_run(tmp_path / "b0", [(1, 0, False, 1.5), (2, 8, True, 0.5)])
    before_b = _write_run(tmp_path / "b1", [(3, 16, True, 0.4), (4, 9, False, None)])
    after_a = _write_run(tmp_path / "a0", [(1, 0, True, 0.6), (2, 8, True, 0.3)])
    after_b = _write_run(tmp_path / "a1", [(3, 16, False, 1.2), (4, 9, True, 0.7)])
    before = compare_planning_runs.load_run(f"{before_a},{before_b}", "tabgrasp")
    after = compare_planning_runs.load_run(f"{after_a},{after_b}", "tabgrasp")
    assert sorted(before) == sorted(after) == [1, 2, 3, 4]
    result = compare_planning_runs.compare(before, after)
    # scenes 1 and 4 won, scene 3 lost: two of three, binomial p 1.0
    assert (result["won"], result["lost"]) == (2, 1)
    assert result["mcnemar_p"] == pytest.approx(1.0)
    # ports 0 and 16 are edge ports (scenes 1, 3), 8 and 9 middle (2, 4)
    edge = result["by_place"]["edge"]
    assert (edge["scenes"], edge["successes_before"], edge["successes_after"]) == (2, 1, 1)
    assert result["by_place"]["middle"]["successes_after"] == 2
    assert result["by_place"]["middle"]["successes_before"] == 1
    assert result["by_place"]["edge"]["final_k5"]["better"] == 1  # scene 1; scene 3 worse
    assert result["failures_after"] == {"tip_error": 1}
    k5 = result["final_k5"]
    # scene 4 was not found before: three pairs, 1.5 -> 0.6, 0.5 -> 0.3 better, 0.4 -> 1.2 worse
    assert k5["scenes"] == 3 and (k5["better"], k5["worse"]) == (2, 1)
    assert k5["before_median_p95_mm"][0] == pytest.approx(0.5)
    assert k5["after_median_p95_mm"][0] == pytest.approx(0.6)
    # SciPy's exact signed-rank test on the differences (-0.9, -0.2, +0.8)
    from scipy.stats import wilcoxon

    assert k5["wilcoxon_p"] == pytest.approx(wilcoxon([1.5, 0.5, 0.4], [0.6, 0.3, 1.2]).pvalue)


def test_a_scene_in_two_joined_runs_is_refused(tmp_path):
    first = _write_run(tmp_path / "r0", [(1, 0, True, 0.5)])
    again = _write_run(tmp_path / "r1", [(1, 0, True, 0.5)])
    with pytest.raises(ValueError, match="repeats scenes"):
        compare_planning_runs.load_run(f"{first},{again}", "tabgrasp")
    with pytest.raises(ValueError, match="not a bench planning output folder"):
        compare_planning_runs.load_run(f"{first},{tmp_path / 'missing'}", "tabgrasp")
