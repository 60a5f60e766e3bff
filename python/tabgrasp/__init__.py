"""tabgrasp: reach and reseat optical transceivers in a switch covered by fiber cables.

The geometric kernels are compiled C++ (``tabgrasp._core``); this package is the public API.
Subpackages: :mod:`tabgrasp.sim` (MuJoCo scenes), :mod:`tabgrasp.bench` (benchmarks).
"""

from .camera import Camera
from .kdtree import KDTree
from .planning import (
    PLAN_STATUSES,
    Plan,
    PlannerConfig,
    densify_polyline,
    move_allowed,
    plan_pregrasp,
    select_target_cable,
)
from .spline import CubicSpline3
from .tracing import TracedCable, Tracing, trace_cables
from .triangulation import (
    STATUS_NAMES,
    RobustTriangulation,
    Triangulation,
    triangulate,
    triangulate_robust,
)

__version__ = "0.1.0"

__all__ = [
    "Camera",
    "CubicSpline3",
    "KDTree",
    "PLAN_STATUSES",
    "Plan",
    "PlannerConfig",
    "RobustTriangulation",
    "STATUS_NAMES",
    "TracedCable",
    "Tracing",
    "Triangulation",
    "__version__",
    "densify_polyline",
    "move_allowed",
    "plan_pregrasp",
    "select_target_cable",
    "trace_cables",
    "triangulate",
    "triangulate_robust",
]
