#include "bindings.hpp"
#include "tabgrasp/planner.hpp"
#include "tabgrasp/recipe.hpp"

namespace tabgrasp::bindings {

void bind_planner(py::module_& module) {
  using Config = PlannerConfig<double>;
  py::class_<Config>(module, "PlannerConfig", "Planner settings (see tabgrasp.PlannerConfig).")
      .def(py::init<>())
      .def_static("paper", &Config::paper, "The paper's planner: every improvement off.")
      .def_static("shipped", &Config::shipped, "The shipped recipe (planner name 'tabgrasp').")
      .def(
          "validate", [](const Config& config) { detail::validatePlannerConfig(config); },
          "Raise ValueError for a setting the planner refuses.")
      .def_readwrite("resolution", &Config::resolution)
      .def_readwrite("connectivity", &Config::connectivity)
      .def_readwrite("crop_size", &Config::crop_size)
      .def_readwrite("crop_offset", &Config::crop_offset)
      .def_readwrite("rule2_ahead", &Config::rule2_ahead)
      .def_readwrite("rule2_above", &Config::rule2_above)
      .def_readwrite("rule2_side_margin", &Config::rule2_side_margin)
      .def_readwrite("max_expansions", &Config::max_expansions)
      .def_readwrite("index_cell", &Config::index_cell)
      .def_readwrite("point_inflation", &Config::point_inflation)
      .def_readwrite("contact_weight", &Config::contact_weight)
      .def_readwrite("avoid_contact", &Config::avoid_contact)
      .def_readwrite("refuse_slide_under", &Config::refuse_slide_under)
      .def_readwrite("validate_smoothing", &Config::validate_smoothing)
      .def_readwrite("trajectory_step", &Config::trajectory_step)
      .def_readwrite("crop_growth", &Config::crop_growth)
      .def_readwrite("clear_above", &Config::clear_above)
      .def_readwrite("rear_margin", &Config::rear_margin)
      .def_readwrite("max_setback", &Config::max_setback);

  using NativePlan = Plan<double>;
  py::class_<NativePlan>(module, "Plan")
      .def_property_readonly("status", [](const NativePlan& p) { return planStatusName(p.status); })
      .def_readonly("message", &NativePlan::message)
      .def_readonly("waypoints", &NativePlan::waypoints)
      .def_readonly("trajectory", &NativePlan::trajectory)
      .def_readonly("final_segment", &NativePlan::final_segment)
      .def_readonly("smoothing_kept", &NativePlan::smoothing_kept)
      .def_readonly("expansions", &NativePlan::expansions)
      .def_readonly("cost", &NativePlan::cost)
      .def_readonly("target_points_used", &NativePlan::target_points_used)
      .def_readonly("obstacle_points_used", &NativePlan::obstacle_points_used)
      .def_readonly("planning_time_s", &NativePlan::planning_time_s);

  module.def(
      "plan_pregrasp",
      [](const PointsIn& target, const PointsIn& obstacles, const Vector3<double>& start,
         const Vector3<double>& goal, const Vector3<double>& final_goal,
         const Vector3<double>& gripper_size, const Config& config) {
        py::gil_scoped_release release;
        return planPregrasp<double>(target, obstacles, start, goal, final_goal, gripper_size,
                                    config);
      },
      py::arg("target_points"), py::arg("obstacle_points"), py::arg("start"), py::arg("goal"),
      py::arg("final_goal"), py::arg("gripper_size"), py::arg("config"));

  // The recipe's entry points share their arguments; the result is a Plan or None.
  auto def_recipe = [&module](const char* name, auto planner, const char* doc) {
    module.def(
        name,
        [planner](const PointsIn& target, const PointsIn& obstacles, const Vector3<double>& start,
                  const Vector3<double>& goal, const Vector3<double>& final_goal,
                  const Vector3<double>& gripper_size, const Config& config, double cable_radius) {
          py::gil_scoped_release release;
          return planner(target, obstacles, start, goal, final_goal, gripper_size, config,
                         cable_radius);
        },
        py::arg("target_points"), py::arg("obstacle_points"), py::arg("start"), py::arg("goal"),
        py::arg("final_goal"), py::arg("gripper_size"), py::arg("config"), py::arg("cable_radius"),
        doc);
  };
  def_recipe("plan_approach", &planApproach<double>,
             "The plan with every improvement the config turns on.");
  def_recipe("plan_over_cables", &planOverCables<double>,
             "The plan over the cables above the goal, or None when none is over the footprint.");

  module.def("plan_straight", &planStraight<double>, py::arg("start"), py::arg("goal"),
             py::arg("final_goal"), py::arg("step"));
  module.def("straight_line", &straightLine<double>, py::arg("start"), py::arg("end"),
             py::arg("step"));

  module.def(
      "select_target_cable",
      [](const std::vector<Points3<double>>& clouds, const Vector3<double>& tip) {
        std::vector<double> distances;
        const Eigen::Index index = selectTargetCable(clouds, tip, &distances);
        return py::make_tuple(index, distances);
      },
      py::arg("clouds"), py::arg("k5"));

  module.def(
      "densify_polyline",
      [](const PointsIn& points, double spacing) { return densifyPolyline(points, spacing); },
      py::arg("points"), py::arg("spacing"));

  module.def("pushing_rules_allow", &moveAllowed<double>, py::arg("target_points"),
             py::arg("obstacle_points"), py::arg("start"), py::arg("end"), py::arg("gripper_size"),
             py::arg("goal"), py::arg("config"),
             "Whether one move start -> end of the tip obeys the rules (crop around goal).");
}

}  // namespace tabgrasp::bindings
