#include "bindings.hpp"
#include "tabgrasp/triangulation.hpp"

namespace tabgrasp::bindings {

void bind_triangulation(py::module_& module) {
  module.def(
      "triangulate",
      [](const std::vector<PinholeCamera<double>>& cameras, const PixelsIn& pixels,
         int max_iterations, double min_ray_angle) {
        TriangulationOptions<double> options;
        options.max_iterations = max_iterations;
        options.min_ray_angle = min_ray_angle;
        TriangulationResult<double> result;
        {
          py::gil_scoped_release release;
          result = triangulate(cameras, pixels, options);
        }
        Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1> status(result.status.size());
        for (std::size_t i = 0; i < result.status.size(); ++i) {
          status(i) = static_cast<std::uint8_t>(result.status[i]);
        }
        return py::make_tuple(result.points, result.reprojection_error, status,
                              result.linear_points);
      },
      py::arg("cameras"), py::arg("pixels"), py::arg("max_iterations") = 10,
      py::arg("min_ray_angle") = 1e-3,
      R"doc(Triangulate N points from V views.

pixels is (V * N, 2), view-major. Returns (points (N, 3), reprojection_error (N, V),
status (N,) uint8: 0 ok, 1 behind a camera, 2 parallel rays, 3 ill-conditioned,
linear_points (N, 3)).)doc");
}

}  // namespace tabgrasp::bindings
