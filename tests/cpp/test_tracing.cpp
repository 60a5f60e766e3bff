#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "tabgrasp/tracing.hpp"

using namespace tabgrasp;

namespace {

constexpr double kCableRadius = 0.001;
constexpr double kPi = 3.14159265358979323846;

/// `count` points on the surface of a straight tube of kCableRadius from `start` to `end`,
/// uniform along it and around it, with Gaussian noise.
Points3<double> straightTube(const Vector3<double>& start, const Vector3<double>& end, int count,
                             unsigned seed, double noise = 1e-4) {
  std::mt19937 generator(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> jitter(0.0, noise);
  const Vector3<double> axis = (end - start).normalized();
  const Vector3<double> helper =
      std::abs(axis.z()) < 0.9 ? Vector3<double>::UnitZ() : Vector3<double>::UnitX();
  const Vector3<double> u = axis.cross(helper).normalized(), w = axis.cross(u);
  Points3<double> points(count, 3);
  for (int i = 0; i < count; ++i) {
    const double along = unit(generator), angle = 2.0 * kPi * unit(generator);
    const Vector3<double> point =
        start + along * (end - start) + kCableRadius * (std::cos(angle) * u + std::sin(angle) * w) +
        Vector3<double>(jitter(generator), jitter(generator), jitter(generator));
    points.row(i) = point.transpose();
  }
  return points;
}

Points3<double> stack(const Points3<double>& a, const Points3<double>& b) {
  Points3<double> both(a.rows() + b.rows(), 3);
  both << a, b;
  return both;
}

/// Distance from `point` to the segment [start, end].
double toSegment(const Vector3<double>& point, const Vector3<double>& start,
                 const Vector3<double>& end) {
  const Vector3<double> span = end - start;
  const double t = std::clamp((point - start).dot(span) / span.squaredNorm(), 0.0, 1.0);
  return (point - (start + t * span)).norm();
}

/// Largest distance from a sample of the cable's spline to the true segment.
double splineToTruth(const TracedCable<double>& cable, const Vector3<double>& start,
                     const Vector3<double>& end) {
  const Points3<double> samples = cable.spline.sample(300);
  double worst = 0.0;
  for (Eigen::Index k = 0; k < samples.rows(); ++k)
    worst = std::max(worst, toSegment(samples.row(k).transpose(), start, end));
  return worst;
}

/// Share of the cable's points that come from rows [begin, end) of the input.
double shareFrom(const TracedCable<double>& cable, std::int64_t begin, std::int64_t end) {
  const auto inside = std::count_if(cable.indices.begin(), cable.indices.end(),
                                    [&](std::int64_t i) { return i >= begin && i < end; });
  return double(inside) / double(cable.indices.size());
}

}  // namespace

TEST(Tracing, StraightTubeHasTheClosedFormPcaAndOneCable) {
  const Vector3<double> start(0, 0, 0), end(0.2, 0, 0);
  const auto points = straightTube(start, end, 8000, 1, 0.0);
  TracingOptions<double> options;
  const auto result = traceCables<double>(points, options);
  // Away from the ends the neighbourhood is the tube within +-radius of the point: variance
  // radius^2 / 3 along it, r^2 / 2 across it.
  const double axial = options.radius * options.radius / 3.0;
  const double across = kCableRadius * kCableRadius / 2.0;
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    if (points(i, 0) < options.radius || points(i, 0) > 0.2 - options.radius) continue;
    EXPECT_NEAR(result.eigenvalues(i, 0), axial, 0.1 * axial);
    EXPECT_NEAR(result.eigenvalues(i, 1), across, 0.3 * across);
    EXPECT_GT(result.linearity[i], 50.0);
    EXPECT_GT(std::abs(result.directions(i, 0)), std::cos(1.5 * kPi / 180.0));
    EXPECT_EQ(result.kinds[i], PointKind::kTube);
  }
  ASSERT_EQ(result.cables.size(), 1u);
  EXPECT_TRUE(result.obstacle_indices.empty());
  EXPECT_LT(splineToTruth(result.cables[0], start, end), 0.5e-3);
  EXPECT_NEAR(result.cables[0].spline.length(), 0.2, 0.006);
}

TEST(Tracing, CrossingAt40DegreesGivesTwoPureCables) {
  const double angle = 40.0 * kPi / 180.0;
  const Vector3<double> a0(-0.1, 0, 0), a1(0.1, 0, 0);
  const Vector3<double> direction(std::cos(angle), std::sin(angle), 0.0), lift(0, 0, 0.002);
  const Vector3<double> b0 = -0.1 * direction + lift, b1 = 0.1 * direction + lift;
  const auto points = stack(straightTube(a0, a1, 4000, 2), straightTube(b0, b1, 4000, 3));
  const auto result = traceCables<double>(points);
  ASSERT_EQ(result.cables.size(), 2u);
  int from_a = 0;
  for (const auto& cable : result.cables) {
    const double share_a = shareFrom(cable, 0, 4000);
    const bool is_a = share_a > 0.5;
    from_a += is_a;
    EXPECT_GE(std::max(share_a, 1.0 - share_a), 0.95);
    EXPECT_LT(is_a ? splineToTruth(cable, a0, a1) : splineToTruth(cable, b0, b1), 1e-3);
    EXPECT_EQ(cable.segments, 2);  // split at the crossing, linked across it
  }
  EXPECT_EQ(from_a, 1);
  const auto crossings = std::count(result.kinds.begin(), result.kinds.end(), PointKind::kCrossing);
  EXPECT_GT(crossings, 0);
}

TEST(Tracing, IsotropicBlobIsAnObstacle) {
  std::mt19937 generator(4);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Points3<double> points(2000, 3);
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const Vector3<double> direction =
        Vector3<double>(normal(generator), normal(generator), normal(generator)).normalized();
    points.row(i) = (0.02 * std::cbrt(unit(generator)) * direction).transpose();
  }
  const auto result = traceCables<double>(points);
  EXPECT_TRUE(result.cables.empty());
  EXPECT_EQ(result.obstacle_indices.size(), 2000u);
  EXPECT_TRUE(std::all_of(result.labels.begin(), result.labels.end(), [](int l) { return l < 0; }));
  EXPECT_LT(*std::max_element(result.linearity.begin(), result.linearity.end()), 2.5);
}

TEST(Tracing, GapIsBridgedButRightAngledEndsAreNot) {
  // One cable with a 20 mm gap: linked, and the bridge follows the cable.
  const auto left = straightTube({-0.1, 0, 0}, {-0.01, 0, 0}, 1800, 5);
  const auto right = straightTube({0.01, 0, 0}, {0.1, 0, 0}, 1800, 6);
  const auto gapped = traceCables<double>(stack(left, right));
  ASSERT_EQ(gapped.cables.size(), 1u);
  EXPECT_EQ(gapped.cables[0].segments, 2);
  for (double x = -0.01; x <= 0.01; x += 0.001) {
    EXPECT_LT(gapped.cables[0].spline.project(Vector3<double>(x, 0, 0)).distance, 1e-3);
  }
  // The same gap between ends that point 90 degrees apart: two cables.
  const auto up = straightTube({0.0, 0.01, 0}, {0.0, 0.1, 0}, 1800, 7);
  const auto bent = traceCables<double>(stack(left, up));
  ASSERT_EQ(bent.cables.size(), 2u);
  EXPECT_EQ(bent.cables[0].segments, 1);
  EXPECT_EQ(bent.cables[1].segments, 1);
}

TEST(Tracing, SameOutputForAnyPointOrder) {
  const auto points = stack(straightTube({-0.1, 0, 0}, {0.1, 0, 0}, 2000, 8),
                            straightTube({-0.07, -0.07, 0.002}, {0.07, 0.07, 0.002}, 2000, 9));
  const auto first = traceCables<double>(points);
  const auto again = traceCables<double>(points);
  EXPECT_EQ(first.labels, again.labels);

  std::vector<Eigen::Index> order(points.rows());
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), std::mt19937(10));
  Points3<double> shuffled(points.rows(), 3);
  for (Eigen::Index k = 0; k < points.rows(); ++k) shuffled.row(k) = points.row(order[k]);
  const auto other = traceCables<double>(shuffled);
  ASSERT_EQ(other.cables.size(), first.cables.size());
  for (std::size_t c = 0; c < first.cables.size(); ++c) {
    std::vector<std::int64_t> original;
    for (std::int64_t i : other.cables[c].indices) original.push_back(order[i]);
    std::sort(original.begin(), original.end());
    EXPECT_EQ(original, first.cables[c].indices);
    ASSERT_EQ(other.cables[c].centerline.rows(), first.cables[c].centerline.rows());
    EXPECT_TRUE(other.cables[c].centerline.isApprox(first.cables[c].centerline, 1e-9));
  }
}

TEST(Tracing, RejectsInvalidInput) {
  const auto points = straightTube({0, 0, 0}, {0.05, 0, 0}, 200, 11);
  EXPECT_THROW(traceCables<double>(Points3<double>(0, 3)), std::invalid_argument);
  Points3<double> broken = points;
  broken(3, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(traceCables<double>(broken), std::invalid_argument);
  const auto rejects = [&](auto&& change) {
    TracingOptions<double> options;
    change(options);
    EXPECT_THROW(traceCables<double>(points, options), std::invalid_argument);
  };
  rejects([](auto& o) { o.radius = 0.0; });
  rejects([](auto& o) { o.radius = std::numeric_limits<double>::infinity(); });
  rejects([](auto& o) { o.ratio = 1.0; });
  rejects([](auto& o) { o.min_neighbours = 2; });
  rejects([](auto& o) { o.direction_agreement = 1.5; });
  rejects([](auto& o) { o.spacing = 0.0; });
  rejects([](auto& o) { o.max_points = 100; });
  rejects([](auto& o) { o.spacing = 1e-12; });  // would need a centre line of 5e10 points
}
