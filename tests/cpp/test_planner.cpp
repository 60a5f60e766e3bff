#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "tabgrasp/planner.hpp"
#include "test_helpers.hpp"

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
  ASSERT_EQ(plan.status, PlanStatus::kFound);
  // The cable lies between the start and goal heights: some downward move must take the
  // gripper box through it (the push), since no forward move may cross it.
  bool pushed = false;
  for (Eigen::Index i = 0; i + 1 < plan.waypoints.rows(); ++i) {
    const Vector3<double> a = plan.waypoints.row(i).transpose(),
                          b = plan.waypoints.row(i + 1).transpose();
    if (b.z() >= a.z()) continue;
    const Vector3<double> low = b - Vector3<double>(kBox.x() / 2, kBox.y(), kBox.z() / 2);
    const Vector3<double> high = b + Vector3<double>(kBox.x() / 2, 0.0, kBox.z() / 2);
    for (Eigen::Index p = 0; p < cable.rows(); ++p) {
      const Vector3<double> q = cable.row(p).transpose();
      pushed = pushed || ((q.array() >= low.array()).all() && (q.array() <= high.array()).all());
    }
  }
  EXPECT_TRUE(pushed);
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
  // The summed-volume table against a direct count of the points in the voxels a box touches.
  const double cell = 0.01;
  const Vector3<double> lower(-0.2, -0.1, -0.05), upper(0.2, 0.1, 0.05);
  BoxCounter<double> counter(lower, upper, cell);
  const Points3<double> points = fixtures::randomPoints(3000, 0.25, 21);  // some fall outside
  counter.insert(points);
  counter.build();
  auto voxel = [&](double value, int axis) { return std::floor((value - lower(axis)) / cell); };
  const Points3<double> corners = fixtures::randomPoints(400, 0.25, 22);
  for (int b = 0; b + 1 < corners.rows(); b += 2) {
    const Vector3<double> low = corners.row(b).transpose().cwiseMin(corners.row(b + 1).transpose());
    const Vector3<double> high =
        corners.row(b).transpose().cwiseMax(corners.row(b + 1).transpose());
    std::int64_t expected = 0;
    for (int i = 0; i < points.rows(); ++i) {
      bool inside = true;
      for (int axis = 0; axis < 3; ++axis) {
        const double v = voxel(points(i, axis), axis);
        const double cells = std::ceil((upper(axis) - lower(axis)) / cell);
        const double from = std::clamp(voxel(low(axis), axis), 0.0, cells - 1);
        const double to = std::clamp(voxel(high(axis), axis), 0.0, cells - 1);
        const bool disjoint = high(axis) < lower(axis) || low(axis) >= lower(axis) + cell * cells;
        inside = inside && v >= 0 && v < cells && v >= from && v <= to && !disjoint;
      }
      expected += inside;
    }
    EXPECT_EQ(counter.count(low, high), expected) << "box " << b / 2;
  }
}
