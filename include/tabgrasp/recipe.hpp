// The planner as shipped: the paper's A* (planner.hpp) plus the goal handling that the
// improvements of PlannerConfig turn on. The paper's rules let the gripper reach p_p with a
// cable lying over its footprint, which then sits on top of it and the grasp fails; with
// `clear_above` the gripper instead goes over those cables and comes straight down onto them
// (a push), after a setback behind them when `rear_margin` asks for it, and then advances to
// p_p. With every improvement off (PlannerConfig::paper()) planApproach is planPregrasp.
#pragma once

#include <chrono>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "tabgrasp/planner.hpp"

namespace tabgrasp {
namespace detail {

/// Obstacle points (K, 3) over the gripper's footprint and above its top face with the tip at
/// `tip`, each point inflated by `margin` across the footprint.
template <typename Scalar>
Points3<Scalar> pointsOverFootprint(const Eigen::Ref<const Points3<Scalar>>& obstacles,
                                    const Vector3<Scalar>& tip, const Vector3<Scalar>& gripper_size,
                                    Scalar margin) {
  std::vector<Eigen::Index> over;
  for (Eigen::Index i = 0; i < obstacles.rows(); ++i) {
    const auto p = obstacles.row(i);
    if (std::abs(p(0) - tip.x()) <= gripper_size.x() / 2 + margin &&
        p(1) >= tip.y() - gripper_size.y() - margin && p(1) <= tip.y() + margin &&
        p(2) > tip.z() + gripper_size.z() / 2) {
      over.push_back(i);
    }
  }
  Points3<Scalar> out(static_cast<Eigen::Index>(over.size()), 3);
  for (std::size_t k = 0; k < over.size(); ++k) out.row(Eigen::Index(k)) = obstacles.row(over[k]);
  return out;
}

/// Whether the straight advance from `setback` behind the goal to the goal keeps rules 1 and 2:
/// no cable point in the volume the front face sweeps, no obstacle point over the part of the
/// footprint that the advance newly brings under the gripper.
template <typename Scalar>
bool advanceIsClear(const Eigen::Ref<const Points3<Scalar>>& target_points,
                    const Eigen::Ref<const Points3<Scalar>>& obstacle_points,
                    const Vector3<Scalar>& goal, const Vector3<Scalar>& gripper_size, Scalar margin,
                    Scalar setback) {
  auto ahead = [&](const auto& p) {
    return std::abs(p(0) - goal.x()) <= gripper_size.x() / 2 + margin &&
           p(1) >= goal.y() - setback - margin && p(1) <= goal.y() + margin;
  };
  auto swept = [&](const auto& p) {
    return ahead(p) && std::abs(p(2) - goal.z()) <= gripper_size.z() / 2 + margin;
  };
  for (Eigen::Index i = 0; i < target_points.rows(); ++i)
    if (swept(target_points.row(i))) return false;
  for (Eigen::Index i = 0; i < obstacle_points.rows(); ++i) {
    const auto p = obstacle_points.row(i);
    if (swept(p) || (ahead(p) && p(2) > goal.z() + gripper_size.z() / 2)) return false;
  }
  return true;
}

/// How far behind the goal (m, along -y) to descend so that the cables `above` the footprint
/// lie at least rear_margin in front of the rear face while they are pushed down: the largest
/// whole-millimetre setback up to that need (and max_setback) whose final advance is clear
/// (advanceIsClear); 0 when none is needed or none is clear.
template <typename Scalar>
Scalar descentSetback(const Points3<Scalar>& above,
                      const Eigen::Ref<const Points3<Scalar>>& target_points,
                      const Eigen::Ref<const Points3<Scalar>>& obstacle_points,
                      const Vector3<Scalar>& goal, const Vector3<Scalar>& gripper_size,
                      const PlannerConfig<Scalar>& config) {
  if (config.rear_margin <= 0 || above.rows() == 0) return 0;
  const Scalar rear = goal.y() - gripper_size.y();
  const Scalar needed =
      std::min(config.rear_margin - (above.col(1).minCoeff() - rear), config.max_setback);
  // Whole millimetres; the epsilon keeps 4.0 mm from flooring to 3 in floating point. The
  // count is at most max_setback / 1 mm, which validation bounds by the crop's depth.
  for (Scalar mm = std::floor(needed * Scalar(1e3) + Scalar(1e-6)); mm > 0; mm -= 1) {
    const Scalar setback = mm * Scalar(1e-3);
    if (advanceIsClear(target_points, obstacle_points, goal, gripper_size, config.point_inflation,
                       setback)) {
      return setback;
    }
  }
  return 0;
}

template <typename Scalar>
Points3<Scalar> stackRows(const std::vector<const Points3<Scalar>*>& parts) {
  Eigen::Index rows = 0;
  for (const auto* part : parts) rows += part->rows();
  Points3<Scalar> out(rows, 3);
  Eigen::Index at = 0;
  for (const auto* part : parts) {
    out.middleRows(at, part->rows()) = *part;
    at += part->rows();
  }
  return out;
}

}  // namespace detail

/// Plans to the pose above the goal that clears the obstacle points over the gripper's
/// footprint there, then straight down (the push) and, after a setback, straight forward to
/// the goal. Arguments as planApproach; the crop stays where the config puts it around `goal`.
/// Returns nothing when no obstacle point is over the footprint or the pose above it lies
/// above the crop, and the failed plan when no plan reaches that pose.
template <typename Scalar>
std::optional<Plan<Scalar>> planOverCables(
    const Eigen::Ref<const Points3<Scalar>>& target_points,
    const Eigen::Ref<const Points3<Scalar>>& obstacle_points, const Vector3<Scalar>& start,
    const Vector3<Scalar>& goal, const Vector3<Scalar>& final_goal,
    const Vector3<Scalar>& gripper_size, const PlannerConfig<Scalar>& given, Scalar cable_radius) {
  using Vec3 = Vector3<Scalar>;
  detail::validatePlanInput(target_points, obstacle_points, start, goal, final_goal, gripper_size,
                            given);
  detail::require(std::isfinite(cable_radius) && cable_radius >= 0,
                  "cable_radius must be finite and non-negative");
  const PlannerConfig<Scalar> config = detail::grownCrop(given);
  const Points3<Scalar> above =
      detail::pointsOverFootprint(obstacle_points, goal, gripper_size, config.point_inflation);
  if (above.rows() == 0) return std::nullopt;
  const Scalar setback =
      detail::descentSetback(above, target_points, obstacle_points, goal, gripper_size, config);
  const Vec3 bottom = goal - Vec3(0, setback, 0);
  // Everything over the footprint where the descent happens is pushed down by it.
  const Points3<Scalar> over_bottom =
      detail::pointsOverFootprint(obstacle_points, bottom, gripper_size, config.point_inflation);
  Scalar highest = above.col(2).maxCoeff();
  if (over_bottom.rows() > 0) highest = std::max(highest, over_bottom.col(2).maxCoeff());
  const Scalar clearance = config.point_inflation + cable_radius + config.resolution;
  Vec3 via = bottom;
  via.z() = highest + gripper_size.z() / 2 + clearance;
  if (via.z() > goal.z() + config.crop_offset.z() + config.crop_size.z() / 2) return std::nullopt;
  // planPregrasp centres its crop on its goal: shift the offset so the crop stays at `goal`.
  PlannerConfig<Scalar> via_config = config;
  via_config.crop_offset = config.crop_offset - (via - goal);
  Plan<Scalar> plan = planPregrasp<Scalar>(target_points, obstacle_points, start, via, final_goal,
                                           gripper_size, via_config);
  if (plan.status != PlanStatus::kFound) return plan;

  const Points3<Scalar> descent = straightLine(via, bottom, config.trajectory_step);
  const Points3<Scalar> descent_tail = descent.bottomRows(descent.rows() - 1);
  Points3<Scalar> advance(0, 3), turns(setback > 0 ? 2 : 1, 3);
  if (setback > 0) {
    const Points3<Scalar> line = straightLine(bottom, goal, config.trajectory_step);
    advance = line.bottomRows(line.rows() - 1);
    turns.row(0) = bottom.transpose();
  }
  turns.row(turns.rows() - 1) = goal.transpose();
  plan.waypoints = detail::stackRows<Scalar>({&plan.waypoints, &turns});
  plan.trajectory = detail::stackRows<Scalar>({&plan.trajectory, &descent_tail, &advance});
  plan.final_segment = straightLine(goal, final_goal, config.trajectory_step);
  plan.cost = plan.cost + (via.z() - bottom.z()) + setback;
  char message[96];
  std::snprintf(message, sizeof(message), "via the pose above the goal, %.0f mm behind it",
                double(setback * Scalar(1e3)));
  plan.message = message;
  return plan;
}

/// Plans the gripper tip from `start` (p_0) to the pre-grasp goal (p_p), then straight to
/// `final_goal` (p_f), with the improvements the config turns on: PlannerConfig::shipped() is
/// the shipped planner, PlannerConfig::paper() the paper's (then this is planPregrasp).
/// target_points (T, 3) and obstacle_points (O, 3) are cable points in the world frame;
/// gripper_size is the box's (width x, length y, height z), its tip the centre of its +y face.
/// The crop is config.crop_size around goal + config.crop_offset (grown by crop_growth);
/// cable_radius (m) keeps the pose above the goal clear of the cables it goes over.
/// Throws std::invalid_argument for non-finite input, a bad config or a non-positive gripper.
template <typename Scalar>
Plan<Scalar> planApproach(const Eigen::Ref<const Points3<Scalar>>& target_points,
                          const Eigen::Ref<const Points3<Scalar>>& obstacle_points,
                          const Vector3<Scalar>& start, const Vector3<Scalar>& goal,
                          const Vector3<Scalar>& final_goal, const Vector3<Scalar>& gripper_size,
                          const PlannerConfig<Scalar>& config, Scalar cable_radius) {
  const auto clock_start = std::chrono::steady_clock::now();
  auto timed = [&](Plan<Scalar> plan) {
    // A failed attempt over the cables costs time too.
    plan.planning_time_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - clock_start).count();
    return plan;
  };
  if (config.clear_above) {
    std::optional<Plan<Scalar>> over =
        planOverCables(target_points, obstacle_points, start, goal, final_goal, gripper_size,
                       config, cable_radius);
    if (over && over->status == PlanStatus::kFound) return timed(std::move(*over));
  } else {
    detail::require(std::isfinite(cable_radius) && cable_radius >= 0,
                    "cable_radius must be finite and non-negative");
  }
  return timed(planPregrasp<Scalar>(target_points, obstacle_points, start, goal, final_goal,
                                    gripper_size, config));
}

/// The `straight` baseline: a line from `start` to `goal` sampled every `step` metres, then
/// the line to `final_goal`; it sees no cable.
template <typename Scalar>
Plan<Scalar> planStraight(const Vector3<Scalar>& start, const Vector3<Scalar>& goal,
                          const Vector3<Scalar>& final_goal, Scalar step) {
  const auto clock_start = std::chrono::steady_clock::now();
  Plan<Scalar> plan;
  plan.trajectory = straightLine(start, goal, step);
  plan.waypoints.resize(2, 3);
  plan.waypoints << start.transpose(), goal.transpose();
  plan.final_segment = straightLine(goal, final_goal, step);
  plan.smoothing_kept = true;
  plan.cost = (goal - start).norm();
  plan.status = PlanStatus::kFound;
  plan.planning_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - clock_start).count();
  return plan;
}

}  // namespace tabgrasp
