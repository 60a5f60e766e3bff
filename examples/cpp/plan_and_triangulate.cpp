// Minimal consumer of the installed headers: triangulate a pull-tab tip from two cameras,
// then plan the gripper under it with the shipped planner, past one cable across the approach
// and over one lying on the goal footprint (which the shipped recipe pushes down from above).
// Prints the numbers and exits 0 on success.
#include <iostream>
#include <tabgrasp/tabgrasp.hpp>

int main() {
  using namespace tabgrasp;
  Matrix3<double> K;
  K << 600, 0, 319.5, 0, 600, 239.5, 0, 0, 1;
  // Two cameras 0.3 m in front of the switch (y = -0.3), 5 cm apart, looking along +y.
  Matrix3<double> R_world_camera;
  R_world_camera << 1, 0, 0, 0, 0, 1, 0, -1, 0;  // camera x = world x, y = -z, z = +y
  std::vector<PinholeCamera<double>> cameras;
  for (double x : {-0.025, 0.025}) {
    Matrix4<double> T = Matrix4<double>::Identity();
    T.topLeftCorner<3, 3>() = R_world_camera;
    T.topRightCorner<3, 1>() = Vector3<double>(x, -0.3, 0.0);
    cameras.emplace_back(K, T, 640, 480);
  }
  Points3<double> tip(1, 3);
  tip << 0.0, -0.05, 0.012;
  Points2<double> pixels(2, 2);
  pixels.row(0) = cameras[0].project(tip);
  pixels.row(1) = cameras[1].project(tip);
  const auto triangulated = triangulate(cameras, pixels);
  const Vector3<double> k5 = triangulated.points.row(0).transpose();
  std::cout << "k5 error: " << (k5 - tip.row(0).transpose()).norm() << " m\n";

  // One cable across the approach, below the gripper's top face at the goal, and one over the
  // rear of the goal footprint, 5 mm above the top face.
  Points3<double> cables(122, 3);
  for (int i = 0; i < 61; ++i) {
    cables.row(i) << -0.03 + 0.001 * i, -0.09, -0.003;
    cables.row(61 + i) << -0.03 + 0.001 * i, -0.07, 0.008;
  }
  const Vector3<double> goal = k5 - Vector3<double>(0, 0, 0.012);
  const Vector3<double> final_goal = goal + Vector3<double>(0, 0.03, 0);
  const Vector3<double> start = goal + Vector3<double>(0, -0.06, 0.015);
  const Vector3<double> gripper(0.01, 0.03, 0.006);
  const Points3<double> target(0, 3);
  const double cable_radius = 0.001;
  const auto plan = planApproach<double>(target, cables, start, goal, final_goal, gripper,
                                         PlannerConfig<double>::shipped(), cable_radius);
  std::cout << "plan: " << planStatusName(plan.status) << ", " << plan.message << ", "
            << plan.trajectory.rows() << " trajectory points, " << plan.expansions
            << " expansions\n";
  const bool arrived = plan.status == PlanStatus::kFound &&
                       (plan.trajectory.bottomRows<1>().transpose() - goal).norm() < 1e-12;
  const bool over_the_cable = plan.message.rfind("via the pose above the goal", 0) == 0;
  return arrived && over_the_cable && (k5 - tip.row(0).transpose()).norm() < 1e-9 ? 0 : 1;
}
