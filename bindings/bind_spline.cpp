#include "bindings.hpp"
#include "tabgrasp/spline.hpp"

namespace tabgrasp::bindings {

void bind_spline(py::module_& module) {
  using Spline = CubicSpline3<double>;
  using Parameters = Eigen::Ref<const Eigen::VectorXd>;
  py::class_<Spline>(module, "CubicSpline3", "Clamped cubic B-spline in 3D, parameter in [0, 1].")
      .def(py::init<std::vector<double>, Points3<double>>(), py::arg("knots"),
           py::arg("control_points"))
      .def_static(
          "fit",
          [](const PointsIn& points, int n_control, double smoothing) {
            SplineFitOptions<double> options;
            options.n_control = n_control;
            options.smoothing = smoothing;
            std::vector<double> parameters;
            Spline spline = Spline::fit(points, options, &parameters);
            return py::make_tuple(std::move(spline), py::array(py::cast(parameters)));
          },
          py::arg("points"), py::arg("n_control") = 0, py::arg("smoothing") = 0.0,
          "Least-squares fit; returns (spline, chord-length parameters (N,)).")
      .def_property_readonly("knots", &Spline::knots)
      .def_property_readonly("control_points", &Spline::controlPoints)
      .def_property_readonly("length", &Spline::length)
      .def(
          "evaluate",
          [](const Spline& spline, const Parameters& t) {
            Points3<double> points(t.size(), 3);
            for (Eigen::Index i = 0; i < t.size(); ++i) points.row(i) = spline.evaluate(t(i));
            return points;
          },
          py::arg("t"), "Points (M, 3) at parameters t (M,).")
      .def(
          "tangent",
          [](const Spline& spline, const Parameters& t) {
            Points3<double> tangents(t.size(), 3);
            for (Eigen::Index i = 0; i < t.size(); ++i) tangents.row(i) = spline.tangent(t(i));
            return tangents;
          },
          py::arg("t"), "Derivatives dC/dt (M, 3) at parameters t (M,).")
      .def(
          "project",
          [](const Spline& spline, const PointsIn& points) {
            Eigen::VectorXd distances(points.rows()), parameters(points.rows());
            Points3<double> closest(points.rows(), 3);
            {
              py::gil_scoped_release release;
              for (Eigen::Index i = 0; i < points.rows(); ++i) {
                const auto projection = spline.project(points.row(i).transpose());
                distances(i) = projection.distance;
                parameters(i) = projection.parameter;
                closest.row(i) = projection.closest.transpose();
              }
            }
            return py::make_tuple(distances, parameters, closest);
          },
          py::arg("points"), "(distances (N,), parameters (N,), closest points (N, 3)).");
}

}  // namespace tabgrasp::bindings
