// Declarations shared by the binding translation units: one bind_<concept> per header group.
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "tabgrasp/types.hpp"

namespace tabgrasp::bindings {

namespace py = pybind11;

// A C-contiguous float64 (N, 3) array is mapped without a copy; anything else is converted once.
using PointsIn = Eigen::Ref<const Points3<double>>;
using PixelsIn = Eigen::Ref<const Points2<double>>;

void bind_camera(py::module_& module);
void bind_triangulation(py::module_& module);
void bind_kdtree(py::module_& module);
void bind_spline(py::module_& module);
void bind_planner(py::module_& module);
void bind_raycast(py::module_& module);
void bind_tracing(py::module_& module);

}  // namespace tabgrasp::bindings
