#include "bindings.hpp"
#include "tabgrasp/triangulation.hpp"

namespace tabgrasp::bindings {

namespace {

TriangulationOptions<double> options_of(int max_iterations, double min_ray_angle) {
  TriangulationOptions<double> options;
  options.max_iterations = max_iterations;
  options.min_ray_angle = min_ray_angle;
  return options;
}

Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1> status_codes(
    const std::vector<TriangulationStatus>& status) {
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1> codes(status.size());
  for (std::size_t i = 0; i < status.size(); ++i) codes(i) = static_cast<std::uint8_t>(status[i]);
  return codes;
}

}  // namespace

void bind_triangulation(py::module_& module) {
  module.def(
      "triangulate",
      [](const std::vector<PinholeCamera<double>>& cameras, const PixelsIn& pixels,
         int max_iterations, double min_ray_angle) {
        TriangulationResult<double> result;
        {
          py::gil_scoped_release release;
          result = triangulate(cameras, pixels, options_of(max_iterations, min_ray_angle));
        }
        return py::make_tuple(result.points, result.reprojection_error, status_codes(result.status),
                              result.linear_points);
      },
      py::arg("cameras"), py::arg("pixels"), py::arg("max_iterations") = 10,
      py::arg("min_ray_angle") = 1e-3,
      R"doc(Triangulate N points from V views.

pixels is (V * N, 2), view-major. Returns (points (N, 3), reprojection_error (N, V),
status (N,) uint8: 0 ok, 1 behind a camera, 2 parallel rays, 3 ill-conditioned,
linear_points (N, 3)).)doc");
  module.def(
      "triangulate_robust",
      [](const std::vector<PinholeCamera<double>>& cameras, const PixelsIn& pixels,
         double inlier_px, int max_iterations, double min_ray_angle, double min_pair_angle) {
        RobustTriangulationResult<double> result;
        {
          py::gil_scoped_release release;
          result = triangulateRobust(cameras, pixels, inlier_px,
                                     options_of(max_iterations, min_ray_angle), min_pair_angle);
        }
        return py::make_tuple(result.points, result.reprojection_error, status_codes(result.status),
                              result.linear_points, result.inliers);
      },
      py::arg("cameras"), py::arg("pixels"), py::arg("inlier_px"), py::arg("max_iterations") = 10,
      py::arg("min_ray_angle") = 1e-3, py::arg("min_pair_angle") = 0.0,
      R"doc(Triangulate N points from V views, each from the views that agree within inlier_px.

As triangulate, plus inliers (N, V) bool: the views each point was solved from (none when no
two views agree; then the all-view solution is kept). A pair of views whose rays meet at
less than min_pair_angle (radians) proposes no point.)doc");
}

}  // namespace tabgrasp::bindings
