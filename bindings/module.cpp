// tabgrasp._core: the private compiled module. The public API is the Python package around it.
#include "bindings.hpp"

PYBIND11_MODULE(_core, module) {
  module.doc() = "Compiled geometric kernels of tabgrasp (private; use the tabgrasp package).";
  using namespace tabgrasp::bindings;
  bind_camera(module);
  bind_triangulation(module);
  bind_kdtree(module);
  bind_spline(module);
  bind_planner(module);
  bind_raycast(module);
  bind_tracing(module);
}
