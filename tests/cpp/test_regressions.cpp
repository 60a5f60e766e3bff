// Regression tests for the findings of the fuzzers (tests/fuzz, docs/reliability.md). Each
// replays the smallest input that showed the fault; `make test-sanitize` runs them under
// ASan + UBSan (with float-cast-overflow), where the original faults abort.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "tabgrasp/box_counter.hpp"
#include "tabgrasp/kdtree.hpp"
#include "tabgrasp/planner.hpp"
#include "tabgrasp/spline.hpp"
#include "tabgrasp/triangulation.hpp"
#include "test_helpers.hpp"

namespace tabgrasp {
namespace {

// fuzz_planner: a cable point 1e12 m from the crop made BoxCounter::insert cast its cell index
// (2e15) to int, which is undefined behaviour (UBSan: "outside the range of representable
// values of type 'int'"). Far points must simply fall outside the grid.
TEST(Regressions, BoxCounterIgnoresFarPoints) {
  BoxCounter<double> counter(Vector3<double>::Zero(), Vector3<double>::Constant(1.0), 0.1);
  Points3<double> points(4, 3);
  points << 0.5, 0.5, 0.5, 1e12, 0.5, 0.5, -1e300, 0.5, 0.5, 0.5, 0.5, 1e300;
  counter.insert(points);
  counter.build();
  EXPECT_EQ(counter.count(Vector3<double>::Zero(), Vector3<double>::Constant(1.0)), 1);
}

TEST(Regressions, PlannerWithFarObstaclePoint) {
  Points3<double> target(1, 3), far(1, 3), none(0, 3);
  target << 0, 0, 0;
  far << 1e12, 0, 0;
  const Vector3<double> goal(0, 0, 0), start(0, -0.04, 0.01), final_goal(0, 0.01, 0);
  const Vector3<double> gripper(0.02, 0.03, 0.006);
  auto config = PlannerConfig<double>::shipped();
  config.resolution = 0.008;
  const Plan<double> with =
      planPregrasp<double>(target, far, start, goal, final_goal, gripper, config);
  const Plan<double> without =
      planPregrasp<double>(target, none, start, goal, final_goal, gripper, config);
  ASSERT_EQ(with.status, PlanStatus::kFound);
  EXPECT_EQ(with.obstacle_points_used, 0);
  EXPECT_TRUE(with.waypoints.isApprox(without.waypoints));
}

// fuzz_triangulation (triangulation-dd90d9cb5730): a robust kOk point lay behind a view. That
// view was not an inlier: the point is solved from the views that agree, and a view that
// sees it behind its image plane disagrees (NaN reprojection error, never an inlier). Two
// cameras see the origin exactly; a third faces away from it and reports the image centre.
TEST(Regressions, RobustPointMayLieBehindALeftOutView) {
  const Vector3<double> truth = Vector3<double>::Zero();
  std::vector<PinholeCamera<double>> cameras = fixtures::ringCameras(2);
  const Vector3<double> away_eye(0, 0.3, 0.05);
  cameras.emplace_back(fixtures::intrinsics(),
                       fixtures::lookAt(away_eye, away_eye + Vector3<double>(0, 1, 0)), 640, 480);
  ASSERT_LT(cameras[2].toCamera(truth).z(), 0);  // the origin is behind the third view
  Points2<double> pixels(3, 2);
  pixels.row(0) = cameras[0].projectPoint(truth).transpose();
  pixels.row(1) = cameras[1].projectPoint(truth).transpose();
  pixels.row(2) << 319.5, 239.5;
  const auto robust = triangulateRobust(cameras, pixels, 2.0);
  ASSERT_TRUE(robust.ok(0));
  EXPECT_LT((robust.points.row(0).transpose() - truth).norm(), 1e-9);
  EXPECT_TRUE(robust.inliers(0, 0) && robust.inliers(0, 1));
  EXPECT_FALSE(robust.inliers(0, 2));
  EXPECT_TRUE(std::isnan(robust.reprojection_error(0, 2)));
  // triangulate itself keeps its contract over every view: kOk only in front of all three.
  const auto all = triangulate(cameras, pixels);
  const Vector3<double> point = all.points.row(0).transpose();
  const bool in_front = cameras[0].toCamera(point).z() > 0 && cameras[1].toCamera(point).z() > 0 &&
                        cameras[2].toCamera(point).z() > 0;
  EXPECT_EQ(all.ok(0), in_front);
}

// fuzz_kdtree (kdtree-d73ac045bf2c): a query at DBL_MAX made every squared distance inf;
// nanoflann admits none (its first worst distance is max()), and knn reported slots it never
// filled (d^2 = 0 for points 1e308 away). Coordinates beyond maxCoordinate() are refused.
TEST(Regressions, KDTreeRefusesCoordinatesWhoseSquaredDistancesOverflow) {
  Points3<double> points(2, 3);
  points << 0, 0, 0, 1, 0, 0;
  const KDTree<double> tree(points);
  RowMatrix<std::int64_t> indices;
  RowMatrix<double> squared;
  Points3<double> far(1, 3);
  far << 1e12, 0, std::numeric_limits<double>::max();
  EXPECT_THROW(tree.knn(far, 1, &indices, &squared), std::invalid_argument);
  std::vector<std::uint32_t> found;
  std::vector<double> found_squared;
  EXPECT_THROW(tree.radius(far.row(0).transpose(), 1.0, &found, &found_squared),
               std::invalid_argument);
  EXPECT_THROW(tree.radiusBatch(far, 1.0), std::invalid_argument);
  EXPECT_THROW(tree.anyWithin(far.row(0).transpose(), 1.0), std::invalid_argument);
  Points3<double> huge_points(1, 3);
  huge_points << 0, 1e200, 0;
  EXPECT_THROW(KDTree<double>{huge_points}, std::invalid_argument);

  // At the bound itself every squared distance is finite and exact: (b - x)^2 along x.
  const double b = KDTree<double>::maxCoordinate();
  EXPECT_GT(b, 1e153);
  Points3<double> edge(1, 3);
  edge << b, 0, 0;
  tree.knn(edge, 2, &indices, &squared);
  EXPECT_EQ(squared(0, 0), (b - 1) * (b - 1));
  EXPECT_EQ(squared(0, 1), b * b);
  EXPECT_TRUE(std::isfinite(squared(0, 1)));
  // A radius whose square overflows holds every point (all are within 2 b of each other).
  tree.radius(Vector3<double>::Zero(), 1e200, &found, &found_squared);
  EXPECT_EQ(found.size(), 2u);
}

// anyWithin had no check of its radius: a negative one was squared and answered as its
// absolute value, NaN answered false. Both are refused now, as radius() refuses them.
TEST(Regressions, AnyWithinRefusesNegativeAndNaNRadiiAndIsInclusive) {
  Points3<double> points(1, 3);
  points << 3, 4, 0;  // 5 m from the origin, exactly: 3^2 + 4^2 = 25
  const KDTree<double> tree(points);
  const Vector3<double> origin = Vector3<double>::Zero();
  EXPECT_THROW(tree.anyWithin(origin, -5.0), std::invalid_argument);
  EXPECT_THROW(tree.anyWithin(origin, std::nan("")), std::invalid_argument);
  EXPECT_THROW(tree.anyWithin(origin, std::numeric_limits<double>::infinity()),
               std::invalid_argument);
  EXPECT_THROW(tree.anyWithin(Vector3<double>(std::nan(""), 0, 0), 1.0), std::invalid_argument);
  EXPECT_TRUE(tree.anyWithin(origin, 5.0));  // distance <= radius, as radius() and SciPy
  EXPECT_FALSE(tree.anyWithin(origin, std::nextafter(5.0, 0.0)));
  EXPECT_TRUE(tree.anyWithin(Vector3<double>(3, 4, 0), 0.0));
}

// fuzz_spline (spline-116f39078385): project of a query at DBL_MAX returned an infinite
// distance: (closest - query).squaredNorm() overflowed, every sample tied at inf and the
// search kept the first. Queries and control points beyond maxSquarableCoordinate() are
// refused; at the bound the distance is finite and exact.
TEST(Regressions, SplineProjectionRefusesCoordinatesWhoseSquaresOverflow) {
  Points3<double> control(4, 3);
  control << 0, 0, 0, 1.0 / 3, 0, 0, 2.0 / 3, 0, 0, 1, 0, 0;  // the segment 0 -> 1 on x
  const std::vector<double> knots{0, 0, 0, 0, 1, 1, 1, 1};
  const CubicSpline3<double> line(knots, control);
  const double b = detail::maxSquarableCoordinate<double>();
  EXPECT_EQ(b, std::sqrt(std::numeric_limits<double>::max()) / 4);
  EXPECT_THROW(line.project(Vector3<double>(1e300, 0, 0)), std::invalid_argument);
  EXPECT_THROW(line.project(Vector3<double>(0, std::numeric_limits<double>::max(), 0)),
               std::invalid_argument);
  // At the bound the distance is finite (the curve's 1 m is below its resolution there).
  EXPECT_EQ(line.project(Vector3<double>(0.5, 0, b)).distance, b);
  EXPECT_DOUBLE_EQ(line.project(Vector3<double>(-b, -b, -b)).distance, std::sqrt(3.0) * b);
  // A large curve well inside the bound: x in [0, 3e150], the query 1e150 above x = 1e150.
  const CubicSpline3<double> large(knots, 3e150 * control);
  const auto far = large.project(Vector3<double>(1e150, 0, 1e150));
  EXPECT_NEAR(far.distance, 1e150, 1e-12 * 1e150);
  EXPECT_NEAR(far.closest.x(), 1e150, 1e-5 * 1e150);
  // The constructor takes control points up to the largest double; project refuses them.
  const CubicSpline3<double> huge(knots, 1e300 * control);
  EXPECT_TRUE(huge.evaluate(0.5).allFinite());
  EXPECT_THROW(huge.project(Vector3<double>::Zero()), std::invalid_argument);
}

// fuzz_spline (regression-project-steep-end): the nearest point was the curve's start, but
// the golden-section bracket's midpoint stays up to 1e-12 in t inside the bracket, and with a
// control point 1e5 m out that is a few tenths of a micrometre: project was farther than its
// own first sample. It now keeps the sample when the refined point is no nearer.
TEST(Regressions, SplineProjectionOntoASteepEndIsTheEndItself) {
  Points3<double> control(4, 3);
  control << 0, 0, 0, 1e5, 0, 0, 2e5, 1, 0, 1, 2, 0;  // leaves the origin at 3e5 m per unit t
  const CubicSpline3<double> steep({0, 0, 0, 0, 1, 1, 1, 1}, control);
  const auto projection = steep.project(Vector3<double>(-1, 0, 0));
  EXPECT_EQ(projection.parameter, 0.0);
  EXPECT_EQ(projection.distance, 1.0);  // the origin, exactly 1 m away
  EXPECT_EQ(projection.closest, Vector3<double>::Zero());
}

// fuzz_spline (regression-fit-point-at-dbl-max): a point at -DBL_MAX made its chord length
// inf, the normalised parameters 0 ... 0, NaN, and findSpan of NaN an index past the normal
// equations: Eigen's assertion in the harness, a heap write out of bounds in a release build
// (the Python binding aborted with "corrupted size vs. prev_size"). fit refuses such points.
TEST(Regressions, SplineFitRefusesPointsWhoseChordsOverflow) {
  Points3<double> points(6, 3);
  points << 0, 0, 0, 1, 0, 0, 2, 0, 0, 3, 1, 0, 4, 0, 0, 0, -std::numeric_limits<double>::max(), 0;
  SplineFitOptions<double> options;
  options.n_control = 4;
  EXPECT_THROW(CubicSpline3<double>::fit(points, options), std::invalid_argument);
  // A large curve inside the bound fits, with chord-length parameters 0, 0.25, ..., 1.
  Points3<double> large(5, 3);
  for (int i = 0; i < 5; ++i) large.row(i) << 1e150 * i, 0, 0;
  std::vector<double> parameters;
  const auto line = CubicSpline3<double>::fit(large, options, &parameters);
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(parameters[i], 0.25 * i, 1e-15);
  EXPECT_NEAR(line.evaluate(0.5).x(), 2e150, 1e-9 * 2e150);
}

// fuzz_spline (regression-fit-parameters-merged, found by CI's smoke run on a faster
// machine): the cumulative chord lengths were strictly increasing, but dividing two
// neighbours by the total rounded them to the same double, so two normalised parameters
// were equal and fit (least squares over more points than controls: not singular) returned
// them as increasing. The distinctness check now runs on the normalised parameters. Here:
// p and the next double after it, over a total T with p / T == nextafter(p) / T.
TEST(Regressions, SplineFitRefusesParametersThatTheNormalisationMerges) {
  const double p = 0x1.eafa59d63ca82p+0, next = 0x1.eafa59d63ca83p+0, total = 0x1.a55a6ca25bf00p+1;
  ASSERT_EQ(std::nextafter(p, 2.0), next);
  ASSERT_EQ(p / total, next / total);  // the two parameters merge
  Points3<double> points(6, 3);
  points << 0, 0, 0, 0.5, 0, 0, 1, 0, 0, p, 0, 0, next, 0, 0, total, 0, 0;
  SplineFitOptions<double> options;
  options.n_control = 4;
  EXPECT_THROW(CubicSpline3<double>::fit(points, options), std::invalid_argument);
  // The same points with the fourth moved back by 1 mm fit, the parameters increasing.
  points(3, 0) = p - 1e-3;
  std::vector<double> parameters;
  CubicSpline3<double>::fit(points, options, &parameters);
  for (int i = 1; i < 6; ++i) EXPECT_GT(parameters[i], parameters[i - 1]);
}

}  // namespace
}  // namespace tabgrasp
