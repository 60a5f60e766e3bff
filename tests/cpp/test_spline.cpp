#include <gtest/gtest.h>

#include "tabgrasp/spline.hpp"

using namespace tabgrasp;

namespace {
Points3<double> straightLine(int n) {
  Points3<double> points(n, 3);
  for (int i = 0; i < n; ++i) points.row(i) << 0.1 * i / (n - 1), -0.02 * i / (n - 1), 0.05;
  return points;
}
}  // namespace

TEST(Spline, ReproducesAStraightLineExactly) {
  const Points3<double> points = straightLine(20);
  const auto spline = CubicSpline3<double>::fit(points);
  const double length = (points.row(19) - points.row(0)).norm();
  EXPECT_NEAR(spline.length(), length, 1e-12);
  for (double t : {0.0, 0.25, 0.5, 1.0}) {
    const Vector3<double> expected =
        points.row(0).transpose() + t * (points.row(19) - points.row(0)).transpose();
    EXPECT_LT((spline.evaluate(t) - expected).norm(), 1e-12);
    EXPECT_NEAR(spline.tangent(t).norm(), length, 1e-9);
  }
}

TEST(Spline, ProjectionOfAnOffsetPointIsItsDistance) {
  const auto spline = CubicSpline3<double>::fit(straightLine(10));
  const Vector3<double> query(0.05, -0.01, 0.08);  // on the line at t = 0.5, then 3 cm up
  const auto projection = spline.project(query);
  EXPECT_NEAR(projection.distance, 0.03, 1e-9);
  EXPECT_NEAR(projection.parameter, 0.5, 1e-6);
}

TEST(Spline, RejectsDegenerateFits) {
  EXPECT_THROW(CubicSpline3<double>::fit(straightLine(3)), std::invalid_argument);
  Points3<double> same = Points3<double>::Zero(6, 3);
  EXPECT_THROW(CubicSpline3<double>::fit(same), std::invalid_argument);
  SplineFitOptions<double> options;
  options.n_control = 30;
  EXPECT_THROW(CubicSpline3<double>::fit(straightLine(10), options), std::invalid_argument);
}
