"""Planning: the target cable, the pushing planner, the strategies by name, the task loop.

:mod:`.pregrasp` wraps the C++ planner (``include/tabgrasp/planner.hpp``);
:mod:`.strategies` names the planners (``paper``, ``tabgrasp``, the baselines).
"""

from .pregrasp import (
    PLAN_STATUSES,
    Plan,
    PlannerConfig,
    densify_polyline,
    move_allowed,
    plan_pregrasp,
    select_target_cable,
)

__all__ = [
    "PLAN_STATUSES",
    "Plan",
    "PlannerConfig",
    "densify_polyline",
    "move_allowed",
    "plan_pregrasp",
    "select_target_cable",
]
