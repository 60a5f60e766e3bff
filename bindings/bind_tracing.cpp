#include "bindings.hpp"
#include "tabgrasp/tracing.hpp"

namespace tabgrasp::bindings {

namespace {

template <typename T>
py::array_t<T> toArray(const std::vector<T>& values) {
  return py::array_t<T>(static_cast<py::ssize_t>(values.size()), values.data());
}

py::dict tracingToDict(const TracingResult<double>& result) {
  py::list cables;
  for (const auto& cable : result.cables) {
    cables.append(
        py::make_tuple(cable.centerline, cable.spline, toArray(cable.indices), cable.segments));
  }
  std::vector<std::int8_t> kinds(result.kinds.size());
  for (std::size_t i = 0; i < kinds.size(); ++i)
    kinds[i] = static_cast<std::int8_t>(result.kinds[i]);
  py::dict out;
  out["cables"] = cables;
  out["labels"] = toArray(result.labels);
  out["obstacle_indices"] = toArray(result.obstacle_indices);
  out["eigenvalues"] = result.eigenvalues;
  out["directions"] = result.directions;
  out["linearity"] = toArray(result.linearity);
  out["kinds"] = toArray(kinds);
  return out;
}

}  // namespace

void bind_tracing(py::module_& module) {
  using Options = TracingOptions<double>;
  py::class_<Options>(module, "TracingOptions", "Settings of trace_cables (see tracing.hpp).")
      .def(py::init<>())
      .def_readwrite("radius", &Options::radius)
      .def_readwrite("ratio", &Options::ratio)
      .def_readwrite("min_neighbours", &Options::min_neighbours)
      .def_readwrite("core_radius", &Options::core_radius)
      .def_readwrite("cone_angle", &Options::cone_angle)
      .def_readwrite("crossing_cone_angle", &Options::crossing_cone_angle)
      .def_readwrite("crossing_share", &Options::crossing_share)
      .def_readwrite("group_radius", &Options::group_radius)
      .def_readwrite("direction_agreement", &Options::direction_agreement)
      .def_readwrite("min_segment_points", &Options::min_segment_points)
      .def_readwrite("max_gap", &Options::max_gap)
      .def_readwrite("max_link_angle", &Options::max_link_angle)
      .def_readwrite("tangent_window", &Options::tangent_window)
      .def_readwrite("spacing", &Options::spacing)
      .def_readwrite("min_cable_length", &Options::min_cable_length)
      .def_readwrite("max_points", &Options::max_points);
  module.def(
      "trace_cables",
      [](const PointsIn& points, const Options& options) {
        TracingResult<double> result;
        {
          py::gil_scoped_release release;  // the points stay referenced by the argument list
          result = traceCables<double>(points, options);
        }
        return tracingToDict(result);
      },
      py::arg("points"), py::arg("options"),
      "Trace cables: dict of cables [(centre line (M, 3), spline, indices, segments)], labels "
      "(N,), obstacle_indices, eigenvalues (N, 3), directions (N, 3), linearity (N,), kinds (N,).");
}

}  // namespace tabgrasp::bindings
