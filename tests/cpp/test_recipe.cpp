#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "tabgrasp/recipe.hpp"

using namespace tabgrasp;

namespace {
using Vec3 = Vector3<double>;
const Vec3 kGoal(0.0, -0.05, -0.01);
const Vec3 kFinal = kGoal + Vec3(0.0, 0.03, 0.0);
const Vec3 kBox(0.01, 0.03, 0.006);
const double kRadius = 0.001;
const Points3<double> kNone(0, 3);

Points3<double> cableAlongX(double y, double z) {
  Points3<double> points(61, 3);
  for (int i = 0; i < 61; ++i) points.row(i) << -0.03 + 0.001 * i, y, z;
  return points;
}

PlannerConfig<double> clearAbove() {
  PlannerConfig<double> config;
  config.point_inflation = 0.001;
  config.clear_above = true;
  return config;
}

// Rows of `path` equal to `point` to the last bit.
int rowsAt(const Points3<double>& path, const Vec3& point) {
  int count = 0;
  for (Eigen::Index i = 0; i < path.rows(); ++i) count += path.row(i) == point.transpose();
  return count;
}
}  // namespace

TEST(Recipe, ACableOverTheGoalFootprintIsGoneOverAndPushedDown) {
  // A cable over the rear of the goal footprint, 8 mm above the gripper's top face.
  const Points3<double> cable = cableAlongX(-0.07, -0.004);
  const Vec3 start = kGoal + Vec3(0.0, -0.025, 0.02);
  const auto plan =
      planApproach<double>(kNone, cable, start, kGoal, kFinal, kBox, clearAbove(), kRadius);
  ASSERT_EQ(plan.status, PlanStatus::kFound);
  // The pose above the goal: the cable's top plus half the gripper plus inflation, radius and
  // one lattice step of clearance; from there straight down to the goal.
  const Vec3 via(0.0, kGoal.y(), -0.004 + 0.003 + (0.001 + 0.001 + 0.002));
  EXPECT_EQ(rowsAt(plan.trajectory, via), 1);
  EXPECT_TRUE(plan.trajectory.bottomRows<1>().isApprox(kGoal.transpose()));
  bool descending = false;
  for (Eigen::Index i = 0; i < plan.trajectory.rows(); ++i) {
    descending = descending || plan.trajectory.row(i) == via.transpose();
    if (descending) {
      EXPECT_DOUBLE_EQ(plan.trajectory(i, 0), kGoal.x());
      EXPECT_DOUBLE_EQ(plan.trajectory(i, 1), kGoal.y());
    }
  }
  EXPECT_EQ(plan.message, "via the pose above the goal, 0 mm behind it");
  EXPECT_TRUE(plan.final_segment.topRows<1>().isApprox(kGoal.transpose()));
  EXPECT_TRUE(plan.final_segment.bottomRows<1>().isApprox(kFinal.transpose()));
  // The paper's planner arrives under the cable instead.
  const auto paper = planApproach<double>(kNone, cable, start, kGoal, kFinal, kBox, {}, kRadius);
  EXPECT_EQ(paper.message, "");
  EXPECT_EQ(rowsAt(paper.trajectory, via), 0);
}

TEST(Recipe, NothingOverTheFootprintOrNoRoomAboveGivesNoPlanOverCables) {
  const Vec3 start = kGoal + Vec3(0.0, -0.025, 0.02);
  const Points3<double> low = cableAlongX(-0.07, -0.024);  // under the goal
  EXPECT_FALSE(
      planOverCables<double>(kNone, low, start, kGoal, kFinal, kBox, clearAbove(), kRadius));
  // 2.2 cm above the top face: the pose above it would be above the crop (2 cm up).
  const Points3<double> high = cableAlongX(-0.07, 0.015);
  EXPECT_FALSE(
      planOverCables<double>(kNone, high, start, kGoal, kFinal, kBox, clearAbove(), kRadius));
  // With no way over the cables planApproach plans directly.
  const auto direct =
      planApproach<double>(kNone, high, start, kGoal, kFinal, kBox, clearAbove(), kRadius);
  EXPECT_EQ(direct.status, PlanStatus::kFound);
  EXPECT_EQ(direct.message, "");
}

TEST(Recipe, TheSetbackPutsTheCableInFrontOfTheRearFace) {
  PlannerConfig<double> config = clearAbove();
  config.crop_offset = Vec3(0.0, -0.03, 0.02);
  config.crop_size = Vec3(0.08, 0.07, 0.06);
  config.rear_margin = 0.005;
  const double rear = kGoal.y() - kBox.y();
  // 1 mm inside the rear face: a 5 mm margin needs the descent 4 mm further back.
  const Points3<double> cable = cableAlongX(rear + 0.001, -0.004);
  const Vec3 start = kGoal + Vec3(0.0, -0.035, 0.02);
  const auto plan =
      planOverCables<double>(kNone, cable, start, kGoal, kFinal, kBox, config, kRadius);
  ASSERT_TRUE(plan && plan->status == PlanStatus::kFound);
  EXPECT_EQ(plan->message, "via the pose above the goal, 4 mm behind it");
  const Vec3 bottom = kGoal - Vec3(0.0, 0.004, 0.0);
  ASSERT_EQ(rowsAt(plan->trajectory, bottom), 1);
  EXPECT_EQ(plan->waypoints.row(plan->waypoints.rows() - 2), bottom.transpose());
  // After the bottom: straight forward along +y at the goal's x and z.
  Eigen::Index at = 0;
  while (plan->trajectory.row(at) != bottom.transpose()) ++at;
  for (Eigen::Index i = at + 1; i < plan->trajectory.rows(); ++i) {
    EXPECT_GT(plan->trajectory(i, 1), plan->trajectory(i - 1, 1));
    EXPECT_DOUBLE_EQ(plan->trajectory(i, 0), kGoal.x());
    EXPECT_DOUBLE_EQ(plan->trajectory(i, 2), kGoal.z());
  }
  EXPECT_EQ(plan->trajectory.bottomRows<1>(), kGoal.transpose());

  auto setback = [&](const Points3<double>& obstacles, const Points3<double>& target,
                     double margin) {
    PlannerConfig<double> asked = config;
    asked.rear_margin = margin;
    const Points3<double> above =
        detail::pointsOverFootprint<double>(obstacles, kGoal, kBox, 0.001);
    return detail::descentSetback<double>(above, target, obstacles, kGoal, kBox, asked);
  };
  EXPECT_NEAR(setback(cable, kNone, 0.012), 0.01, 1e-15);  // capped by max_setback
  EXPECT_EQ(setback(cable, kNone, 0.0), 0.0);
  // An obstacle 1.5 mm behind the front face and above it: any advance slides under it.
  Points3<double> with_over_front(cable.rows() + 1, 3);
  with_over_front << cable, 0.0, kGoal.y() - 0.0015, kGoal.z() + 0.008;
  EXPECT_EQ(setback(with_over_front, kNone, 0.005), 0.0);
  // A target point 3.5 mm behind the goal at gripper height: advancing from 4 or 3 mm back
  // sweeps the front face over it (1 mm inflation), from 2 mm back it does not.
  Points3<double> in_path(1, 3);
  in_path << 0.0, kGoal.y() - 0.0035, kGoal.z();
  EXPECT_NEAR(setback(cable, in_path, 0.005), 0.002, 1e-15);
}

TEST(Recipe, CropGrowthReachesStartsOutsideThePaperCrop) {
  PlannerConfig<double> grown;
  grown.crop_growth = Vec3(0.0, 0.03, 0.02);
  const auto crop = detail::grownCrop(grown);
  EXPECT_TRUE(crop.crop_size.isApprox(Vec3(0.08, 0.07, 0.06)));
  EXPECT_TRUE(crop.crop_offset.isApprox(Vec3(0.0, -0.03, 0.02)));
  EXPECT_TRUE(crop.crop_growth.isZero());
  // 4 cm in front of and 2.5 cm above the goal: beyond the paper's crop (3.5 cm, 3 cm).
  const Vec3 start = kGoal + Vec3(0.0, -0.04, 0.025);
  EXPECT_EQ(planApproach<double>(kNone, kNone, start, kGoal, kFinal, kBox, {}, kRadius).status,
            PlanStatus::kInvalidInput);
  const auto plan = planApproach<double>(kNone, kNone, start, kGoal, kFinal, kBox, grown, kRadius);
  ASSERT_EQ(plan.status, PlanStatus::kFound);
  EXPECT_EQ(plan.waypoints.topRows<1>(), start.transpose());
}

TEST(Recipe, PaperIsThePlainPlannerAndShippedTurnsTheImprovementsOn) {
  const Points3<double> cable = cableAlongX(-0.065, -0.003);
  const Vec3 start = kGoal + Vec3(0.0, -0.03, 0.015);
  const auto paper = PlannerConfig<double>::paper();
  const auto approach =
      planApproach<double>(kNone, cable, start, kGoal, kFinal, kBox, paper, kRadius);
  const auto direct = planPregrasp<double>(kNone, cable, start, kGoal, kFinal, kBox, paper);
  EXPECT_EQ(approach.trajectory, direct.trajectory);
  EXPECT_EQ(approach.waypoints, direct.waypoints);
  const auto shipped = PlannerConfig<double>::shipped();
  EXPECT_GT(shipped.point_inflation, 0.0);
  EXPECT_TRUE(shipped.refuse_slide_under && shipped.clear_above);
  EXPECT_GT(shipped.rear_margin, 0.0);
  EXPECT_GT(shipped.crop_growth.minCoeff() + shipped.crop_growth.maxCoeff(), 0.0);
  EXPECT_FALSE(paper.clear_above || paper.refuse_slide_under || paper.validate_smoothing);
  EXPECT_EQ(paper.point_inflation + paper.rear_margin + paper.contact_weight, 0.0);
}

TEST(Recipe, StraightPlanIsTheSampledLine) {
  const Vec3 start = kGoal + Vec3(0.0, -0.03, 0.0);
  const auto plan = planStraight<double>(start, kGoal, kFinal, 0.001);
  EXPECT_EQ(plan.status, PlanStatus::kFound);
  EXPECT_EQ(plan.trajectory.rows(), 31);
  EXPECT_EQ(plan.final_segment.rows(), 31);
  EXPECT_NEAR(plan.cost, 0.03, 1e-15);
  EXPECT_THROW(straightLine<double>(start, kGoal, 0.0), std::invalid_argument);
}

TEST(Recipe, RejectsBadInput) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Vec3 start = kGoal + Vec3(0.0, -0.025, 0.02);
  const auto shipped = PlannerConfig<double>::shipped();
  EXPECT_THROW(planApproach<double>(kNone, kNone, start, kGoal, kFinal, kBox, shipped, -1.0),
               std::invalid_argument);
  EXPECT_THROW(planApproach<double>(kNone, kNone, start, kGoal, kFinal, kBox, {}, nan),
               std::invalid_argument);
  Points3<double> bad = cableAlongX(-0.07, -0.004);
  bad(3, 1) = nan;
  EXPECT_THROW(planApproach<double>(kNone, bad, start, kGoal, kFinal, kBox, shipped, kRadius),
               std::invalid_argument);
  EXPECT_THROW(planApproach<double>(kNone, kNone, start, kGoal, kFinal, -kBox, shipped, kRadius),
               std::invalid_argument);
  auto broken = [&](auto change) {
    PlannerConfig<double> config = shipped;
    change(config);
    return planApproach<double>(kNone, kNone, start, kGoal, kFinal, kBox, config, kRadius);
  };
  EXPECT_THROW(broken([](auto& c) { c.crop_growth.y() = -0.01; }), std::invalid_argument);
  EXPECT_THROW(broken([&](auto& c) { c.rear_margin = nan; }), std::invalid_argument);
  EXPECT_THROW(broken([](auto& c) { c.max_setback = 1.0; }), std::invalid_argument);
  EXPECT_THROW(broken([](auto& c) { c.max_setback = -0.001; }), std::invalid_argument);
}
