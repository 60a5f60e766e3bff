#include <gtest/gtest.h>

#include "tabgrasp/camera.hpp"
#include "test_helpers.hpp"

using namespace tabgrasp;

TEST(Camera, ProjectsTheOpticalAxisToThePrincipalPoint) {
  const auto camera = fixtures::ringCameras(3)[1];
  Points3<double> origin = Points3<double>::Zero(1, 3);
  const Points2<double> pixel = camera.project(origin);
  EXPECT_NEAR(pixel(0, 0), 319.5, 1e-9);
  EXPECT_NEAR(pixel(0, 1), 239.5, 1e-9);
}

TEST(Camera, RaysPassThroughTheirPoints) {
  const auto camera = fixtures::ringCameras(5)[4];
  const Points3<double> points = fixtures::randomPoints(20, 0.05, 3);
  const Points3<double> directions = camera.rayDirections(camera.project(points));
  for (int i = 0; i < points.rows(); ++i) {
    const Vector3<double> to_point = points.row(i).transpose() - camera.center();
    EXPECT_NEAR(to_point.normalized().dot(directions.row(i).transpose()), 1.0, 1e-12);
  }
}

TEST(Camera, OpenCvExtrinsicsRoundTrip) {
  const auto camera = fixtures::ringCameras(3)[0];
  const auto copy = PinholeCamera<double>::fromOpenCV(camera.K(), camera.R_camera_world(),
                                                      camera.t_camera_world(), 640, 480);
  EXPECT_TRUE(copy.T_world_camera().isApprox(camera.T_world_camera(), 1e-12));
}

TEST(Camera, BehindTheCameraIsInvisible) {
  const auto camera = fixtures::ringCameras(3)[1];
  Points3<double> behind(1, 3);
  behind.row(0) = (camera.center() * 2).transpose();
  EXPECT_FALSE(camera.visible(behind)(0));
  EXPECT_TRUE(std::isnan(camera.project(behind)(0, 0)));
}

TEST(Camera, RejectsBadIntrinsicsAndPoses) {
  Matrix3<double> K = fixtures::intrinsics();
  Matrix4<double> T = Matrix4<double>::Identity();
  EXPECT_THROW(PinholeCamera<double>(K, T, 0, 480), std::invalid_argument);
  T(0, 0) = 2;
  EXPECT_THROW(PinholeCamera<double>(K, T, 640, 480), std::invalid_argument);
  K(0, 0) = -1;
  EXPECT_THROW(PinholeCamera<double>(K, Matrix4<double>::Identity(), 640, 480),
               std::invalid_argument);
}
