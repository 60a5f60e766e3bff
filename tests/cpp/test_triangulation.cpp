#include <gtest/gtest.h>

#include <random>

#include "tabgrasp/triangulation.hpp"
#include "test_helpers.hpp"

using namespace tabgrasp;

namespace {
template <typename Scalar>
Points2<Scalar> observe(const std::vector<PinholeCamera<Scalar>>& cameras,
                        const Points3<Scalar>& points) {
  Points2<Scalar> pixels(cameras.size() * points.rows(), 2);
  for (std::size_t v = 0; v < cameras.size(); ++v) {
    pixels.middleRows(v * points.rows(), points.rows()) = cameras[v].project(points);
  }
  return pixels;
}

void addNoise(Points2<double>& pixels, double sigma, unsigned seed) {
  std::mt19937 generator(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  for (int i = 0; i < pixels.rows(); ++i)
    pixels.row(i) += Eigen::RowVector2d(noise(generator), noise(generator));
}
}  // namespace

template <typename Scalar>
class TriangulationTyped : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(TriangulationTyped, Scalars);

TYPED_TEST(TriangulationTyped, ExactWithoutNoise) {
  using Scalar = TypeParam;
  const auto cameras = fixtures::ringCameras<Scalar>(6);
  const Points3<Scalar> points = fixtures::randomPoints(100, 0.05, 7).cast<Scalar>();
  const auto result = triangulate(cameras, observe(cameras, points));
  const Scalar tolerance = std::is_same<Scalar, float>::value ? Scalar(2e-4) : Scalar(1e-9);
  for (int i = 0; i < points.rows(); ++i) {
    EXPECT_TRUE(result.ok(i));
    EXPECT_LT((result.points.row(i) - points.row(i)).norm(), tolerance);
  }
}

TEST(Triangulation, RefinementNeverIncreasesReprojectionError) {
  const auto cameras = fixtures::ringCameras(4);
  const Points3<double> points = fixtures::randomPoints(200, 0.05, 11);
  Points2<double> pixels = observe(cameras, points);
  addNoise(pixels, 1.0, 5);
  TriangulationOptions<double> linear_only;
  linear_only.max_iterations = 0;
  const auto linear = triangulate(cameras, pixels, linear_only);
  const auto refined = triangulate(cameras, pixels);
  for (int i = 0; i < points.rows(); ++i) {
    EXPECT_LE(refined.reprojection_error.row(i).squaredNorm(),
              linear.reprojection_error.row(i).squaredNorm() + 1e-9);
  }
}

TEST(Triangulation, FlagsParallelRaysAndRejectsOneView) {
  const PinholeCamera<double> camera(fixtures::intrinsics(), Matrix4<double>::Identity(), 640, 480);
  Points2<double> pixels(2, 2);
  pixels << 100, 100, 100, 100;
  const auto result = triangulate<double>({camera, camera}, pixels);
  EXPECT_EQ(result.status[0], TriangulationStatus::kParallelRays);
  EXPECT_THROW(triangulate<double>({camera}, pixels.topRows(1)), std::invalid_argument);
  Points2<double> bad = pixels;
  bad(0, 0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(triangulate<double>({camera, camera}, bad), std::invalid_argument);
}

TEST(TriangulationRobust, LeavesOutTheOneWrongView) {
  const auto cameras = fixtures::ringCameras(5);
  const Points3<double> points = fixtures::randomPoints(60, 0.05, 3);
  Points2<double> pixels = observe(cameras, points);
  const Eigen::Index n = points.rows();
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Index wrong = i % 5;  // a different view misses each point, by 6-14 px
    pixels.row(wrong * n + i) += Eigen::RowVector2d(6.0 + (i % 9), -6.0);
  }
  const auto robust = triangulateRobust(cameras, pixels, 2.0);
  const auto plain = triangulate(cameras, pixels);
  for (Eigen::Index i = 0; i < n; ++i) {
    EXPECT_TRUE(robust.ok(i));
    EXPECT_LT((robust.points.row(i) - points.row(i)).norm(), 1e-9);
    EXPECT_GT((plain.points.row(i) - points.row(i)).norm(), 1e-5);  // least squares is pulled
    for (Eigen::Index v = 0; v < 5; ++v) EXPECT_EQ(robust.inliers(i, v), v != i % 5);
    EXPECT_GT(robust.reprojection_error(i, i % 5), 5.0);
  }
}

TEST(TriangulationRobust, AgreeingViewsGiveTheLeastSquaresPoint) {
  const auto cameras = fixtures::ringCameras(4);
  const Points3<double> points = fixtures::randomPoints(40, 0.05, 8);
  Points2<double> pixels = observe(cameras, points);
  addNoise(pixels, 0.3, 2);
  const auto robust = triangulateRobust(cameras, pixels, 5.0);
  const auto plain = triangulate(cameras, pixels);
  EXPECT_TRUE(robust.inliers.all());
  EXPECT_LT((robust.points - plain.points).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(TriangulationRobust, TwoViewsThatDisagreeAreFlaggedNotDropped) {
  const auto cameras = fixtures::ringCameras(2);
  const Points3<double> point = Points3<double>::Zero(1, 3);
  Points2<double> pixels = observe(cameras, point);
  const auto agreeing = triangulateRobust(cameras, pixels, 1.0);
  EXPECT_TRUE(agreeing.ok(0));
  // Shift one view across its epipolar line (either diagonal: take the worse fit).
  Points2<double> shifted = pixels, other = pixels;
  shifted.row(1) += Eigen::RowVector2d(30, 30);
  other.row(1) += Eigen::RowVector2d(-30, 30);
  if (triangulate(cameras, other).reprojection_error.maxCoeff() >
      triangulate(cameras, shifted).reprojection_error.maxCoeff()) {
    shifted = other;
  }
  const auto robust = triangulateRobust(cameras, shifted, 1.0);
  EXPECT_FALSE(robust.ok(0));
  EXPECT_EQ(robust.inliers.count(), 0);
  EXPECT_LT((robust.points - triangulate(cameras, shifted).points).norm(), 1e-12);
  EXPECT_THROW(triangulateRobust(cameras, shifted, 0.0), std::invalid_argument);
  const auto many = fixtures::ringCameras(static_cast<int>(kMaxRobustViews) + 1);
  EXPECT_THROW(triangulateRobust(many, observe(many, point), 1.0), std::invalid_argument);
}
