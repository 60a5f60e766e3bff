"""tabgrasp.bench.compare: hand-made run folders with known answers, SciPy for the p values."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binomtest, wilcoxon

from tabgrasp.bench.compare import compare_runs, run_kind
from tabgrasp.cli import main


def _planning_run(folder: Path, rows: list[tuple], gz: bool = False) -> Path:
    """A bench planning folder: one row per (seed, planner, target port, success, final k5)."""
    folder.mkdir(parents=True)
    lines = [
        json.dumps(
            {
                "planner": planner,
                "seed": seed,
                "target_port": port,
                "success": success,
                "reason": "success" if success else "tip_error",
                "final_look_k5_error_mm": k5,
                "keypoint_error_mm": None if k5 is None else [0.1, 0.1, 0.5, 0.5, 2.0],
            }
        )
        for seed, planner, port, success, k5 in rows
    ]
    text = "\n".join(lines) + "\n"
    if gz:
        with gzip.open(folder / "scenes.jsonl.gz", "wt", encoding="utf-8") as handle:
            handle.write(text)
    else:
        (folder / "scenes.jsonl").write_text(text)
    return folder


def _pulltab_run(folder: Path, errors: dict[tuple[int, int], list[float] | None]) -> Path:
    """A bench pulltabs folder: (scene seed, tab index) -> five 3D errors (None: not found)."""
    folder.mkdir(parents=True)
    rows = [
        {"scene_seed": seed, "tab_index": tab, "found": e is not None, "error_3d_mm": e}
        for (seed, tab), e in errors.items()
    ]
    with gzip.open(folder / "tabs.json.gz", "wt", encoding="utf-8") as handle:
        json.dump(rows, handle)
    return folder


@pytest.mark.slow
def test_planning_runs_pair_scenes_per_planner(tmp_path):
    # 12 scenes; tabgrasp: 7 won (seeds 0-6), 1 lost (seed 7), 4 unchanged; paper: 1 won
    a_rows, b_rows = [], []
    for seed in range(12):
        before = seed >= 7 and seed != 11 or seed == 8
        after = seed <= 6 or seed in (8, 9, 10)
        port = 0 if seed % 2 else 9  # odd seeds at an edge port
        a_rows.append((seed, "tabgrasp", port, before, 1.5 if not before else 0.5))
        b_rows.append((seed, "tabgrasp", port, after, 0.4 if after else 1.2))
        a_rows.append((seed, "paper", port, seed != 3, None))
        b_rows.append((seed, "paper", port, True, None))
    a = _planning_run(tmp_path / "a", a_rows)
    b = _planning_run(tmp_path / "b", b_rows, gz=True)  # a committed, gzipped copy
    assert run_kind(a) == run_kind(b) == "planning"
    result, text = compare_runs(a, b)
    assert result["kind"] == "planning" and sorted(result["planners"]) == ["paper", "tabgrasp"]
    t = result["planners"]["tabgrasp"]
    won = sum(1 for r0, r1 in zip(a_rows[::2], b_rows[::2]) if r1[3] and not r0[3])
    lost = sum(1 for r0, r1 in zip(a_rows[::2], b_rows[::2]) if r0[3] and not r1[3])
    assert (t["won"], t["lost"]) == (won, lost) == (7, 1)
    assert t["shared_scenes"] == 12
    assert t["mcnemar_p"] == pytest.approx(binomtest(7, 8, 0.5).pvalue)  # 0.0703125
    assert t["mcnemar_p"] == pytest.approx(0.0703125)
    assert t["successes"] == [4, 10]
    assert t["failures"] == [{"tip_error": 8}, {"tip_error": 2}]
    edge = t["by_place"]["edge"]
    assert edge["scenes"] == 6 and edge["successes"] == [
        sum(r[3] for r in a_rows[::2] if r[2] == 0),
        sum(r[3] for r in b_rows[::2] if r[2] == 0),
    ]
    k5 = t["final_k5"]
    before = np.array([r[4] for r in a_rows[::2]])
    after = np.array([r[4] for r in b_rows[::2]])
    assert k5["scenes"] == 12
    assert (k5["better"], k5["worse"]) == (int(np.sum(after < before)), int(np.sum(after > before)))
    moved = before != after
    assert k5["wilcoxon_p"] == pytest.approx(wilcoxon(before[moved], after[moved]).pvalue)
    assert k5["median_mm"] == pytest.approx([np.median(before), np.median(after)])
    paper = result["planners"]["paper"]
    assert (paper["won"], paper["lost"], paper["mcnemar_p"]) == (1, 0, 1.0)
    assert paper["final_k5"] is None  # planned on the simulator's goals
    assert "tabgrasp: 4 -> 10 of 12 scenes, won 7, lost 1" in text


def test_planning_runs_pool_comma_joined_folders_and_refuse_a_scene_twice(tmp_path):
    a0 = _planning_run(tmp_path / "a0", [(1, "tabgrasp", 0, False, 1.5)])
    a1 = _planning_run(tmp_path / "a1", [(2, "tabgrasp", 8, True, 0.5)])
    b0 = _planning_run(tmp_path / "b0", [(1, "tabgrasp", 0, True, 0.6)])
    b1 = _planning_run(tmp_path / "b1", [(2, "tabgrasp", 8, False, 1.1)])
    result, _ = compare_runs(f"{a0},{a1}", f"{b0},{b1}", planner="tabgrasp")
    c = result["planners"]["tabgrasp"]
    assert (c["shared_scenes"], c["won"], c["lost"]) == (2, 1, 1)
    assert c["mcnemar_p"] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="repeats"):
        compare_runs(f"{a0},{a0}", b0)
    with pytest.raises(ValueError, match="planner 'paper'"):
        compare_runs(a0, b0, planner="paper")


def test_pulltab_runs_pair_tabs_and_test_with_wilcoxon(tmp_path):
    rng = np.random.default_rng(3)
    before = {(7, t): list(rng.uniform(0.1, 2.0, 5)) for t in range(40)}
    after = {key: [e * (0.8 if key[1] % 4 else 1.3) for e in v] for key, v in before.items()}
    after[(7, 39)] = None  # not found in the second run: not paired
    a = _pulltab_run(tmp_path / "a", before)
    b = _pulltab_run(tmp_path / "b", after)
    assert run_kind(a) == "pulltabs"
    result, text = compare_runs(a, b)
    assert result["kind"] == "pulltabs" and result["shared_tabs"] == 39
    keys = [(7, t) for t in range(39)]
    x = np.array([before[k] for k in keys])
    y = np.array([after[k] for k in keys])
    for index, name in enumerate(("k1", "k2", "k3", "k4", "k5")):
        c = result[name]
        # tabs 1-3 of every 4 got better (x 0.8), tabs 0, 4, ... worse (x 1.3)
        assert (c["better"], c["worse"]) == (29, 10)
        assert c["wilcoxon_p"] == pytest.approx(wilcoxon(x[:, index], y[:, index]).pvalue)
        assert c["median_mm"] == pytest.approx([np.median(x[:, index]), np.median(y[:, index])])
        assert c["p95_mm"][1] == pytest.approx(np.percentile(y[:, index], 95))
    every = result["all"]
    assert every["median_mm"][0] == pytest.approx(np.median(x))
    assert every["wilcoxon_p"] == pytest.approx(wilcoxon(x.mean(axis=1), y.mean(axis=1)).pvalue)
    assert result["k5"]["within_0_9_mm"] == pytest.approx(
        [np.mean(x[:, 4] < 0.9), np.mean(y[:, 4] < 0.9)]
    )
    assert "39 tabs found by both" in text


def test_identical_runs_give_p_one_and_no_change(tmp_path):
    errors = {(1, t): [0.3, 0.3, 0.6, 0.6, 0.4 + t / 10] for t in range(5)}
    a = _pulltab_run(tmp_path / "a", errors)
    b = _pulltab_run(tmp_path / "b", errors)
    result, _ = compare_runs(a, b)
    assert result["k5"]["wilcoxon_p"] == 1.0 and result["k5"]["largest_change_mm"] == 0.0
    assert (result["k5"]["better"], result["k5"]["worse"]) == (0, 0)


def test_runs_of_different_benchmarks_or_none_are_refused(tmp_path):
    planning = _planning_run(tmp_path / "p", [(1, "tabgrasp", 0, True, 0.3)])
    tabs = _pulltab_run(tmp_path / "t", {(1, 0): [0.1] * 5})
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="nothing to pair"):
        compare_runs(planning, tabs)
    with pytest.raises(ValueError, match="neither"):
        compare_runs(tmp_path / "empty", tabs)
    with pytest.raises(ValueError, match="different benchmarks"):
        run_kind(f"{planning},{tabs}")


def test_the_cli_prints_and_writes_the_comparison(tmp_path, capsys):
    a = _planning_run(
        tmp_path / "a", [(1, "tabgrasp", 0, False, 1.5), (2, "tabgrasp", 9, True, 0.2)]
    )
    b = _planning_run(
        tmp_path / "b", [(1, "tabgrasp", 0, True, 0.5), (2, "tabgrasp", 9, True, 0.2)]
    )
    out = tmp_path / "cmp" / "compare.json"
    assert main(["bench", "compare", str(a), str(b), "--out", str(out)]) == 0
    assert "won 1, lost 0" in capsys.readouterr().out
    written = json.loads(out.read_text())
    assert written["planners"]["tabgrasp"]["won"] == 1
    assert written["planners"]["tabgrasp"]["final_k5"]["better"] == 1
