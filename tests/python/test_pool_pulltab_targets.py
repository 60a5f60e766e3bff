"""benchmarks/pool_pulltab_targets.py on runs whose statistics are known."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import pool_pulltab_targets as pool  # noqa: E402


def _write_run(folder: Path, seed: int, errors: np.ndarray, not_found: int = 0) -> Path:
    """Tab i: port i % 18 (0-2 and 15-17 the edge ports), loop for even i, solid for odd."""
    folder.mkdir()
    rows = [
        {
            "found": True,
            "error_3d_mm": e.tolist(),
            "port": i % 18,
            "style": ("loop", "solid")[i % 2],
        }
        for i, e in enumerate(errors)
    ]
    rows += [{"found": False} for _ in range(not_found)]
    (folder / "tabs.json").write_text(json.dumps(rows))
    (folder / "summary.json").write_text(json.dumps({"run": {"seed": seed, "scenes": 3}}))
    return folder


def test_pooled_statistics_are_those_of_all_tabs_together(tmp_path):
    rng = np.random.default_rng(4)
    a, b = rng.exponential(0.6, size=(40, 5)), rng.exponential(0.9, size=(60, 5))
    runs = [
        pool.load_run(_write_run(tmp_path / "a", 3, a, not_found=2)),
        pool.load_run(_write_run(tmp_path / "b", 4, b)),
    ]
    result = pool.pool_group(runs)
    both = np.concatenate([a, b])
    stats = result["pooled"]["statistics"]
    assert result["pooled"]["tabs_found"] == 100 and result["pooled"]["not_found"] == 2
    assert stats["k5"]["median_mm"] == pytest.approx(np.median(both[:, 4]), abs=1e-4)
    assert stats["k3"]["p95_mm"] == pytest.approx(np.percentile(both[:, 2], 95), abs=1e-4)
    assert stats["all"]["p95_mm"] == pytest.approx(np.percentile(both, 95), abs=1e-4)
    assert result["runs"][0]["statistics"]["k1"]["median_mm"] == pytest.approx(
        np.median(a[:, 0]), abs=1e-4
    )
    subsets = result["pooled"]["subsets"]
    loops = np.concatenate([a[::2], b[::2]])
    assert subsets["loop"]["tabs_found"] == 50
    assert subsets["loop"]["statistics"]["k3"]["median_mm"] == pytest.approx(
        np.median(loops[:, 2]), abs=1e-4
    )
    edge = np.concatenate([np.arange(40), np.arange(60)]) % 18
    edge = (edge <= 2) | (edge >= 15)
    assert subsets["edge_ports"]["tabs_found"] == edge.sum()
    assert subsets["middle_ports"]["statistics"]["k5"]["p95_mm"] == pytest.approx(
        np.percentile(both[~edge, 4], 95), abs=1e-4
    )
    for point in stats.values():
        low, high = point["p95_interval_mm"]
        assert low <= point["p95_mm"] <= high
        assert point["p95_met"] == (point["p95_mm"] <= pool.TARGET_P95_MM)


def test_interval_widths_match_the_quantiles_standard_errors():
    """Exponential errors of scale 1 on 2,000 tabs: a p-quantile's standard error is
    sqrt(p (1 - p) / n) / f(q_p), f the density there (0.5 at the median ln 2, 0.05 at the
    p95 ln 20), so the 95 % intervals are about 0.088 and 0.38 mm wide and hold the truth."""
    n = 2000
    errors = np.random.default_rng(11).exponential(1.0, size=(n, 5))
    stats = pool.describe(errors)
    for key, p, truth in (("median", 0.5, np.log(2.0)), ("p95", 0.95, np.log(20.0))):
        standard_error = np.sqrt(p * (1 - p) / n) / (1.0 - p)  # density of Exp(1): 1 - p
        for point in pool.POINTS:
            low, high = stats[point][f"{key}_interval_mm"]
            assert high - low == pytest.approx(2 * 1.96 * standard_error, rel=0.35)
            assert abs(stats[point][f"{key}_mm"] - truth) < 3.5 * standard_error


def test_bootstrap_resamples_whole_tabs():
    """A tab's five points equal: each resample's median over all points is that over any one
    point, so the intervals coincide; a point-wise bootstrap would narrow the first."""
    per_tab = np.random.default_rng(2).exponential(1.0, size=(50, 1))
    intervals = pool.bootstrap_intervals(np.repeat(per_tab, 5, axis=1))
    for point in range(5):
        np.testing.assert_allclose(intervals[-1, 0], intervals[point, 0])


def test_bad_runs_fail_clearly(tmp_path):
    errors = np.full((3, 5), 0.4)
    runs = [
        pool.load_run(_write_run(tmp_path / "a", 5, errors)),
        pool.load_run(_write_run(tmp_path / "b", 5, errors)),
    ]
    with pytest.raises(ValueError, match="same seed twice"):
        pool.pool_group(runs)
    with pytest.raises(ValueError, match="not a bench pulltabs run"):
        pool.load_run(tmp_path / "missing")
    with pytest.raises(ValueError, match="at least two tabs"):
        pool.bootstrap_intervals(errors[:1])
