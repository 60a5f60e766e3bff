// The pushing planner of the paper: A* over a 3D lattice from the start p_0 to the pre-grasp
// goal p_p inside a crop around the target, where a move is refused when
//   1. it advances the gripper (+y) and a cable point crosses the gripper's front face;
//   2. it advances the gripper while obstacle points lie diagonally in front of and above it
//      (it would slide under an obstacle);
//   3. it raises the gripper (+z) and an obstacle point crosses the gripper's top face.
// Downward and sideways moves may pass through cables: that is the push. Every rule is a
// swept-box question answered in O(1) by a BoxCounter over the cropped points.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <queue>
#include <string>
#include <vector>

#include "tabgrasp/box_counter.hpp"
#include "tabgrasp/spline.hpp"
#include "tabgrasp/types.hpp"

namespace tabgrasp {

enum class PlanStatus : std::uint8_t {
  kFound = 0,
  kNoPath = 1,
  kBudgetExhausted = 2,
  kInvalidInput = 3
};

inline const char* planStatusName(PlanStatus status) {
  switch (status) {
    case PlanStatus::kFound:
      return "found";
    case PlanStatus::kNoPath:
      return "no_path";
    case PlanStatus::kBudgetExhausted:
      return "budget_exhausted";
    default:
      return "invalid_input";
  }
}

template <typename Scalar>
struct PlannerConfig {
  using Vec3 = Vector3<Scalar>;
  Scalar resolution = Scalar(0.002);  ///< lattice step (m)
  int connectivity = 26;              ///< 6 (axis moves) or 26 (diagonals too)
  Vec3 crop_size{Scalar(0.08), Scalar(0.04), Scalar(0.04)};
  Vec3 crop_offset{Scalar(0), Scalar(-0.015), Scalar(0.01)};  ///< crop centre minus goal
  Scalar rule2_ahead = Scalar(0.01);     ///< rule-2 region depth in front of the front face
  Scalar rule2_above = Scalar(0.015);    ///< rule-2 region height above the top face
  Scalar rule2_side_margin = Scalar(0);  ///< rule-2 region extra width on each side
  std::int64_t max_expansions = 500000;
  Scalar index_cell = Scalar(0.0005);  ///< voxel size of the point index (rule resolution)
  /// Each cable point counts as a cube of this half-size (e.g. the cable radius); 0 = paper.
  Scalar point_inflation = Scalar(0);
  /// Extra cost per obstacle point inside the swept gripper per metre moved: prefers paths
  /// that push fewer cables. 0 = the paper's pure Euclidean cost.
  Scalar contact_weight = Scalar(0);
  /// Generalises rule 2 to every horizontal move: refuse a move that brings an obstacle point
  /// lying above the top face into the gripper's footprint (sliding sideways or forward under
  /// a cable). The paper checks only the region ahead, so side moves can slip under cables.
  bool refuse_slide_under = false;
  /// Classical motion planning instead of pushing: a move is refused whenever the swept
  /// gripper box contains any cable point (the `avoid` baseline).
  bool avoid_contact = false;
  /// Check the smoothed trajectory against the rules and keep the lattice path if it fails.
  bool validate_smoothing = false;
  Scalar trajectory_step = Scalar(0.001);  ///< spacing of the executed trajectory samples
  /// Enlarge the crop by this much (x, y, z), the extra y in front of the goal and the extra z
  /// above it, so the gripper can back out from under a cable and rise over it. 0 = paper.
  Vec3 crop_growth{Scalar(0), Scalar(0), Scalar(0)};
  /// Goal handling of planApproach (recipe.hpp): when obstacle points lie over the gripper's
  /// footprint at the goal, plan to the pose above the goal that clears them and descend,
  /// pushing them down, instead of sliding under them (the direct plan when that fails).
  bool clear_above = false;
  /// With clear_above: descend this far behind the cables over the footprint nearest the rear
  /// face, then advance to the goal, so that they end under the gripper instead of rolling off
  /// its rear edge and springing back over it. 0 descends straight onto the goal.
  Scalar rear_margin = Scalar(0);
  Scalar max_setback = Scalar(0.01);  ///< cap of that setback (m)

  /// The planner of the paper: every improvement off.
  static PlannerConfig paper() { return {}; }
  /// The shipped recipe (`tabgrasp`): the improvements that measured best together
  /// (benchmarks/RESULTS.md), each of which `paper` leaves off.
  static PlannerConfig shipped() {
    PlannerConfig config;
    config.point_inflation = Scalar(0.001);  // the rules see the cable surface (1 mm radius)
    config.refuse_slide_under = true;
    config.crop_growth = Vec3(Scalar(0), Scalar(0.03), Scalar(0.02));
    config.clear_above = true;
    config.rear_margin = Scalar(0.005);
    return config;
  }
};

template <typename Scalar>
struct Plan {
  PlanStatus status = PlanStatus::kInvalidInput;
  std::string message;
  Points3<Scalar> waypoints;      ///< lattice path with the exact start and goal, (W, 3)
  Points3<Scalar> trajectory;     ///< smoothed path to the goal, (T, 3)
  Points3<Scalar> final_segment;  ///< straight line from the goal to the final grasp, (F, 3)
  bool smoothing_kept = false;    ///< false when the smoothed path broke a rule
  std::int64_t expansions = 0;
  Scalar cost = 0;
  Eigen::Index target_points_used = 0, obstacle_points_used = 0;
  double planning_time_s = 0;
};

/// The rules of the paper for one gripper box and one set of cropped points.
template <typename Scalar>
class PushingRules {
 public:
  using Vec3 = Vector3<Scalar>;

  PushingRules(const BoxCounter<Scalar>* all_points, const BoxCounter<Scalar>* obstacles,
               const Vec3& gripper_size, const PlannerConfig<Scalar>& config)
      : all_(all_points),
        obstacles_(obstacles),
        half_(gripper_size / 2),
        length_(gripper_size.y()),
        config_(config) {}

  /// True when the move a -> b of the gripper tip breaks none of the three rules.
  bool allowed(const Vec3& a, const Vec3& b) const {
    const Scalar e = config_.point_inflation;
    if (config_.avoid_contact) {
      const Vec3 low(std::min(a.x(), b.x()) - half_.x() - e, std::min(a.y(), b.y()) - length_ - e,
                     std::min(a.z(), b.z()) - half_.z() - e);
      const Vec3 high(std::max(a.x(), b.x()) + half_.x() + e, std::max(a.y(), b.y()) + e,
                      std::max(a.z(), b.z()) + half_.z() + e);
      return !all_->any(low, high);
    }
    if (b.y() > a.y()) {
      const Vec3 low(std::min(a.x(), b.x()) - half_.x() - e, a.y() - e,
                     std::min(a.z(), b.z()) - half_.z() - e);
      const Vec3 high(std::max(a.x(), b.x()) + half_.x() + e, b.y() + e,
                      std::max(a.z(), b.z()) + half_.z() + e);
      if (all_->any(low, high)) return false;   // rule 1: the front face hits a cable
      if (obstacleAheadAbove(a)) return false;  // rule 2
    }
    if (config_.refuse_slide_under && slidesUnderObstacle(a, b)) return false;
    if (b.z() > a.z()) {
      const Vec3 low(std::min(a.x(), b.x()) - half_.x() - e, std::min(a.y(), b.y()) - length_ - e,
                     a.z() + half_.z() - e);
      const Vec3 high(std::max(a.x(), b.x()) + half_.x() + e, std::max(a.y(), b.y()) + e,
                      b.z() + half_.z() + e);
      if (obstacles_->any(low, high)) return false;  // rule 3: the top face lifts an obstacle
    }
    return true;
  }

  bool obstacleAheadAbove(const Vec3& tip) const {
    const Scalar e = config_.point_inflation;
    const Scalar side = half_.x() + config_.rule2_side_margin + e;
    const Scalar top = tip.z() + half_.z();
    return obstacles_->any(
        Vec3(tip.x() - side, tip.y() - e, top - e),
        Vec3(tip.x() + side, tip.y() + config_.rule2_ahead + e, top + config_.rule2_above + e));
  }

  /// True when obstacle points above the higher top face of a and b lie over the footprint at
  /// b but not over the footprint at a: the move would bring them above the gripper.
  bool slidesUnderObstacle(const Vec3& a, const Vec3& b) const {
    if (a.x() == b.x() && a.y() == b.y()) return false;
    const Scalar e = config_.point_inflation;
    const Scalar top = std::max(a.z(), b.z()) + half_.z();
    const Scalar sky = std::numeric_limits<Scalar>::max();
    const Vec3 low_b(b.x() - half_.x() - e, b.y() - length_ - e, top);
    const Vec3 high_b(b.x() + half_.x() + e, b.y() + e, sky);
    const std::int64_t over_b = obstacles_->count(low_b, high_b);
    if (over_b == 0) return false;
    const Vec3 low_a(a.x() - half_.x() - e, a.y() - length_ - e, top);
    const Vec3 high_a(a.x() + half_.x() + e, a.y() + e, sky);
    const Vec3 low_both = low_a.cwiseMax(low_b), high_both = high_a.cwiseMin(high_b);
    const bool overlap = (low_both.array() <= high_both.array()).all();
    return over_b > (overlap ? obstacles_->count(low_both, high_both) : 0);
  }

  /// Obstacle points inside the gripper box swept from a to b (the cables it pushes).
  std::int64_t pushedObstacles(const Vec3& a, const Vec3& b) const {
    const Vec3 margin = half_ + Vec3::Constant(config_.point_inflation);
    const Vec3 low(std::min(a.x(), b.x()) - margin.x(),
                   std::min(a.y(), b.y()) - length_ - config_.point_inflation,
                   std::min(a.z(), b.z()) - margin.z());
    const Vec3 high(std::max(a.x(), b.x()) + margin.x(),
                    std::max(a.y(), b.y()) + config_.point_inflation,
                    std::max(a.z(), b.z()) + margin.z());
    return obstacles_->count(low, high);
  }

 private:
  const BoxCounter<Scalar>* all_;
  const BoxCounter<Scalar>* obstacles_;
  Vec3 half_;
  Scalar length_;
  const PlannerConfig<Scalar>& config_;
};

namespace detail {

template <typename Scalar>
void validatePlannerConfig(const PlannerConfig<Scalar>& config) {
  require(config.resolution > Scalar(0) && std::isfinite(config.resolution),
          "resolution must be positive");
  require(config.connectivity == 6 || config.connectivity == 26, "connectivity must be 6 or 26");
  requireFinite(config.crop_size, "crop_size");
  requireFinite(config.crop_offset, "crop_offset");
  require((config.crop_size.array() > Scalar(0)).all(), "crop_size must be positive");
  require(config.rule2_ahead >= 0 && config.rule2_above >= 0 && config.rule2_side_margin >= 0,
          "rule-2 region sizes must be non-negative");
  require(config.max_expansions > 0, "max_expansions must be positive");
  require(config.index_cell > Scalar(0) && std::isfinite(config.index_cell),
          "index_cell must be positive and finite");
  require(config.point_inflation >= 0 && config.contact_weight >= 0 &&
              std::isfinite(config.point_inflation) && std::isfinite(config.contact_weight),
          "point_inflation and contact_weight must be finite and non-negative");
  require(std::isfinite(config.rule2_ahead) && std::isfinite(config.rule2_above) &&
              std::isfinite(config.rule2_side_margin) && std::isfinite(config.trajectory_step),
          "rule-2 sizes and trajectory_step must be finite");
  require(config.trajectory_step > Scalar(0), "trajectory_step must be positive");
  requireFinite(config.crop_growth, "crop_growth");
  require((config.crop_growth.array() >= Scalar(0)).all(), "crop_growth must be non-negative");
  const Vector3<Scalar> crop = config.crop_size + config.crop_growth;
  const Scalar nodes = (crop / config.resolution).array().floor().prod();
  require(nodes <= Scalar(2e7), "the lattice has over 20 million nodes: raise the resolution");
  require(std::isfinite(config.rear_margin) && config.rear_margin >= 0,
          "rear_margin must be finite and non-negative");
  // The setback search tries every whole millimetre up to max_setback: bounded by the crop.
  require(std::isfinite(config.max_setback) && config.max_setback >= 0 &&
              config.max_setback <= crop.y(),
          "max_setback must be non-negative and within the crop's depth");
}

/// The config with its crop grown by crop_growth (and crop_growth zero): the crop centre
/// moves by half the growth towards -y (in front of the goal) and +z (above it).
template <typename Scalar>
PlannerConfig<Scalar> grownCrop(PlannerConfig<Scalar> config) {
  const Vector3<Scalar>& growth = config.crop_growth;
  config.crop_offset = config.crop_offset + Vector3<Scalar>(0, -growth.y(), growth.z()) / 2;
  config.crop_size = config.crop_size + growth;
  config.crop_growth.setZero();
  return config;
}

/// The crop box around a goal and the indexes over the cable points inside it; points outside
/// are dropped, as in the paper.
template <typename Scalar>
struct CroppedPoints {
  Vector3<Scalar> lower, upper;
  BoxCounter<Scalar> all, obstacles;
  Eigen::Index targets_used = 0, obstacles_used = 0;

  /// `config` has its crop grown already (grownCrop).
  CroppedPoints(const Eigen::Ref<const Points3<Scalar>>& target_points,
                const Eigen::Ref<const Points3<Scalar>>& obstacle_points,
                const Vector3<Scalar>& goal, const PlannerConfig<Scalar>& config)
      : lower(goal + config.crop_offset - config.crop_size / 2),
        upper(goal + config.crop_offset + config.crop_size / 2),
        all(lower, upper, config.index_cell),
        obstacles(lower, upper, config.index_cell) {
    all.insert(target_points);
    all.insert(obstacle_points);
    obstacles.insert(obstacle_points);
    all.build();
    obstacles.build();
    for (Eigen::Index i = 0; i < target_points.rows(); ++i)
      targets_used += contains(target_points.row(i).transpose());
    for (Eigen::Index i = 0; i < obstacle_points.rows(); ++i)
      obstacles_used += contains(obstacle_points.row(i).transpose());
  }
  bool contains(const Vector3<Scalar>& p) const {
    return (p.array() >= lower.array()).all() && (p.array() <= upper.array()).all();
  }
};

template <typename Scalar>
void validatePlanInput(const Eigen::Ref<const Points3<Scalar>>& target_points,
                       const Eigen::Ref<const Points3<Scalar>>& obstacle_points,
                       const Vector3<Scalar>& start, const Vector3<Scalar>& goal,
                       const Vector3<Scalar>& final_goal, const Vector3<Scalar>& gripper_size,
                       const PlannerConfig<Scalar>& config) {
  validatePlannerConfig(config);
  requireFinite(target_points, "target_points");
  requireFinite(obstacle_points, "obstacle_points");
  requireFinite(start, "start");
  requireFinite(goal, "goal");
  requireFinite(final_goal, "final_goal");
  requireFinite(gripper_size, "gripper_size");
  require((gripper_size.array() > Scalar(0)).all(), "gripper_size must be positive");
}

/// Integer lattice anchored at the goal, clipped to the crop.
template <typename Scalar>
struct Lattice {
  Vector3<Scalar> origin;  // the goal
  Scalar step;
  Eigen::Vector3i lower, count;

  Lattice(const Vector3<Scalar>& goal, Scalar resolution, const Vector3<Scalar>& crop_lower,
          const Vector3<Scalar>& crop_upper)
      : origin(goal), step(resolution) {
    for (int axis = 0; axis < 3; ++axis) {
      lower(axis) = static_cast<int>(std::ceil((crop_lower(axis) - goal(axis)) / step - 1e-9));
      const int upper = static_cast<int>(std::floor((crop_upper(axis) - goal(axis)) / step + 1e-9));
      count(axis) = upper - lower(axis) + 1;
    }
  }
  std::int64_t size() const { return std::int64_t(count(0)) * count(1) * count(2); }
  bool contains(const Eigen::Vector3i& c) const {
    return ((c - lower).array() >= 0).all() && ((c - lower).array() < count.array()).all();
  }
  std::int64_t index(const Eigen::Vector3i& c) const {
    const Eigen::Vector3i r = c - lower;
    return (std::int64_t(r(0)) * count(1) + r(1)) * count(2) + r(2);
  }
  Eigen::Vector3i cell(std::int64_t index) const {
    const int z = int(index % count(2));
    const int y = int((index / count(2)) % count(1));
    const int x = int(index / (std::int64_t(count(1)) * count(2)));
    return Eigen::Vector3i(x, y, z) + lower;
  }
  Vector3<Scalar> position(const Eigen::Vector3i& c) const {
    return origin + step * c.cast<Scalar>();
  }
};

inline std::vector<Eigen::Vector3i> latticeMoves(int connectivity) {
  std::vector<Eigen::Vector3i> moves;
  for (int dx = -1; dx <= 1; ++dx)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dz = -1; dz <= 1; ++dz) {
        const int nonzero = (dx != 0) + (dy != 0) + (dz != 0);
        if (nonzero == 0 || (connectivity == 6 && nonzero > 1)) continue;
        moves.emplace_back(dx, dy, dz);
      }
  return moves;
}

/// Points of `path` (W, 3) resampled every `step` metres along a least-squares spline,
/// with the exact start and end kept.
template <typename Scalar>
Points3<Scalar> smoothPath(const Points3<Scalar>& path, Scalar step) {
  if (path.rows() < 4) return path;
  SplineFitOptions<Scalar> options;
  options.n_control = static_cast<int>(std::max<Eigen::Index>(4, path.rows() / 2));
  const CubicSpline3<Scalar> spline = CubicSpline3<Scalar>::fit(path, options);
  const int samples = std::max(2, static_cast<int>(std::ceil(spline.length() / step)) + 1);
  Points3<Scalar> smooth = spline.sample(std::min(samples, 100000));
  smooth.row(0) = path.row(0);
  smooth.row(smooth.rows() - 1) = path.row(path.rows() - 1);
  return smooth;
}

}  // namespace detail

/// Points (K, 3) from `from` to `to` at most `step` apart (at most 100000), both ends included.
template <typename Scalar>
Points3<Scalar> straightLine(const Vector3<Scalar>& from, const Vector3<Scalar>& to, Scalar step) {
  detail::requireFinite(from, "from");
  detail::requireFinite(to, "to");
  detail::require(step > Scalar(0) && std::isfinite(step), "step must be positive and finite");
  const Scalar pieces = std::min(std::ceil((to - from).norm() / step), Scalar(99999));
  Points3<Scalar> line(std::max(2, static_cast<int>(pieces) + 1), 3);
  for (Eigen::Index i = 0; i < line.rows(); ++i) {
    const Scalar t = Scalar(i) / Scalar(line.rows() - 1);
    line.row(i) = ((Scalar(1) - t) * from + t * to).transpose();
  }
  return line;
}

/// Resamples an ordered polyline (N, 3) so that consecutive points are at most `spacing`
/// apart. The paper feeds the planner the chain joints (1 cm apart), so a cable can pass
/// through the gripper's 1 cm face between two of them; densified clouds close that gap.
template <typename Scalar, typename Derived>
Points3<Scalar> densifyPolyline(const Eigen::MatrixBase<Derived>& points, Scalar spacing) {
  detail::require(points.cols() == 3, "points must have 3 columns");
  detail::requireFinite(points, "points");
  detail::require(spacing > Scalar(0) && std::isfinite(spacing), "spacing must be positive");
  std::vector<Vector3<Scalar>> dense;
  for (Eigen::Index i = 0; i + 1 < points.rows(); ++i) {
    const Vector3<Scalar> a = points.row(i).transpose(), b = points.row(i + 1).transpose();
    const int pieces = std::max(1, static_cast<int>(std::ceil((b - a).norm() / spacing)));
    detail::require(pieces <= 1000000, "spacing is too small for this polyline");
    for (int k = 0; k < pieces; ++k) dense.push_back(a + (b - a) * (Scalar(k) / Scalar(pieces)));
  }
  if (points.rows() > 0) dense.push_back(points.row(points.rows() - 1).transpose());
  Points3<Scalar> out(static_cast<Eigen::Index>(dense.size()), 3);
  for (std::size_t i = 0; i < dense.size(); ++i) out.row(Eigen::Index(i)) = dense[i].transpose();
  return out;
}

/// Plans the gripper tip from `start` to `goal` (then straight to `final_goal`).
/// target_points (T, 3) and obstacle_points (O, 3) are cable points in the world frame;
/// gripper_size is the box's (width x, length y, height z); its tip is the centre of its +y face.
template <typename Scalar>
Plan<Scalar> planPregrasp(const Eigen::Ref<const Points3<Scalar>>& target_points,
                          const Eigen::Ref<const Points3<Scalar>>& obstacle_points,
                          const Vector3<Scalar>& start, const Vector3<Scalar>& goal,
                          const Vector3<Scalar>& final_goal, const Vector3<Scalar>& gripper_size,
                          const PlannerConfig<Scalar>& given = {}) {
  using Vec3 = Vector3<Scalar>;
  const auto clock_start = std::chrono::steady_clock::now();
  detail::validatePlanInput(target_points, obstacle_points, start, goal, final_goal, gripper_size,
                            given);
  const PlannerConfig<Scalar> config = detail::grownCrop(given);

  Plan<Scalar> plan;
  auto finish = [&](PlanStatus status, std::string message) {
    plan.status = status;
    plan.message = std::move(message);
    plan.planning_time_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - clock_start).count();
    return plan;
  };

  const detail::CroppedPoints<Scalar> cropped(target_points, obstacle_points, goal, config);
  if (!cropped.contains(start)) {
    return finish(PlanStatus::kInvalidInput, "start lies outside the crop");
  }
  plan.target_points_used = cropped.targets_used;
  plan.obstacle_points_used = cropped.obstacles_used;
  const PushingRules<Scalar> rules(&cropped.all, &cropped.obstacles, gripper_size, config);

  const detail::Lattice<Scalar> lattice(goal, config.resolution, cropped.lower, cropped.upper);
  const Eigen::Vector3i goal_cell = Eigen::Vector3i::Zero();
  if (!lattice.contains(goal_cell)) {
    return finish(PlanStatus::kInvalidInput, "the goal is not on the cropped lattice");
  }
  // The start is off the lattice (which is anchored at the goal): enter it at the nearest
  // corner of the start's lattice cell that the rules let the gripper reach.
  Eigen::Vector3i start_cell = Eigen::Vector3i::Zero();
  bool entered = false, any_inside = false;
  {
    const Vec3 scaled = (start - goal) / config.resolution;
    std::vector<std::pair<Scalar, Eigen::Vector3i>> corners;
    for (int corner = 0; corner < 8; ++corner) {
      Eigen::Vector3i cell;
      for (int axis = 0; axis < 3; ++axis) {
        cell(axis) = static_cast<int>((corner >> axis) & 1 ? std::ceil(scaled(axis))
                                                           : std::floor(scaled(axis)));
      }
      corners.emplace_back((lattice.position(cell) - start).squaredNorm(), cell);
    }
    std::sort(corners.begin(), corners.end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    for (const auto& [distance, cell] : corners) {
      if (!lattice.contains(cell)) continue;
      any_inside = true;
      if (rules.allowed(start, lattice.position(cell))) {
        start_cell = cell;
        entered = true;
        break;
      }
    }
  }
  if (!any_inside) return finish(PlanStatus::kInvalidInput, "start is not on the cropped lattice");
  if (!entered) {
    return finish(PlanStatus::kNoPath,
                  "no lattice node next to the start is reachable by the rules");
  }

  const std::int64_t n_nodes = lattice.size();
  std::vector<Scalar> cost_to(n_nodes, std::numeric_limits<Scalar>::infinity());
  std::vector<std::int64_t> parent(n_nodes, -1);
  std::vector<std::uint8_t> closed(n_nodes, 0);
  using Entry = std::pair<Scalar, std::int64_t>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> open;
  const auto moves = detail::latticeMoves(config.connectivity);
  auto heuristic = [&](const Eigen::Vector3i& c) {
    return config.resolution * c.template cast<Scalar>().norm();
  };

  const std::int64_t start_index = lattice.index(start_cell), goal_index = lattice.index(goal_cell);
  cost_to[start_index] = 0;
  open.emplace(heuristic(start_cell), start_index);
  bool found = false;
  while (!open.empty()) {
    const auto [priority, node] = open.top();
    open.pop();
    if (closed[node]) continue;
    if (node == goal_index) {
      found = true;
      break;
    }
    if (plan.expansions >= config.max_expansions) {
      return finish(PlanStatus::kBudgetExhausted, "expansion budget exhausted");
    }
    closed[node] = 1;
    ++plan.expansions;
    const Eigen::Vector3i cell = lattice.cell(node);
    const Vec3 here = lattice.position(cell);
    for (const Eigen::Vector3i& move : moves) {
      const Eigen::Vector3i next_cell = cell + move;
      if (!lattice.contains(next_cell)) continue;
      const std::int64_t next = lattice.index(next_cell);
      if (closed[next]) continue;
      const Vec3 there = lattice.position(next_cell);
      if (!rules.allowed(here, there)) continue;
      const Scalar length = config.resolution * move.template cast<Scalar>().norm();
      Scalar step_cost = length;
      if (config.contact_weight > 0) {
        step_cost += config.contact_weight * length * Scalar(rules.pushedObstacles(here, there));
      }
      const Scalar candidate = cost_to[node] + step_cost;
      if (candidate < cost_to[next]) {
        cost_to[next] = candidate;
        parent[next] = node;
        open.emplace(candidate + heuristic(next_cell), next);
      }
    }
  }
  if (!found) return finish(PlanStatus::kNoPath, "no lattice path satisfies the pushing rules");

  std::vector<Vec3> reversed{goal};
  for (std::int64_t node = parent[goal_index]; node != -1; node = parent[node]) {
    reversed.push_back(lattice.position(lattice.cell(node)));
  }
  if ((reversed.back() - start).norm() > Scalar(0)) reversed.push_back(start);
  plan.waypoints.resize(static_cast<Eigen::Index>(reversed.size()), 3);
  for (std::size_t i = 0; i < reversed.size(); ++i) {
    plan.waypoints.row(Eigen::Index(i)) = reversed[reversed.size() - 1 - i].transpose();
  }
  plan.cost = cost_to[goal_index];

  plan.trajectory = detail::smoothPath(plan.waypoints, config.trajectory_step);
  plan.smoothing_kept = true;
  if (config.validate_smoothing) {
    for (Eigen::Index i = 0; i + 1 < plan.trajectory.rows() && plan.smoothing_kept; ++i) {
      plan.smoothing_kept =
          rules.allowed(plan.trajectory.row(i).transpose(), plan.trajectory.row(i + 1).transpose());
    }
    if (!plan.smoothing_kept) plan.trajectory = plan.waypoints;
  }
  plan.final_segment = straightLine(goal, final_goal, config.trajectory_step);
  return finish(PlanStatus::kFound, "");
}

/// Whether the single tip move from -> to obeys the rules, with the points cropped around
/// `goal` exactly as planPregrasp crops them.
template <typename Scalar>
bool moveAllowed(const Eigen::Ref<const Points3<Scalar>>& target_points,
                 const Eigen::Ref<const Points3<Scalar>>& obstacle_points,
                 const Vector3<Scalar>& from, const Vector3<Scalar>& to,
                 const Vector3<Scalar>& gripper_size, const Vector3<Scalar>& goal,
                 const PlannerConfig<Scalar>& given = {}) {
  detail::validatePlanInput(target_points, obstacle_points, from, goal, goal, gripper_size, given);
  detail::requireFinite(to, "end");
  const PlannerConfig<Scalar> config = detail::grownCrop(given);
  const detail::CroppedPoints<Scalar> cropped(target_points, obstacle_points, goal, config);
  return PushingRules<Scalar>(&cropped.all, &cropped.obstacles, gripper_size, config)
      .allowed(from, to);
}

/// Index of the cable whose least-squares spline passes closest to `tip` (the pull tab's k5).
/// Clouds with fewer than 4 points are measured by their nearest point.
template <typename Scalar>
Eigen::Index selectTargetCable(const std::vector<Points3<Scalar>>& clouds,
                               const Vector3<Scalar>& tip,
                               std::vector<Scalar>* distances_out = nullptr) {
  detail::require(!clouds.empty(), "no cable clouds given");
  detail::requireFinite(tip, "k5");
  std::vector<Scalar> distances(clouds.size());
  for (std::size_t c = 0; c < clouds.size(); ++c) {
    const Points3<Scalar>& cloud = clouds[c];
    detail::requireNonEmpty(cloud, "cable cloud " + std::to_string(c));
    detail::requireFinite(cloud, "cable cloud " + std::to_string(c));
    if (cloud.rows() >= 4) {
      distances[c] = CubicSpline3<Scalar>::fit(cloud).project(tip).distance;
    } else {
      distances[c] = (cloud.rowwise() - tip.transpose()).rowwise().norm().minCoeff();
    }
  }
  if (distances_out) *distances_out = distances;
  return std::min_element(distances.begin(), distances.end()) - distances.begin();
}

}  // namespace tabgrasp
