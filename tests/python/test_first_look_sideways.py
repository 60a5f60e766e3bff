"""benchmarks/first_look_sideways.py gives the loop's goal source a sideways first look."""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import first_look_sideways  # noqa: E402
from tabgrasp.bench.pulltabs import PullTabBenchConfig  # noqa: E402


def test_the_goal_source_keeps_its_models_and_looks_first_from_the_offsets(monkeypatch):
    config = PullTabBenchConfig(extra_heights=(0.05,), second_look_below=0.2)
    source = SimpleNamespace(config=config, models="loaded once")
    calls = []

    def shipped(goals, weights=(None, ())):
        calls.append((goals, weights))
        return source

    monkeypatch.setattr(first_look_sideways, "_detected_goals", shipped)
    detected_goals = first_look_sideways.sideways_goals((-0.01, 0.01))
    got = detected_goals("detected-final-look")
    assert got is source and got.models == "loaded once"
    assert got.config.sideways == (-0.01, 0.01)
    # everything else of the look stays the mode's
    assert got.config.extra_heights == (0.05,) and got.config.second_look_below == 0.2
    assert calls == [("detected-final-look", (None, ()))]
    assert detected_goals("detected-final-look").config is got.config  # set once
