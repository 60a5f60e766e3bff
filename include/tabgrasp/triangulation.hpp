// N-view triangulation: linear DLT on normalised image coordinates, then Gauss-Newton
// refinement of the pixel reprojection error, for many points at once.
#pragma once

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "tabgrasp/camera.hpp"

namespace tabgrasp {

/// Why a point could not be trusted; OK is the only good outcome.
enum class TriangulationStatus : std::uint8_t {
  kOk = 0,
  kBehindCamera = 1,   ///< the solution lies at or behind the image plane of some view
  kParallelRays = 2,   ///< the rays are (nearly) parallel: depth is unobservable
  kIllConditioned = 3  ///< the linear system has no well-defined null vector
};

template <typename Scalar>
struct TriangulationOptions {
  int max_iterations = 10;
  /// Rays closer than this angle (radians) between every pair of views count as parallel.
  Scalar min_ray_angle = Scalar(1e-3);
  /// Stop when a Gauss-Newton step moves the point less than this (metres).
  Scalar step_tolerance = Scalar(1e-12);
};

template <typename Scalar>
struct TriangulationResult {
  Points3<Scalar> points;                   ///< (N, 3)
  RowMatrix<Scalar> reprojection_error;     ///< (N, V) pixels
  Points3<Scalar> linear_points;            ///< (N, 3) DLT before refinement
  std::vector<TriangulationStatus> status;  ///< (N,)
  bool ok(Eigen::Index i) const { return status[i] == TriangulationStatus::kOk; }
};

namespace detail {

template <typename Scalar>
Vector3<Scalar> linearTriangulation(const std::vector<PinholeCamera<Scalar>>& cameras,
                                    const std::vector<Eigen::Matrix<Scalar, 3, 4>>& extrinsics,
                                    const std::vector<Vector3<Scalar>>& normalized,
                                    bool* ill_conditioned) {
  // Accumulating A^T A (4x4) avoids a (2V x 4) SVD per point; the normalised coordinates
  // keep its conditioning close to that of the SVD.
  Eigen::Matrix<Scalar, 4, 4> normal = Eigen::Matrix<Scalar, 4, 4>::Zero();
  for (std::size_t v = 0; v < cameras.size(); ++v) {
    const auto& P = extrinsics[v];
    const Eigen::Matrix<Scalar, 1, 4> row_u = normalized[v].x() * P.row(2) - P.row(0);
    const Eigen::Matrix<Scalar, 1, 4> row_v = normalized[v].y() * P.row(2) - P.row(1);
    normal += row_u.transpose() * row_u + row_v.transpose() * row_v;
  }
  // The homogeneous solution is the eigenvector of the smallest eigenvalue. Rather than a
  // full 4x4 eigensolver, start from the inhomogeneous (w = 1) solution, which is already
  // close, and polish it by inverse iteration, which converges at the (tiny) ratio of the
  // two smallest eigenvalues.
  const Eigen::LDLT<Matrix3<Scalar>> block(normal.template topLeftCorner<3, 3>());
  const Vector3<Scalar> pivots = block.vectorD().cwiseAbs();
  *ill_conditioned =
      block.info() != Eigen::Success || !(pivots.minCoeff() > Scalar(1e-14) * pivots.maxCoeff());
  if (*ill_conditioned) return Vector3<Scalar>::Constant(std::numeric_limits<Scalar>::quiet_NaN());
  Eigen::Matrix<Scalar, 4, 1> homogeneous;
  homogeneous << block.solve(-normal.template topRightCorner<3, 1>()), Scalar(1);
  const Eigen::LDLT<Eigen::Matrix<Scalar, 4, 4>> full(normal);
  for (int iteration = 0; iteration < 2; ++iteration) {
    const Eigen::Matrix<Scalar, 4, 1> next = full.solve(homogeneous.normalized());
    const Scalar largest = next.cwiseAbs().maxCoeff();
    if (!std::isfinite(largest) || !(largest > Scalar(0))) break;
    // LDLT zeroes the components along zero pivots, so on exactly singular (noiseless) data
    // the step can leave the null vector: keep it only if the Rayleigh quotient drops.
    const Eigen::Matrix<Scalar, 4, 1> candidate = next / largest;
    auto rayleigh = [&](const Eigen::Matrix<Scalar, 4, 1>& v) {
      return v.dot(normal * v) / v.squaredNorm();
    };
    if (!(rayleigh(candidate) < rayleigh(homogeneous))) break;
    homogeneous = candidate;
  }
  homogeneous.normalize();
  *ill_conditioned = std::abs(homogeneous(3)) < Scalar(1e-12);
  return homogeneous.template head<3>() / homogeneous(3);
}

template <typename Scalar>
bool raysNearlyParallel(const std::vector<PinholeCamera<Scalar>>& cameras,
                        const std::vector<Vector3<Scalar>>& normalized, Scalar min_angle,
                        std::vector<Vector3<Scalar>>& directions) {
  for (std::size_t v = 0; v < cameras.size(); ++v) {
    directions[v] = (cameras[v].R_camera_world().transpose() * normalized[v]).normalized();
  }
  const Scalar max_cos = std::cos(min_angle);
  for (std::size_t a = 0; a < cameras.size(); ++a) {
    for (std::size_t b = a + 1; b < cameras.size(); ++b) {
      if (directions[a].dot(directions[b]) < max_cos) return false;
    }
  }
  return true;
}

/// Gauss-Newton on the pixel residuals with analytic Jacobians; returns false when a view
/// sees the point behind it.
template <typename Scalar>
bool refinePoint(const std::vector<PinholeCamera<Scalar>>& cameras,
                 const std::vector<Eigen::Matrix<Scalar, 2, 1>>& observed,
                 const TriangulationOptions<Scalar>& options, Vector3<Scalar>* point) {
  for (int iteration = 0; iteration < options.max_iterations; ++iteration) {
    Matrix3<Scalar> JtJ = Matrix3<Scalar>::Zero();
    Vector3<Scalar> Jtr = Vector3<Scalar>::Zero();
    for (std::size_t v = 0; v < cameras.size(); ++v) {
      const Vector3<Scalar> camera = cameras[v].toCamera(*point);
      if (!(camera.z() > Scalar(0))) return false;
      const Scalar inv_z = Scalar(1) / camera.z();
      const auto& K = cameras[v].K();
      const Scalar x = camera.x() * inv_z, y = camera.y() * inv_z;
      Eigen::Matrix<Scalar, 2, 1> residual(K(0, 0) * x + K(0, 1) * y + K(0, 2) - observed[v].x(),
                                           K(1, 1) * y + K(1, 2) - observed[v].y());
      Eigen::Matrix<Scalar, 2, 3> d_normalized;
      d_normalized << inv_z, 0, -x * inv_z, 0, inv_z, -y * inv_z;
      const Eigen::Matrix<Scalar, 2, 2> K2 = K.template topLeftCorner<2, 2>();
      const Eigen::Matrix<Scalar, 2, 3> J = K2 * d_normalized * cameras[v].R_camera_world();
      JtJ += J.transpose() * J;
      Jtr += J.transpose() * residual;
    }
    const Vector3<Scalar> step = JtJ.ldlt().solve(-Jtr);
    if (!step.allFinite()) break;
    *point += step;
    if (step.norm() < options.step_tolerance) break;
  }
  for (const auto& camera : cameras) {
    if (!(camera.toCamera(*point).z() > Scalar(0))) return false;
  }
  return true;
}

/// Reusable per-point buffers (V entries each), so the point loop allocates nothing.
template <typename Scalar>
struct PointScratch {
  std::vector<Vector3<Scalar>> normalized, directions;
  explicit PointScratch(std::size_t views) : normalized(views), directions(views) {}
};

/// Linear solution, then refinement, of one point from the given views.
template <typename Scalar>
TriangulationStatus solvePoint(const std::vector<PinholeCamera<Scalar>>& cameras,
                               const std::vector<Eigen::Matrix<Scalar, 3, 4>>& extrinsics,
                               const std::vector<Eigen::Matrix<Scalar, 2, 1>>& observed,
                               const TriangulationOptions<Scalar>& options,
                               PointScratch<Scalar>& scratch, Vector3<Scalar>* linear,
                               Vector3<Scalar>* point) {
  for (std::size_t v = 0; v < cameras.size(); ++v) {
    scratch.normalized[v] =
        cameras[v].K_inverse() * Vector3<Scalar>(observed[v].x(), observed[v].y(), 1);
  }
  bool ill_conditioned = false;
  *point = linearTriangulation(cameras, extrinsics, scratch.normalized, &ill_conditioned);
  *linear = *point;
  if (raysNearlyParallel(cameras, scratch.normalized, options.min_ray_angle, scratch.directions)) {
    return TriangulationStatus::kParallelRays;
  }
  if (ill_conditioned || !point->allFinite()) return TriangulationStatus::kIllConditioned;
  if (!refinePoint(cameras, observed, options, point)) return TriangulationStatus::kBehindCamera;
  return TriangulationStatus::kOk;
}

template <typename Scalar>
std::vector<Eigen::Matrix<Scalar, 3, 4>> extrinsicsOf(
    const std::vector<PinholeCamera<Scalar>>& cameras) {
  std::vector<Eigen::Matrix<Scalar, 3, 4>> extrinsics(cameras.size());
  for (std::size_t v = 0; v < cameras.size(); ++v) {
    extrinsics[v] << cameras[v].R_camera_world(), cameras[v].t_camera_world();
  }
  return extrinsics;
}

template <typename Scalar, typename Derived>
void checkTriangulationInput(std::size_t n_views, const Eigen::MatrixBase<Derived>& pixels,
                             const TriangulationOptions<Scalar>& options) {
  require(n_views >= 2, "triangulation needs at least two views");
  require(pixels.cols() == 2, "pixels must have 2 columns");
  require(pixels.rows() % static_cast<Eigen::Index>(n_views) == 0,
          "pixel rows must be a multiple of the view count");
  requireFinite(pixels, "pixels");
  require(options.max_iterations >= 0, "max_iterations must be non-negative");
}

}  // namespace detail

/// Triangulates N points seen in V >= 2 views.
/// pixels: (V * N, 2) stacked view by view, i.e. row v * N + i is point i in view v.
template <typename Scalar, typename Derived>
TriangulationResult<Scalar> triangulate(const std::vector<PinholeCamera<Scalar>>& cameras,
                                        const Eigen::MatrixBase<Derived>& pixels,
                                        const TriangulationOptions<Scalar>& options = {}) {
  detail::checkTriangulationInput(cameras.size(), pixels, options);
  const Eigen::Index n_views = static_cast<Eigen::Index>(cameras.size());
  const Eigen::Index n_points = pixels.rows() / n_views;
  const auto extrinsics = detail::extrinsicsOf(cameras);

  TriangulationResult<Scalar> result;
  result.points.resize(n_points, 3);
  result.linear_points.resize(n_points, 3);
  result.reprojection_error.resize(n_points, n_views);
  result.status.assign(n_points, TriangulationStatus::kOk);

  detail::PointScratch<Scalar> scratch(cameras.size());
  std::vector<Eigen::Matrix<Scalar, 2, 1>> observed(n_views);
  Vector3<Scalar> point, linear;
  for (Eigen::Index i = 0; i < n_points; ++i) {
    for (Eigen::Index v = 0; v < n_views; ++v) {
      observed[v] = pixels.row(v * n_points + i).transpose();
    }
    result.status[i] =
        detail::solvePoint(cameras, extrinsics, observed, options, scratch, &linear, &point);
    result.linear_points.row(i) = linear.transpose();
    result.points.row(i) = point.transpose();
    for (Eigen::Index v = 0; v < n_views; ++v) {
      result.reprojection_error(i, v) = (cameras[v].projectPoint(point) - observed[v]).norm();
    }
  }
  return result;
}

/// triangulateRobust's result: the consensus views of each point beside the usual fields.
///
/// status[i] describes the solve from point i's inlier views: kOk means the point lies in
/// front of each of them, not of every view. A view left out may see the point behind its
/// image plane, which is one way a wrong observation disagrees; its reprojection_error is
/// then NaN (projectPoint has no pixel there) and it is never an inlier.
template <typename Scalar>
struct RobustTriangulationResult : TriangulationResult<Scalar> {
  /// (N, V): the views point i was triangulated from; none when no two views agree.
  Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> inliers;
  /// Triangulated and agreed on by at least two views.
  bool ok(Eigen::Index i) const {
    return TriangulationResult<Scalar>::ok(i) && inliers.row(i).count() >= 2;
  }
};

/// triangulateRobust solves every pair of views: it takes at most this many.
constexpr std::size_t kMaxRobustViews = 32;

/// Triangulates N points seen in V >= 2 views, leaving out the views that disagree.
///
/// Least squares over every view lets one wrong observation pull the point. Here each point
/// is solved from every pair of views whose own two views agree with it (reprojection error
/// at most inlier_px); of those, the pair whose point all views agree with best (MSAC: the
/// sum of squared reprojection errors, each capped at inlier_px) wins, and the point is
/// solved again from the views within inlier_px of it. A point no two views agree on keeps
/// the all-view solution (that of triangulate) and no inliers. O(V^2) solves per point:
/// meant for a handful of views, at most kMaxRobustViews.
///
/// min_pair_angle (radians): a pair whose two rays meet at its point at a smaller angle
/// proposes nothing. Two nearby cameras fit any error along their short baseline by moving
/// the point along it (two looks from 2 cm apart at 20 cm: 6 degrees, a 10 px miss -> 5 cm),
/// and such a pair may still explain itself better than the others explain all views.
template <typename Scalar, typename Derived>
RobustTriangulationResult<Scalar> triangulateRobust(
    const std::vector<PinholeCamera<Scalar>>& cameras, const Eigen::MatrixBase<Derived>& pixels,
    Scalar inlier_px, const TriangulationOptions<Scalar>& options = {},
    Scalar min_pair_angle = Scalar(0)) {
  detail::require(std::isfinite(inlier_px) && inlier_px > Scalar(0), "inlier_px must be positive");
  detail::require(std::isfinite(min_pair_angle) && min_pair_angle >= Scalar(0) &&
                      min_pair_angle < Scalar(EIGEN_PI),
                  "min_pair_angle must be in [0, pi) radians");
  if (cameras.size() > kMaxRobustViews) {
    throw std::invalid_argument("triangulateRobust takes at most " +
                                std::to_string(kMaxRobustViews) + " views (it solves every pair)");
  }
  RobustTriangulationResult<Scalar> result;
  static_cast<TriangulationResult<Scalar>&>(result) = triangulate(cameras, pixels, options);
  const Eigen::Index n_views = static_cast<Eigen::Index>(cameras.size());
  const Eigen::Index n_points = pixels.rows() / n_views;
  result.inliers.setConstant(n_points, n_views, false);
  const auto extrinsics = detail::extrinsicsOf(cameras);

  // The view pairs are the same for every point: build their camera lists once.
  struct ViewPair {
    Eigen::Index a, b;
    std::vector<PinholeCamera<Scalar>> cameras;
    std::vector<Eigen::Matrix<Scalar, 3, 4>> extrinsics;
  };
  std::vector<ViewPair> pairs;
  for (Eigen::Index a = 0; a < n_views; ++a) {
    for (Eigen::Index b = a + 1; b < n_views; ++b) {
      pairs.push_back({a, b, {cameras[a], cameras[b]}, {extrinsics[a], extrinsics[b]}});
    }
  }
  std::vector<PinholeCamera<Scalar>> used_cameras;
  std::vector<Eigen::Matrix<Scalar, 3, 4>> used_extrinsics;
  std::vector<Eigen::Matrix<Scalar, 2, 1>> observed(n_views), pair_observed(2), used_observed;
  detail::PointScratch<Scalar> pair_scratch(2), used_scratch(cameras.size());
  std::vector<Scalar> errors(n_views);
  Vector3<Scalar> point, linear;
  const Scalar infinity = std::numeric_limits<Scalar>::infinity();
  auto reprojection = [&](const Vector3<Scalar>& candidate, Eigen::Index v) {
    if (!(cameras[v].toCamera(candidate).z() > Scalar(0))) return infinity;
    return (cameras[v].projectPoint(candidate) - observed[v]).norm();
  };
  for (Eigen::Index i = 0; i < n_points; ++i) {
    for (Eigen::Index v = 0; v < n_views; ++v) {
      observed[v] = pixels.row(v * n_points + i).transpose();
    }
    Scalar best_cost = infinity;
    for (const ViewPair& pair : pairs) {
      pair_observed[0] = observed[pair.a];
      pair_observed[1] = observed[pair.b];
      if (detail::solvePoint(pair.cameras, pair.extrinsics, pair_observed, options, pair_scratch,
                             &linear, &point) != TriangulationStatus::kOk) {
        continue;
      }
      if (min_pair_angle > Scalar(0)) {
        const Vector3<Scalar> ray_a = point - cameras[pair.a].center();
        const Vector3<Scalar> ray_b = point - cameras[pair.b].center();
        if (std::atan2(ray_a.cross(ray_b).norm(), ray_a.dot(ray_b)) < min_pair_angle) continue;
      }
      Scalar cost = 0;
      for (Eigen::Index v = 0; v < n_views; ++v) {
        errors[v] = reprojection(point, v);
        cost += std::min(errors[v], inlier_px) * std::min(errors[v], inlier_px);
      }
      // A pair whose own two views disagree proposes nothing, however well others fit.
      if (!(errors[pair.a] <= inlier_px && errors[pair.b] <= inlier_px)) continue;
      if (!(cost < best_cost)) continue;
      best_cost = cost;
      for (Eigen::Index v = 0; v < n_views; ++v) result.inliers(i, v) = errors[v] <= inlier_px;
    }
    const Eigen::Index agreeing = result.inliers.row(i).count();
    if (agreeing < 2) {
      result.inliers.row(i).setConstant(false);  // keep triangulate's all-view solution
      continue;
    }
    if (agreeing < n_views) {  // otherwise every view agrees: the all-view solution it is
      used_cameras.clear(), used_extrinsics.clear(), used_observed.clear();
      for (Eigen::Index v = 0; v < n_views; ++v) {
        if (!result.inliers(i, v)) continue;
        used_cameras.push_back(cameras[v]);
        used_extrinsics.push_back(extrinsics[v]);
        used_observed.push_back(observed[v]);
      }
      result.status[i] = detail::solvePoint(used_cameras, used_extrinsics, used_observed, options,
                                            used_scratch, &linear, &point);
      result.linear_points.row(i) = linear.transpose();
      result.points.row(i) = point.transpose();
      for (Eigen::Index v = 0; v < n_views; ++v) {
        result.reprojection_error(i, v) = (cameras[v].projectPoint(point) - observed[v]).norm();
      }
    }
    // The final point, not the pair's, decides: a view it leaves beyond inlier_px does not
    // count (ok() then needs two that still agree).
    for (Eigen::Index v = 0; v < n_views; ++v) {
      if (!(result.reprojection_error(i, v) <= inlier_px)) result.inliers(i, v) = false;
    }
    if (result.inliers.row(i).count() < 2) result.inliers.row(i).setConstant(false);
  }
  return result;
}

}  // namespace tabgrasp
