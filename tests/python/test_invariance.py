"""Outcomes do not depend on the simulation's numerical settings (issue 26, item 6).

Truth: the same scene run at the default settings. Halving the time step or holding four
times longer must not change a planning outcome; ``benchmarks/bench_invariance.py`` runs the
full check over 100 scenes.
"""

from __future__ import annotations

import dataclasses

import pytest

from tabgrasp.bench.planning import run_scene, scene_seed
from tabgrasp.sim import SceneConfig

SEEDS = [scene_seed(0, 0), scene_seed(0, 1)]  # the benchmark's first scenes, not chosen


def _outcomes(config: SceneConfig) -> list[tuple]:
    rows = [r for seed in SEEDS for r in run_scene(seed, ["tabgrasp"], config)]
    return [(r["seed"], r["success"], r["reason"], r["obstacles_above"]) for r in rows]


@pytest.mark.slow
@pytest.mark.parametrize("change", [{"timestep": 0.0005}, {"hold_time": 1.0}])
def test_planning_outcomes_do_not_depend_on_step_or_hold(change):
    base = SceneConfig()
    assert _outcomes(dataclasses.replace(base, **change)) == _outcomes(base)
