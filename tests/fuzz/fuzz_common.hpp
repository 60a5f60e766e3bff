// Shared pieces of the libFuzzer harnesses: structured values from the fuzzer's bytes (sizes,
// special floating-point values, duplicates, huge coordinates) and the checks.
#pragma once

#include <fuzzer/FuzzedDataProvider.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <memory>
#include <stdexcept>
#include <vector>

#include "tabgrasp/camera.hpp"
#include "tabgrasp/types.hpp"

namespace tabgrasp::fuzz {

/// An invariant failure is a finding: print it and abort, which libFuzzer reports as a crash.
#define FUZZ_CHECK(condition, ...)                                                               \
  do {                                                                                           \
    if (!(condition)) {                                                                          \
      std::fprintf(stderr, "invariant failed at %s:%d: %s\n  ", __FILE__, __LINE__, #condition); \
      std::fprintf(stderr, __VA_ARGS__);                                                         \
      std::fprintf(stderr, "\n");                                                                \
      std::abort();                                                                              \
    }                                                                                            \
  } while (0)

/// Runs `call`; std::invalid_argument is the documented answer to bad input and ends the run.
/// Any other exception escapes, and libFuzzer reports it (a finding).
template <typename Call>
bool acceptsInput(Call&& call) {
  try {
    call();
    return true;
  } catch (const std::invalid_argument&) {
    return false;
  }
}

/// `scale` when it is a usable range half-width, else 1.
inline double usableScale(double scale) { return std::isfinite(scale) && scale > 0 ? scale : 1.0; }

/// A double, mostly in [-scale, scale], sometimes a special value.
inline double pickScalar(FuzzedDataProvider& data, double scale) {
  scale = usableScale(scale);
  constexpr double kInf = std::numeric_limits<double>::infinity();
  constexpr double kSpecial[] = {0.0,
                                 -0.0,
                                 1.0,
                                 -1.0,
                                 std::numeric_limits<double>::quiet_NaN(),
                                 kInf,
                                 -kInf,
                                 1e300,
                                 -1e300,
                                 std::numeric_limits<double>::max(),
                                 std::numeric_limits<double>::lowest(),
                                 std::numeric_limits<double>::min(),
                                 std::numeric_limits<double>::denorm_min(),
                                 1e-300,
                                 1e12,
                                 -1e12};
  const std::uint8_t kind = data.ConsumeIntegral<std::uint8_t>();
  if (kind < 16) return kSpecial[kind];
  return data.ConsumeFloatingPointInRange<double>(-scale, scale);
}

/// A strictly positive double around `typical`, sometimes off by orders of magnitude or special.
inline double pickPositive(FuzzedDataProvider& data, double typical) {
  const std::uint8_t kind = data.ConsumeIntegral<std::uint8_t>();
  if (kind < 24) return pickScalar(data, typical);
  if (kind < 48) return typical * std::pow(10.0, data.ConsumeIntegralInRange<int>(-12, 12));
  return typical * data.ConsumeFloatingPointInRange<double>(0.25, 4.0);
}

/// Up to `max_rows` points around `centre` within `scale`; some repeat an earlier point, some
/// are special values.
inline Points3<double> pickPoints(FuzzedDataProvider& data, int max_rows, double scale,
                                  const Vector3<double>& centre = Vector3<double>::Zero()) {
  scale = usableScale(scale);
  const int rows = data.ConsumeIntegralInRange<int>(0, max_rows);
  Points3<double> points(rows, 3);
  for (int i = 0; i < rows; ++i) {
    const std::uint8_t kind = data.ConsumeIntegral<std::uint8_t>();
    if (kind < 24 && i > 0) {
      points.row(i) = points.row(data.ConsumeIntegralInRange<int>(0, i - 1));  // duplicate
    } else if (kind < 32) {
      for (int a = 0; a < 3; ++a) points(i, a) = pickScalar(data, scale);
    } else {
      for (int a = 0; a < 3; ++a) {
        points(i, a) = centre(a) + data.ConsumeFloatingPointInRange<double>(-scale, scale);
      }
    }
  }
  return points;
}

inline Vector3<double> pickVector(FuzzedDataProvider& data, double scale,
                                  const Vector3<double>& centre = Vector3<double>::Zero()) {
  scale = usableScale(scale);
  Vector3<double> v;
  for (int a = 0; a < 3; ++a) {
    v(a) = data.ConsumeBool() ? pickScalar(data, scale)
                              : centre(a) + data.ConsumeFloatingPointInRange<double>(-scale, scale);
  }
  return v;
}

/// OpenCV-convention pose of a camera at `eye` looking at `target`, world z up (NaN when the
/// eye is on the target or looks straight up or down: the camera then refuses it).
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

/// Cameras about `distance` from the origin looking at it, some degenerate: an eye on the
/// target, a repeated pose, a random rotation, odd intrinsics. Throws std::invalid_argument
/// (from the camera) when the fuzzer picked an invalid one.
inline std::vector<PinholeCamera<double>> pickCameras(FuzzedDataProvider& data, int count,
                                                      double distance, int max_size) {
  std::vector<PinholeCamera<double>> cameras;
  for (int c = 0; c < count; ++c) {
    const std::uint8_t kind = data.ConsumeIntegral<std::uint8_t>();
    if (kind < 16 && !cameras.empty()) {  // the same camera twice: a zero baseline
      cameras.push_back(cameras[data.ConsumeIntegralInRange<std::size_t>(0, cameras.size() - 1)]);
      continue;
    }
    const int width = data.ConsumeIntegralInRange<int>(kind < 20 ? -1 : 1, max_size);
    const int height = data.ConsumeIntegralInRange<int>(kind < 20 ? -1 : 1, max_size);
    Matrix3<double> K = Matrix3<double>::Identity();
    K(0, 0) = pickPositive(data, 0.8 * max_size);
    K(1, 1) = data.ConsumeBool() ? K(0, 0) : pickPositive(data, 0.8 * max_size);
    K(0, 2) = 0.5 * (width - 1) + data.ConsumeFloatingPointInRange<double>(-2.0, 2.0);
    K(1, 2) = 0.5 * (height - 1) + data.ConsumeFloatingPointInRange<double>(-2.0, 2.0);
    if (data.ConsumeIntegral<std::uint8_t>() < 16) K(0, 1) = pickScalar(data, 1.0);
    if (data.ConsumeIntegral<std::uint8_t>() < 4) K(2, 2) = pickScalar(data, 1.0);
    Matrix4<double> T;
    if (kind < 40) {  // any rotation, any position
      Eigen::Quaterniond q(pickScalar(data, 1.0), pickScalar(data, 1.0), pickScalar(data, 1.0),
                           pickScalar(data, 1.0));
      q.normalize();
      T.setIdentity();
      T.topLeftCorner<3, 3>() = q.toRotationMatrix();
      T.topRightCorner<3, 1>() = pickVector(data, distance);
    } else {
      const Vector3<double> direction = pickVector(data, 1.0);
      Vector3<double> eye = Vector3<double>::Zero();
      if (data.ConsumeIntegral<std::uint8_t>() >= 8) {
        eye = (distance * data.ConsumeFloatingPointInRange<double>(0.1, 4.0)) *
              direction.normalized();
      }
      T = lookAt(eye, Vector3<double>::Zero());
    }
    cameras.emplace_back(K, T, width, height);
  }
  return cameras;
}

inline double largestMagnitude(const Points3<double>& points) {
  return points.rows() == 0 ? 0.0 : points.cwiseAbs().maxCoeff();
}

}  // namespace tabgrasp::fuzz
