#include "bindings.hpp"
#include "tabgrasp/camera.hpp"

namespace tabgrasp::bindings {

void bind_camera(py::module_& module) {
  using Camera = PinholeCamera<double>;
  py::class_<Camera>(module, "Camera", "Pinhole camera in the OpenCV convention.")
      .def(py::init<const Matrix3<double>&, const Matrix4<double>&, int, int>(), py::arg("K"),
           py::arg("T_world_camera"), py::arg("width"), py::arg("height"))
      .def_static("from_opencv", &Camera::fromOpenCV, py::arg("K"), py::arg("R"), py::arg("t"),
                  py::arg("width"), py::arg("height"),
                  "Camera from OpenCV extrinsics x_camera = R @ x_world + t.")
      .def_property_readonly("K", &Camera::K)
      .def_property_readonly("T_world_camera", &Camera::T_world_camera)
      .def_property_readonly("width", &Camera::width)
      .def_property_readonly("height", &Camera::height)
      .def_property_readonly("center", &Camera::center)
      .def("projection_matrix", &Camera::projectionMatrix, "(3, 4) matrix K [R | t].")
      .def(
          "project",
          [](const Camera& camera, const PointsIn& points) { return camera.project(points); },
          py::arg("points"), "Pixels (N, 2) of world points (N, 3); NaN behind the camera.")
      .def(
          "depth",
          [](const Camera& camera, const PointsIn& points) { return camera.depth(points); },
          py::arg("points"), "Camera-frame z (N,) of world points (N, 3).")
      .def(
          "visible",
          [](const Camera& camera, const PointsIn& points) {
            return Eigen::Array<bool, Eigen::Dynamic, 1>(camera.visible(points));
          },
          py::arg("points"), "True (N,) where a point is in front and inside the image.")
      .def(
          "ray_directions",
          [](const Camera& camera, const PixelsIn& pixels) { return camera.rayDirections(pixels); },
          py::arg("pixels"), "World unit directions (N, 3) of the rays through pixels (N, 2).");
}

}  // namespace tabgrasp::bindings
