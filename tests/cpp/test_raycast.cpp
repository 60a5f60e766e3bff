#include <gtest/gtest.h>

#include <limits>

#include "tabgrasp/raycast.hpp"
#include "test_helpers.hpp"

using namespace tabgrasp;

namespace {
/// Masks marking the 5 x 5 pixels around the projection of `point` in each camera.
std::vector<std::vector<std::uint8_t>> blobMasks(const std::vector<PinholeCamera<double>>& cameras,
                                                 const Vector3<double>& point) {
  std::vector<std::vector<std::uint8_t>> masks;
  for (const auto& camera : cameras) {
    std::vector<std::uint8_t> mask(camera.width() * camera.height(), 0);
    const auto pixel = camera.projectPoint(point);
    const int u0 = static_cast<int>(std::lround(pixel.x())),
              v0 = static_cast<int>(std::lround(pixel.y()));
    for (int v = v0 - 2; v <= v0 + 2; ++v)
      for (int u = u0 - 2; u <= u0 + 2; ++u) mask[v * camera.width() + u] = 1;
    masks.push_back(std::move(mask));
  }
  return masks;
}

std::vector<MaskView> views(const std::vector<std::vector<std::uint8_t>>& masks, int width,
                            int height) {
  std::vector<MaskView> result;
  for (const auto& mask : masks) result.push_back({mask.data(), width, height});
  return result;
}
}  // namespace

TEST(Raycast, KeepsOnlySamplesNearTheSeenPoint) {
  const auto cameras = fixtures::ringCameras(3);
  const Vector3<double> point(0.01, 0.0, 0.005);
  const auto masks = blobMasks(cameras, point);
  RaycastOptions<double> options;
  options.near = 0.3;
  options.far = 0.5;
  const auto result = reconstructLocal(cameras, views(masks, 640, 480), 1, options);
  ASSERT_GT(result.points.rows(), 0);
  double farthest = 0;
  for (Eigen::Index i = 0; i < result.points.rows(); ++i) {
    farthest = std::max(farthest, (result.points.row(i).transpose() - point).norm());
  }
  // Measured 3.81 mm (97 samples, the visual hull of a 5 x 5 px blob); bound 4.5 mm (margin
  // 0.7 mm). The bound was 1 cm: a hull twice as deep would have passed.
  EXPECT_LT(farthest, 0.0045);
  options.threads = 1;
  const auto single = reconstructLocal(cameras, views(masks, 640, 480), 1, options);
  EXPECT_TRUE(single.points.isApprox(result.points));
}

// fuzz_raycast: with the colour test off, a colour_tolerance of -inf was still squared and cast
// to int (undefined behaviour: UBSan "inf is outside the range of representable values of type
// 'int'"); an unused tolerance must not matter. A depth range of 1e300 m at 1 mm steps made
// the samples per ray overflow int64 before max_samples could bound them: refused instead.
TEST(Raycast, AnUnusedColourToleranceIsNotReadAndHugeDepthRangesAreRefused) {
  const auto cameras = fixtures::ringCameras(3);
  const auto masks = blobMasks(cameras, Vector3<double>(0.01, 0.0, 0.005));
  RaycastOptions<double> options;
  options.near = 0.3;
  options.far = 0.5;
  const auto plain = reconstructLocal(cameras, views(masks, 640, 480), 1, options);
  for (double tolerance :
       {-std::numeric_limits<double>::infinity(), std::numeric_limits<double>::quiet_NaN()}) {
    options.colour_tolerance = tolerance;
    const auto result = reconstructLocal(cameras, views(masks, 640, 480), 1, options);
    EXPECT_TRUE(result.points.isApprox(plain.points));
  }
  options.colour_tolerance = 60;
  options.far = 1e300;
  EXPECT_THROW(reconstructLocal(cameras, views(masks, 640, 480), 1, options),
               std::invalid_argument);
}

TEST(Raycast, RejectsMismatchedInput) {
  const auto cameras = fixtures::ringCameras(2);
  const auto masks = blobMasks(cameras, Vector3<double>::Zero());
  EXPECT_THROW(reconstructLocal(cameras, views(masks, 320, 480), 0), std::invalid_argument);
  EXPECT_THROW(reconstructLocal(cameras, views(masks, 640, 480), 2), std::invalid_argument);
  RaycastOptions<double> options;
  options.far = options.near;
  EXPECT_THROW(reconstructLocal(cameras, views(masks, 640, 480), 0, options),
               std::invalid_argument);
}
