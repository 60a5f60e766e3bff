#include <gtest/gtest.h>

#include "tabgrasp/planner.hpp"

using namespace tabgrasp;

namespace {
const Vector3<double> kGoal(0.0, -0.05, -0.01);
const Vector3<double> kBox(0.01, 0.03, 0.006);
const Vector3<double> kStart = kGoal + Vector3<double>(0.0, -0.03, 0.015);

Points3<double> cableAlongX(double y, double z) {
  Points3<double> points(81, 3);
  for (int i = 0; i < 81; ++i) points.row(i) << -0.04 + 0.001 * i, y, z;
  return points;
}
}  // namespace

TEST(Planner, FreeSpaceReachesTheGoal) {
  const Points3<double> none(0, 3);
  const auto plan = planPregrasp<double>(none, none, kStart, kGoal, kGoal, kBox);
  ASSERT_EQ(plan.status, PlanStatus::kFound);
  EXPECT_TRUE(plan.waypoints.row(0).isApprox(kStart.transpose()));
  EXPECT_TRUE(plan.trajectory.row(plan.trajectory.rows() - 1).isApprox(kGoal.transpose()));
}

TEST(Planner, AWallAcrossTheCropLeavesNoPath) {
  Points3<double> wall(101 * 81, 3);
  for (int i = 0; i < 101; ++i)
    for (int k = 0; k < 81; ++k)
      wall.row(i * 81 + k) << -0.05 + 0.001 * i, kGoal.y() - 0.01, -0.03 + 0.001 * k;
  const Points3<double> none(0, 3);
  const auto plan = planPregrasp<double>(none, wall, kStart, kGoal, kGoal, kBox);
  EXPECT_EQ(plan.status, PlanStatus::kNoPath);
  PlannerConfig<double> tiny;
  tiny.max_expansions = 10;
  EXPECT_EQ(planPregrasp<double>(none, wall, kStart, kGoal, kGoal, kBox, tiny).status,
            PlanStatus::kBudgetExhausted);
}

TEST(Planner, CablesBelowTheGripperCanBePushedDown) {
  const Points3<double> none(0, 3);
  const auto cable = cableAlongX(kGoal.y() - 0.015, kGoal.z() + 0.005);
  const auto plan = planPregrasp<double>(none, cable, kStart, kGoal, kGoal, kBox);
  EXPECT_EQ(plan.status, PlanStatus::kFound);
}

TEST(Planner, RejectsBadInput) {
  const Points3<double> none(0, 3);
  PlannerConfig<double> config;
  config.connectivity = 7;
  EXPECT_THROW(planPregrasp<double>(none, none, kStart, kGoal, kGoal, kBox, config),
               std::invalid_argument);
  EXPECT_THROW(planPregrasp<double>(none, none, kStart, kGoal, kGoal, -kBox),
               std::invalid_argument);
  const auto outside =
      planPregrasp<double>(none, none, kStart - Vector3<double>(0, 1, 0), kGoal, kGoal, kBox);
  EXPECT_EQ(outside.status, PlanStatus::kInvalidInput);
}

TEST(BoxCounter, CountsMatchBruteForce) {
  BoxCounter<double> counter(Vector3<double>(-1, -1, -1), Vector3<double>(1, 1, 1), 0.125);
  Points3<double> points(4, 3);
  points << 0.01, 0.01, 0.01, 0.5, 0.5, 0.5, -0.9, 0.2, 0.3, 2.0, 0.0, 0.0;  // last is outside
  counter.insert(points);
  counter.build();
  EXPECT_EQ(counter.count(Vector3<double>(-1, -1, -1), Vector3<double>(1, 1, 1)), 3);
  EXPECT_EQ(counter.count(Vector3<double>(0, 0, 0), Vector3<double>(0.6, 0.6, 0.6)), 2);
  EXPECT_EQ(counter.count(Vector3<double>(-0.95, 0.15, 0.26), Vector3<double>(-0.85, 0.2, 0.3)), 1);
  EXPECT_EQ(counter.count(Vector3<double>(0.3, -1, -1), Vector3<double>(0.4, 1, 1)), 0);
}
