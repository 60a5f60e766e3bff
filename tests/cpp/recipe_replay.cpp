// Plans the cases of a text file with planApproach and prints the plans, so that a test can
// compare the header-only planner with the Python bindings on the same clouds.
//
// Input (whitespace separated): the number of cases, then per case
//   recipe (paper | shipped) T O
//   start goal final_goal gripper_size crop_size crop_offset (3 numbers each) cable_radius
//   T target points, O obstacle points (3 numbers each)
// Output per case: "plan <status> <rows>", "message <text>", then the trajectory's rows, with
// 17 significant digits so that the numbers read back bit for bit.
#include <cstdio>
#include <iostream>
#include <stdexcept>
#include <string>

#include "tabgrasp/recipe.hpp"

namespace {

using Vec3 = tabgrasp::Vector3<double>;

Vec3 readVector(std::istream& in) {
  Vec3 v;
  if (!(in >> v.x() >> v.y() >> v.z())) throw std::runtime_error("truncated vector");
  return v;
}

tabgrasp::Points3<double> readPoints(std::istream& in, long rows) {
  if (rows < 0 || rows > 10000000) throw std::runtime_error("bad point count");
  tabgrasp::Points3<double> points(rows, 3);
  for (long i = 0; i < rows; ++i) points.row(i) = readVector(in).transpose();
  return points;
}

}  // namespace

int main() {
  using namespace tabgrasp;
  try {
    long cases = 0;
    if (!(std::cin >> cases) || cases < 0) throw std::runtime_error("missing case count");
    for (long c = 0; c < cases; ++c) {
      std::string recipe;
      long n_target = 0, n_obstacles = 0;
      if (!(std::cin >> recipe >> n_target >> n_obstacles)) throw std::runtime_error("bad case");
      PlannerConfig<double> config;
      if (recipe == "shipped") {
        config = PlannerConfig<double>::shipped();
      } else if (recipe != "paper") {
        throw std::runtime_error("unknown recipe " + recipe);
      }
      const Vec3 start = readVector(std::cin), goal = readVector(std::cin);
      const Vec3 final_goal = readVector(std::cin), gripper = readVector(std::cin);
      config.crop_size = readVector(std::cin);
      config.crop_offset = readVector(std::cin);
      double cable_radius = 0;
      if (!(std::cin >> cable_radius)) throw std::runtime_error("missing cable radius");
      const Points3<double> target = readPoints(std::cin, n_target);
      const Points3<double> obstacles = readPoints(std::cin, n_obstacles);
      const Plan<double> plan = planApproach<double>(target, obstacles, start, goal, final_goal,
                                                     gripper, config, cable_radius);
      std::printf("plan %s %ld\nmessage %s\n", planStatusName(plan.status),
                  static_cast<long>(plan.trajectory.rows()), plan.message.c_str());
      for (Eigen::Index i = 0; i < plan.trajectory.rows(); ++i) {
        std::printf("%.17g %.17g %.17g\n", plan.trajectory(i, 0), plan.trajectory(i, 1),
                    plan.trajectory(i, 2));
      }
    }
  } catch (const std::exception& error) {
    std::fprintf(stderr, "recipe_replay: %s\n", error.what());
    return 2;
  }
  return 0;
}
