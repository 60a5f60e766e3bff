// Fuzzes planPregrasp and planApproach (planner.hpp, recipe.hpp) with PlannerConfig::shipped()
// (sometimes paper(), a coarser lattice or a smaller budget, so that inputs run fast): cable
// points around the goal, a goal inside a blob of obstacle points, far and huge points,
// duplicates, starts in and out of the crop, odd gripper sizes. Invariants: the search stays
// within max_expansions; a found plan's waypoints start exactly at the start and end at the
// goal, every waypoint, trajectory sample and final-segment sample is finite, consecutive
// lattice waypoints are at most one diagonal step apart, the trajectory ends at the goal and
// the final segment runs from the goal to the final goal.
#include <algorithm>

#include "fuzz_common.hpp"
#include "tabgrasp/planner.hpp"
#include "tabgrasp/recipe.hpp"

using tabgrasp::Points3;
using tabgrasp::Vector3;
namespace fz = tabgrasp::fuzz;

namespace {

bool sameRow(const Points3<double>& points, Eigen::Index row, const Vector3<double>& v) {
  return points.row(row).transpose() == v;
}

void checkPlan(const tabgrasp::Plan<double>& plan, const tabgrasp::PlannerConfig<double>& config,
               const Vector3<double>& start, const Vector3<double>& goal,
               const Vector3<double>& final_goal, bool approach) {
  // planApproach may plan twice (over the cables, then directly): twice the budget at most.
  FUZZ_CHECK(plan.expansions >= 0 && plan.expansions <= config.max_expansions,
             "%lld expansions, budget %lld", (long long)plan.expansions,
             (long long)config.max_expansions);
  if (plan.status != tabgrasp::PlanStatus::kFound) return;
  const Points3<double>& w = plan.waypoints;
  FUZZ_CHECK(w.rows() >= 1 && w.allFinite(), "waypoints: %ld rows, finite %d", long(w.rows()),
             int(w.allFinite()));
  FUZZ_CHECK(sameRow(w, 0, start), "waypoints do not start at the start");
  FUZZ_CHECK(sameRow(w, w.rows() - 1, goal), "waypoints do not end at the goal");
  const double diagonal = config.resolution * std::sqrt(3.0) * (1 + 1e-9) + 1e-12;
  for (Eigen::Index i = 1; i + 1 < w.rows(); ++i) {
    // Lattice steps, except the vertical descent and forward advance of planApproach.
    if (approach) break;
    FUZZ_CHECK((w.row(i + 1) - w.row(i)).norm() <= diagonal, "waypoint step %ld is %g m", long(i),
               (w.row(i + 1) - w.row(i)).norm());
  }
  FUZZ_CHECK((w.row(1 < w.rows() ? 1 : 0) - w.row(0)).norm() <= diagonal || approach,
             "the start's entry step is %g m", (w.row(1) - w.row(0)).norm());
  const Points3<double>& t = plan.trajectory;
  FUZZ_CHECK(t.rows() >= 1 && t.allFinite(), "trajectory not finite");
  FUZZ_CHECK(sameRow(t, 0, start), "trajectory does not start at the start");
  FUZZ_CHECK((t.row(t.rows() - 1).transpose() - goal).norm() <= 1e-9 * (1 + goal.norm()),
             "trajectory does not end at the goal");
  const Points3<double>& f = plan.final_segment;
  FUZZ_CHECK(f.rows() >= 2 && f.allFinite(), "final segment");
  FUZZ_CHECK(sameRow(f, 0, goal) && sameRow(f, f.rows() - 1, final_goal),
             "final segment does not run from the goal to the final goal");
  FUZZ_CHECK(std::isfinite(plan.cost) && plan.cost >= 0, "cost %g", plan.cost);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* bytes, std::size_t size) {
  FuzzedDataProvider data(bytes, size);
  tabgrasp::PlannerConfig<double> config = data.ConsumeIntegral<std::uint8_t>() < 200
                                               ? tabgrasp::PlannerConfig<double>::shipped()
                                               : tabgrasp::PlannerConfig<double>::paper();
  // The fuzzer's time: a coarser lattice and a smaller budget keep an input under ~50 ms.
  config.resolution *= data.ConsumeIntegralInRange<int>(1, 4);
  config.max_expansions = data.ConsumeIntegralInRange<std::int64_t>(-1, 4000);
  if (data.ConsumeIntegral<std::uint8_t>() < 24) config.connectivity = 6;
  if (data.ConsumeIntegral<std::uint8_t>() < 16) config.contact_weight = fz::pickPositive(data, 1);
  if (data.ConsumeIntegral<std::uint8_t>() < 16) config.validate_smoothing = true;
  if (data.ConsumeIntegral<std::uint8_t>() < 8) config.point_inflation = fz::pickScalar(data, 0.01);
  if (data.ConsumeIntegral<std::uint8_t>() < 8)
    config.trajectory_step = fz::pickPositive(data, 1e-3);
  // 100000 trajectory samples (the cap) take long: keep steps of 0.1 mm and up.
  if (config.trajectory_step > 0 && config.trajectory_step < 1e-4) config.trajectory_step = 1e-4;

  const Vector3<double> goal = data.ConsumeIntegral<std::uint8_t>() < 16
                                   ? fz::pickVector(data, 1.0)
                                   : Vector3<double>(0.0, 0.0, 0.0);
  const Points3<double> target = fz::pickPoints(data, 120, 0.03, goal);
  Points3<double> obstacles = fz::pickPoints(data, 200, 0.04, goal);
  if (data.ConsumeBool() && obstacles.rows() > 0) {  // a blob of obstacle points on the goal
    const int blob = data.ConsumeIntegralInRange<int>(0, static_cast<int>(obstacles.rows()));
    const double spread = data.ConsumeFloatingPointInRange<double>(0.0, 0.01);
    for (int i = 0; i < blob; ++i) {
      for (int a = 0; a < 3; ++a)
        obstacles(i, a) = goal(a) + data.ConsumeFloatingPointInRange(-spread, spread);
    }
  }
  const Vector3<double> start = data.ConsumeBool()
                                    ? Vector3<double>(goal + Vector3<double>(0, -0.04, 0.01))
                                    : fz::pickVector(data, 0.05, goal);
  const Vector3<double> final_goal = data.ConsumeBool()
                                         ? Vector3<double>(goal + Vector3<double>(0, 0.01, 0))
                                         : fz::pickVector(data, 0.05, goal);
  Vector3<double> gripper(0.02, 0.03, 0.006);
  if (data.ConsumeBool()) gripper = fz::pickVector(data, 0.03).cwiseAbs();
  const double cable_radius = data.ConsumeBool() ? 0.001 : fz::pickScalar(data, 0.005);

  const bool approach = data.ConsumeBool();
  tabgrasp::Plan<double> plan;
  if (!fz::acceptsInput([&] {
        plan = approach ? tabgrasp::planApproach<double>(target, obstacles, start, goal, final_goal,
                                                         gripper, config, cable_radius)
                        : tabgrasp::planPregrasp<double>(target, obstacles, start, goal, final_goal,
                                                         gripper, config);
      })) {
    return 0;
  }
  checkPlan(plan, config, start, goal, final_goal, approach);
  return 0;
}
