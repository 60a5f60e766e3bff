#include <gtest/gtest.h>

#include <cmath>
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

TEST(TriangulationRobust, ANarrowPairCannotTakeThePointOver) {
  // Camera A looks from 2 cm above C (rays at ~6 degrees, as one camera from two looks), B
  // from 30 degrees to the side. A sees
  // a wrong point Q far along C's ray through the true point P, so A and C agree exactly on Q;
  // B sees P with a little noise. Without the angle check the exact narrow pair wins (its MSAC
  // sum is the capped B alone); with it, B and C give P back.
  const Vector3<double> target = Vector3<double>::Zero();
  const Vector3<double> eye_a(0.0, -0.2, 0.05), eye_c(0.0, -0.2, 0.03);
  const Vector3<double> eye_b(0.2 * std::sin(0.52), -0.2 * std::cos(0.52), 0.03);
  std::vector<PinholeCamera<double>> cameras;
  for (const auto& eye : {eye_a, eye_b, eye_c})
    cameras.emplace_back(fixtures::intrinsics(), fixtures::lookAt(eye, target), 640, 480);
  Points3<double> truth(1, 3), wrong(1, 3);
  truth << 0.001, 0.002, -0.001;
  wrong = truth + 0.04 * (truth - eye_c.transpose()).normalized();  // 4 cm along C's ray
  Points2<double> pixels(3, 2);
  pixels.row(0) = cameras[0].project(wrong);
  pixels.row(1) = cameras[1].project(truth) + Eigen::RowVector2d(0.3, -0.2);
  pixels.row(2) = cameras[2].project(truth);
  ASSERT_LT((cameras[2].project(wrong) - pixels.row(2)).norm(), 1e-6);  // C cannot tell

  const auto taken_over = triangulateRobust(cameras, pixels, 3.0);
  EXPECT_LT((taken_over.points.row(0) - wrong).norm(), 1e-6);
  EXPECT_FALSE(taken_over.inliers(0, 1));

  const double pi = std::acos(-1.0), ten_degrees = pi / 18.0;
  const auto checked = triangulateRobust(cameras, pixels, 3.0, {}, ten_degrees);
  EXPECT_TRUE(checked.ok(0));
  EXPECT_LT((checked.points.row(0) - truth).norm(), 1e-3);  // B's 0.36 px noise: ~0.2 mm
  EXPECT_FALSE(checked.inliers(0, 0));
  EXPECT_TRUE(checked.inliers(0, 1));
  EXPECT_TRUE(checked.inliers(0, 2));
  EXPECT_THROW(triangulateRobust(cameras, pixels, 3.0, {}, -0.1), std::invalid_argument);
  EXPECT_THROW(triangulateRobust(cameras, pixels, 3.0, {}, pi), std::invalid_argument);
}
