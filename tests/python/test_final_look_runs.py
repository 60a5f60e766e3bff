"""benchmarks/final_look_runs.py runs the patched loop only where its workers inherit the patch."""

from __future__ import annotations

import multiprocessing
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import final_look_runs  # noqa: E402


def _args(tmp_path):
    return final_look_runs.loop_arguments("a patched loop", seed=3).parse_args(
        ["--scenes", "2", "--out", str(tmp_path)]
    )


def test_spawned_workers_refuse_the_run_instead_of_recording_it_unpatched(monkeypatch, tmp_path):
    calls = []
    monkeypatch.setattr(final_look_runs, "run_planning", lambda *a, **k: calls.append(a))
    monkeypatch.setattr(
        final_look_runs, "worker_context", lambda: multiprocessing.get_context("spawn")
    )
    with pytest.raises(RuntimeError, match="miss the patch"):
        final_look_runs.run_final_look_loop(_args(tmp_path))
    assert calls == []
    monkeypatch.setattr(
        final_look_runs, "worker_context", lambda: multiprocessing.get_context("fork")
    )
    final_look_runs.run_final_look_loop(_args(tmp_path))
    assert [call[:4] for call in calls] == [(2, 3, ["tabgrasp"], 2)]
