"""benchmarks/loop_success_by_k5.py on planning records whose answer is known."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import loop_success_by_k5 as by_k5  # noqa: E402


def _write_run(folder: Path, k5_and_success) -> Path:
    folder.mkdir()
    lines = []
    for seed, (k5, success) in enumerate(k5_and_success):
        errors = None if k5 is None else [0.1, 0.1, 0.2, 0.2, k5]
        record = {"planner": "tabgrasp", "seed": seed, "success": success}
        record["keypoint_error_mm"] = errors
        lines.append(json.dumps(record))
    (folder / "scenes.jsonl").write_text("\n".join(lines) + "\n")
    return folder


def test_bins_shares_and_the_half_success_point(tmp_path):
    # 0.3 mm: 4 of 4 succeed, 0.95 mm: 1 of 2, 1.5 mm: 0 of 3, one target not found.
    rows = [(0.3, True)] * 4 + [(0.95, True), (0.95, False)] + [(1.5, False)] * 3
    run = _write_run(tmp_path / "run", rows + [(None, False)])
    summary = by_k5.summarise([run], "tabgrasp", [0.0, 0.9, 1.0, 2.0])
    assert summary["scenes"] == 10 and summary["successes"] == 5
    assert summary["targets_not_found"] == 1
    assert [(b["scenes"], b["successes"]) for b in summary["bins"]] == [
        (4, 4),
        (2, 1),
        (3, 0),
        (0, 0),
    ]
    assert summary["target_k5_mm"]["share_within"]["0.9"] == pytest.approx(4 / 9)
    assert summary["target_k5_mm"]["median"] == pytest.approx(0.95)
    # Bin centres 0.45, 0.95, 1.5 with rates 1, 0.5, 0: the rate is one half at 0.95 mm.
    assert summary["half_success_k5_mm"] == pytest.approx(0.95)


def test_the_half_point_interpolates_between_bins_and_edges_open_upwards(tmp_path):
    # 0.4 (bin 0-0.8, centre 0.4): 3 of 4; 1.0 lies on an edge, so in bin 1.0-1.2 (centre
    # 1.1): 1 of 4. The rate falls 0.75 -> 0.25 from 0.4 to 1.1: one half at 0.75 mm.
    rows = [(0.4, True)] * 3 + [(0.4, False)] + [(1.0, True)] + [(1.0, False)] * 3
    run = _write_run(tmp_path / "run", rows)
    summary = by_k5.summarise([run], "tabgrasp", [0.0, 0.8, 1.0, 1.2])
    assert [b["scenes"] for b in summary["bins"]] == [4, 0, 4, 0]
    assert summary["half_success_k5_mm"] == pytest.approx(0.75)
    assert summary["target_k5_mm"]["share_within"]["1"] == pytest.approx(0.5)


def test_a_folder_without_scenes_is_refused(tmp_path):
    with pytest.raises(ValueError, match="scenes.jsonl"):
        by_k5.summarise([tmp_path], "tabgrasp", [0.0, 1.0])
    run = _write_run(tmp_path / "other", [(0.2, True)])
    with pytest.raises(ValueError, match="no scene of planner"):
        by_k5.summarise([run], "paper", [0.0, 1.0])
    assert np.isfinite(by_k5.summarise([run], "tabgrasp", [0.0, 1.0])["target_k5_mm"]["p95"])
