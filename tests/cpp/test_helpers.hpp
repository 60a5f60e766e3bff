#pragma once

#include <Eigen/Geometry>
#include <random>
#include <vector>

#include "tabgrasp/camera.hpp"

namespace tabgrasp::fixtures {

inline Matrix3<double> intrinsics() {
  Matrix3<double> K;
  K << 600, 0, 319.5, 0, 600, 239.5, 0, 0, 1;
  return K;
}

/// OpenCV-convention pose of a camera at `eye` looking at `target` with world z up.
inline Matrix4<double> lookAt(const Vector3<double>& eye, const Vector3<double>& target) {
  const Vector3<double> forward = (target - eye).normalized();
  const Vector3<double> right = forward.cross(Vector3<double>::UnitZ()).normalized();
  const Vector3<double> down = forward.cross(right);
  Matrix4<double> T = Matrix4<double>::Identity();
  T.block<3, 1>(0, 0) = right;
  T.block<3, 1>(0, 1) = down;
  T.block<3, 1>(0, 2) = forward;
  T.block<3, 1>(0, 3) = eye;
  return T;
}

template <typename Scalar = double>
std::vector<PinholeCamera<Scalar>> ringCameras(int count) {
  std::vector<PinholeCamera<Scalar>> cameras;
  for (int i = 0; i < count; ++i) {
    const double angle = -0.5 + 1.0 * i / (count - 1);
    const Vector3<double> eye(0.4 * std::sin(angle), -0.4 * std::cos(angle), 0.05);
    cameras.emplace_back(intrinsics().cast<Scalar>(),
                         lookAt(eye, Vector3<double>::Zero()).cast<Scalar>(), 640, 480);
  }
  return cameras;
}

inline Points3<double> randomPoints(int n, double half_width, unsigned seed) {
  std::mt19937 generator(seed);
  std::uniform_real_distribution<double> uniform(-half_width, half_width);
  Points3<double> points(n, 3);
  for (int i = 0; i < n; ++i)
    points.row(i) << uniform(generator), uniform(generator), uniform(generator);
  return points;
}

}  // namespace tabgrasp::fixtures
