// Regression tests for the findings of the fuzzers (tests/fuzz, docs/reliability.md). Each
// replays the smallest input that showed the fault; `make test-sanitize` runs them under
// ASan + UBSan (with float-cast-overflow), where the original faults abort.
#include <gtest/gtest.h>

#include "tabgrasp/box_counter.hpp"
#include "tabgrasp/planner.hpp"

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

}  // namespace
}  // namespace tabgrasp
