"""Benchmarks that join the simulator, (later) perception and the planner.

Only this package compares with the simulator's truth.
"""

from ..planning.loop import run_strategy
from ..planning.strategies import IMPROVEMENTS, TABGRASP_RECIPE, Strategy, strategy
from .planning import run_planning, run_scene, scene_seed, summarize
from .stats import wilson_interval

__all__ = [
    "IMPROVEMENTS",
    "TABGRASP_RECIPE",
    "Strategy",
    "run_planning",
    "run_scene",
    "run_strategy",
    "scene_seed",
    "strategy",
    "summarize",
    "wilson_interval",
]
