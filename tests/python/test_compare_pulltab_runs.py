"""benchmarks/compare_pulltab_runs.py on tab records whose answer is known."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import wilcoxon

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import compare_pulltab_runs as compare_runs  # noqa: E402


def _write_run(folder: Path, k5_by_tab: dict) -> Path:
    """A tabs.json with one tab per (seed, tab) key; None: not found."""
    folder.mkdir()
    rows = []
    for (seed, tab), k5 in k5_by_tab.items():
        errors = None if k5 is None else [0.2, 0.3, 0.5, 0.5, k5]
        rows.append({"scene_seed": seed, "tab_index": tab, "found": k5 is not None})
        rows[-1]["error_3d_mm"] = errors
    (folder / "tabs.json").write_text(json.dumps(rows))
    return folder


def test_pairs_the_tabs_both_found_and_counts_better_and_worse(tmp_path):
    before_k5 = {(7, i): 0.4 + 0.1 * i for i in range(8)}
    after_k5 = {key: k5 - 0.05 for key, k5 in before_k5.items()}
    after_k5[(7, 0)] = 1.5  # one worse
    before_k5[(9, 0)] = 0.3  # only in before
    after_k5[(7, 7)] = None  # not found after: left out
    before = compare_runs.load_tabs(_write_run(tmp_path / "before", before_k5))
    after = compare_runs.load_tabs(_write_run(tmp_path / "after", after_k5))
    result = compare_runs.compare(before, after)
    assert result["shared_tabs"] == 7
    k5 = result["k5"]
    assert (k5["better"], k5["worse"]) == (6, 1)
    x = np.array([0.4 + 0.1 * i for i in range(7)])
    y = np.r_[1.5, x[1:] - 0.05]
    assert k5["median_mm"] == pytest.approx([np.median(x), np.median(y)])
    assert k5["wilcoxon_p"] == pytest.approx(wilcoxon(x, y).pvalue)
    assert k5["within_0_9_mm"] == pytest.approx([np.mean(x < 0.9), np.mean(y < 0.9)])
    # the other points are equal tab by tab: no better, no worse, p 1
    assert (result["k1"]["better"], result["k1"]["worse"], result["k1"]["wilcoxon_p"]) == (0, 0, 1)
    assert result["all"]["better"] == 6 and result["all"]["worse"] == 1
    assert k5["largest_change_mm"] == pytest.approx(1.1)  # tab (7, 0): 0.4 -> 1.5
    assert result["k1"]["largest_change_mm"] == 0.0
    means = (1.5 + x) / 5, (1.5 + y) / 5  # each tab: 0.2 + 0.3 + 0.5 + 0.5 + k5, over five
    assert result["all"]["wilcoxon_p"] == pytest.approx(wilcoxon(*means).pvalue)


def test_runs_that_share_nothing_or_are_not_runs_fail_clearly(tmp_path):
    a = compare_runs.load_tabs(_write_run(tmp_path / "a", {(1, 0): 0.5}))
    b = compare_runs.load_tabs(_write_run(tmp_path / "b", {(2, 0): 0.5}))
    with pytest.raises(ValueError, match="share no found tab"):
        compare_runs.compare(a, b)
    with pytest.raises(ValueError, match="not a bench pulltabs run"):
        compare_runs.load_tabs(tmp_path / "nothing")


def test_a_gzipped_run_reads_as_the_plain_one(tmp_path):
    import gzip

    from tabgrasp.bench.pulltabs import read_tab_rows

    plain = _write_run(tmp_path / "plain", {(3, 0): 0.4, (3, 1): None, (4, 2): 1.2})
    packed = tmp_path / "packed"
    packed.mkdir()
    with gzip.open(packed / "tabs.json.gz", "wt", encoding="utf-8") as handle:
        handle.write((plain / "tabs.json").read_text())
    assert read_tab_rows(packed) == read_tab_rows(plain)
    assert (
        compare_runs.load_tabs(packed)
        == compare_runs.load_tabs(plain)
        == {
            (3, 0): [0.2, 0.3, 0.5, 0.5, 0.4],
            (4, 2): [0.2, 0.3, 0.5, 0.5, 1.2],
        }
    )
    (tmp_path / "not-a-list").mkdir()
    (tmp_path / "not-a-list" / "tabs.json").write_text('{"found": true}')
    with pytest.raises(ValueError, match="list of tab rows"):
        read_tab_rows(tmp_path / "not-a-list")


def test_runs_of_several_seeds_pool_and_the_same_scenes_twice_are_refused(tmp_path):
    first = _write_run(tmp_path / "s3", {(3, 0): 0.4, (3, 1): None})
    second = _write_run(tmp_path / "s4", {(4, 0): 0.6})
    pooled = compare_runs.load_pooled(f"{first},{second}")
    assert sorted(pooled) == [(3, 0), (4, 0)]  # the tab not found is left out
    assert pooled[(4, 0)][4] == 0.6
    with pytest.raises(ValueError, match="repeats 1 tabs"):
        compare_runs.load_pooled(f"{first},{second},{first}")
    with pytest.raises(ValueError, match="no run folder"):
        compare_runs.load_pooled(",")
