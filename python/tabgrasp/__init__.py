"""tabgrasp: reach and reseat optical transceivers in a switch covered by fiber cables.

The geometric kernels are compiled C++ (``tabgrasp._core``); this package is the public API.
Subpackages: :mod:`tabgrasp.sim` (MuJoCo scenes), :mod:`tabgrasp.bench` (benchmarks).
"""

from .camera import Camera
from .kdtree import KDTree
from .spline import CubicSpline3
from .triangulation import STATUS_NAMES, Triangulation, triangulate

__version__ = "0.1.0"

__all__ = ["Camera", "CubicSpline3", "KDTree", "STATUS_NAMES", "Triangulation", "triangulate",
           "__version__"]
