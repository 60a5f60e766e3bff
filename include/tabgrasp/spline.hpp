// Least-squares cubic B-spline through an ordered 3D point sequence: clamped knots, chord-length
// parameters in [0, 1], an optional second-difference smoothing penalty (P-spline).
#pragma once

#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "tabgrasp/types.hpp"

namespace tabgrasp {

template <typename Scalar>
struct SplineFitOptions {
  /// Number of control points; 0 picks max(4, min(N, ceil(N / 3))).
  int n_control = 0;
  /// Weight of the second-difference penalty on the control points; 0 is a plain fit.
  Scalar smoothing = Scalar(0);
};

template <typename Scalar>
struct CurveProjection {
  Scalar distance;
  Scalar parameter;
  Vector3<Scalar> closest;
};

template <typename Scalar>
class CubicSpline3 {
 public:
  static constexpr int kDegree = 3;

  CubicSpline3(std::vector<Scalar> knots, Points3<Scalar> control_points)
      : knots_(std::move(knots)), control_(std::move(control_points)) {
    detail::require(control_.rows() >= kDegree + 1,
                    "a cubic spline needs at least 4 control points");
    detail::require(static_cast<Eigen::Index>(knots_.size()) == control_.rows() + kDegree + 1,
                    "knot count must equal control points + 4");
    detail::require(std::is_sorted(knots_.begin(), knots_.end()), "knots must be non-decreasing");
    for (Scalar knot : knots_) detail::require(std::isfinite(knot), "knots must be finite");
    const std::size_t n = static_cast<std::size_t>(control_.rows());
    // Evaluation indexes control points from the knot span, which is only valid for clamped
    // knots (the first and last four equal) over a non-empty domain.
    detail::require(knots_[0] == knots_[kDegree] && knots_[n] == knots_[n + kDegree],
                    "knots must be clamped: the first four and the last four equal");
    detail::require(knots_[kDegree] < knots_[n], "knots span an empty parameter domain");
    detail::requireFinite(control_, "control points");
  }

  /// Fits the ordered `points` (N, 3); N >= 4 distinct consecutive points, each coordinate
  /// within detail::maxSquarableCoordinate() (3.35e153 m in double): beyond it a chord length
  /// can overflow to inf, which made the normalised parameters NaN and the knot span index
  /// of a point fall outside the normal equations (a heap write out of bounds).
  template <typename Derived>
  static CubicSpline3 fit(const Eigen::MatrixBase<Derived>& points,
                          const SplineFitOptions<Scalar>& options = {},
                          std::vector<Scalar>* parameters_out = nullptr) {
    detail::require(points.cols() == 3, "points must have 3 columns");
    detail::requireSquarable(points, "points");
    const Eigen::Index n = points.rows();
    detail::require(n >= kDegree + 1, "a cubic spline fit needs at least 4 points");
    detail::require(options.smoothing >= Scalar(0) && std::isfinite(options.smoothing),
                    "smoothing must be finite and non-negative");
    const int n_control =
        options.n_control > 0
            ? options.n_control
            : static_cast<int>(std::max<Eigen::Index>(4, std::min<Eigen::Index>(n, (n + 2) / 3)));
    detail::require(n_control >= kDegree + 1, "n_control must be at least 4");
    detail::require(n_control <= n, "n_control must not exceed the number of points");

    const std::vector<Scalar> parameters = chordLengthParameters(points);
    std::vector<Scalar> knots = averagedKnots(parameters, n_control);
    // Normal equations of the least-squares problem; the basis is banded so they stay small.
    RowMatrix<Scalar> normal = RowMatrix<Scalar>::Zero(n_control, n_control);
    Points3<Scalar> rhs = Points3<Scalar>::Zero(n_control, 3);
    for (Eigen::Index i = 0; i < n; ++i) {
      std::array<Scalar, 4> basis;
      const int span = findSpan(knots, n_control, parameters[i]);
      basisFunctions(knots, span, parameters[i], &basis, nullptr);
      for (int a = 0; a < 4; ++a) {
        rhs.row(span - 3 + a) += basis[a] * points.row(i);
        for (int b = 0; b < 4; ++b) normal(span - 3 + a, span - 3 + b) += basis[a] * basis[b];
      }
    }
    if (options.smoothing > Scalar(0)) addSecondDifferencePenalty(options.smoothing, &normal);
    Eigen::LDLT<RowMatrix<Scalar>> solver(normal);
    // LDLT succeeds on semidefinite systems by zeroing pivots, so test the pivots themselves.
    const auto pivots = solver.vectorD().cwiseAbs();
    detail::require(
        solver.info() == Eigen::Success && pivots.minCoeff() > Scalar(1e-12) * pivots.maxCoeff(),
        "spline fit is singular: too few distinct points for n_control");
    Points3<Scalar> control = solver.solve(rhs);
    detail::require(control.allFinite(), "spline fit is singular: points are degenerate");
    if (parameters_out) *parameters_out = parameters;
    return CubicSpline3(std::move(knots), std::move(control));
  }

  const std::vector<Scalar>& knots() const { return knots_; }
  const Points3<Scalar>& controlPoints() const { return control_; }
  int nControl() const { return static_cast<int>(control_.rows()); }

  Vector3<Scalar> evaluate(Scalar t) const { return pointAndTangent(t).first; }
  Vector3<Scalar> tangent(Scalar t) const { return pointAndTangent(t).second; }

  /// Position and derivative dC/dt at parameter t (clamped to [0, 1]).
  std::pair<Vector3<Scalar>, Vector3<Scalar>> pointAndTangent(Scalar t) const {
    detail::require(std::isfinite(t), "spline parameter must be finite");
    t = std::clamp(t, knots_.front(), knots_.back());
    const int span = findSpan(knots_, nControl(), t);
    std::array<Scalar, 4> basis, derivative;
    basisFunctions(knots_, span, t, &basis, &derivative);
    Vector3<Scalar> point = Vector3<Scalar>::Zero(), velocity = Vector3<Scalar>::Zero();
    for (int a = 0; a < 4; ++a) {
      point += basis[a] * control_.row(span - 3 + a).transpose();
      velocity += derivative[a] * control_.row(span - 3 + a).transpose();
    }
    return {point, velocity};
  }

  /// `count` points evenly spaced in the parameter, ends included; (count, 3).
  Points3<Scalar> sample(int count) const {
    detail::require(count >= 2, "sample count must be at least 2");
    Points3<Scalar> points(count, 3);
    for (int i = 0; i < count; ++i) {
      points.row(i) = evaluate(static_cast<Scalar>(i) / static_cast<Scalar>(count - 1)).transpose();
    }
    return points;
  }

  /// Closest point of the curve to `query`: a dense sample (samplesForProjection(): 20 per
  /// control point, at most 4000, evenly spaced in t, both ends included) brackets the
  /// minimum, then a golden-section search refines it, so far-apart local minima cannot trap
  /// it. The answer is never farther than the nearest of those samples.
  ///
  /// The query and the control points must lie within detail::maxSquarableCoordinate()
  /// (3.35e153 m in double) on every axis, else std::invalid_argument: the search compares
  /// squared distances, which overflow to inf beyond it (every sample would then tie).
  CurveProjection<Scalar> project(const Vector3<Scalar>& query) const {
    detail::requireSquarable(query, "query");
    detail::requireSquarable(control_, "control points (for project)");
    const int count = samplesForProjection();
    int best = 0;
    Scalar best_squared = std::numeric_limits<Scalar>::infinity();
    for (int i = 0; i < count; ++i) {
      const Scalar squared = (evaluate(parameterOfSample(i, count)) - query).squaredNorm();
      if (squared < best_squared) best_squared = squared, best = i;
    }
    Scalar low = parameterOfSample(std::max(best - 1, 0), count);
    Scalar high = parameterOfSample(std::min(best + 1, count - 1), count);
    const Scalar ratio = Scalar(0.5) * (std::sqrt(Scalar(5)) - Scalar(1));
    for (int iteration = 0; iteration < 60 && high - low > Scalar(1e-12); ++iteration) {
      const Scalar a = high - ratio * (high - low), b = low + ratio * (high - low);
      if ((evaluate(a) - query).squaredNorm() < (evaluate(b) - query).squaredNorm()) {
        high = b;
      } else {
        low = a;
      }
    }
    // The bracket's midpoint never reaches its edge, so a minimum at an end of the curve
    // (t = 0 or 1) would come back up to 1e-12 in t inside it, which a steep end turns
    // into micrometres: keep the best sample when the refined point is no nearer.
    Scalar t = Scalar(0.5) * (low + high);
    Vector3<Scalar> closest = evaluate(t);
    if (!((closest - query).squaredNorm() < best_squared)) {
      t = parameterOfSample(best, count);
      closest = evaluate(t);
    }
    return {(closest - query).norm(), t, closest};
  }

  /// How many evenly spaced samples project() starts from.
  int samplesForProjection() const { return std::min(20 * nControl(), 4000); }

  /// Arc length by Gauss-Legendre quadrature per knot span.
  Scalar length() const {
    static constexpr std::array<double, 4> nodes{-0.8611363115940526, -0.3399810435848563,
                                                 0.3399810435848563, 0.8611363115940526};
    static constexpr std::array<double, 4> weights{0.3478548451374538, 0.6521451548625461,
                                                   0.6521451548625461, 0.3478548451374538};
    Scalar total = 0;
    for (std::size_t k = 0; k + 1 < knots_.size(); ++k) {
      const Scalar a = knots_[k], b = knots_[k + 1];
      if (b <= a) continue;
      for (int q = 0; q < 4; ++q) {
        const Scalar t = Scalar(0.5) * (a + b) + Scalar(0.5) * (b - a) * Scalar(nodes[q]);
        total += Scalar(0.5) * (b - a) * Scalar(weights[q]) * tangent(t).norm();
      }
    }
    return total;
  }

  /// Cumulative chord length of `points` (N, 3), normalised to [0, 1].
  template <typename Derived>
  static std::vector<Scalar> chordLengthParameters(const Eigen::MatrixBase<Derived>& points) {
    std::vector<Scalar> parameters(points.rows(), Scalar(0));
    for (Eigen::Index i = 1; i < points.rows(); ++i) {
      parameters[i] = parameters[i - 1] + (points.row(i) - points.row(i - 1)).norm();
    }
    const Scalar total = parameters.back();
    detail::require(total > Scalar(0), "points are all identical");
    for (Scalar& parameter : parameters) parameter /= total;
    // Checked after the normalisation: two neighbouring cumulative lengths that differ can
    // still round to one quotient (one ulp apart, divided by a total that is no power of
    // two), and the fit needs every parameter above its predecessor.
    for (Eigen::Index i = 1; i < points.rows(); ++i) {
      if (!(parameters[i] > parameters[i - 1])) {  // message built only on failure
        throw std::invalid_argument("consecutive points must be distinct (point " +
                                    std::to_string(i) +
                                    " repeats its predecessor, or its step is too small to "
                                    "resolve against the curve's length)");
      }
    }
    return parameters;
  }

 private:
  static Scalar parameterOfSample(int i, int count) {
    return static_cast<Scalar>(i) / static_cast<Scalar>(count - 1);
  }

  /// Interior knots at averages of the parameters (Piegl & Tiller, eq. 9.69), which keeps every
  /// basis function supported by data (Schoenberg-Whitney), so the fit is well posed.
  static std::vector<Scalar> averagedKnots(const std::vector<Scalar>& parameters, int n_control) {
    const int m = static_cast<int>(parameters.size());
    std::vector<Scalar> knots(n_control + kDegree + 1, Scalar(0));
    std::fill(knots.end() - (kDegree + 1), knots.end(), Scalar(1));
    const Scalar d = static_cast<Scalar>(m) / static_cast<Scalar>(n_control - kDegree);
    for (int j = 1; j < n_control - kDegree; ++j) {
      const Scalar position = j * d;
      const int i = static_cast<int>(std::floor(position));
      const Scalar alpha = position - i;
      knots[j + kDegree] = (Scalar(1) - alpha) * parameters[std::max(i - 1, 0)] +
                           alpha * parameters[std::min(i, m - 1)];
    }
    return knots;
  }

  static void addSecondDifferencePenalty(Scalar weight, RowMatrix<Scalar>* normal) {
    const int n = static_cast<int>(normal->rows());
    for (int i = 0; i + 2 < n; ++i) {
      const std::array<Scalar, 3> d{1, -2, 1};
      for (int a = 0; a < 3; ++a) {
        for (int b = 0; b < 3; ++b) (*normal)(i + a, i + b) += weight * d[a] * d[b];
      }
    }
  }

  /// Index of the knot span [u_k, u_{k+1}) holding t, with t = 1 in the last non-empty span.
  static int findSpan(const std::vector<Scalar>& knots, int n_control, Scalar t) {
    if (t >= knots[n_control]) return n_control - 1;
    const auto upper = std::upper_bound(knots.begin() + kDegree, knots.begin() + n_control + 1, t);
    return static_cast<int>(upper - knots.begin()) - 1;
  }

  /// The four non-zero cubic basis values at t (and optionally their derivatives), by the
  /// Cox-de Boor triangle (Piegl & Tiller, A2.2 and A2.3).
  static void basisFunctions(const std::vector<Scalar>& knots, int span, Scalar t,
                             std::array<Scalar, 4>* values, std::array<Scalar, 4>* derivatives) {
    std::array<Scalar, 4> left{}, right{};
    std::array<std::array<Scalar, 4>, 4> table{};  // table[j][r]: degree-j basis r
    table[0][0] = 1;
    for (int j = 1; j <= kDegree; ++j) {
      left[j] = t - knots[span + 1 - j];
      right[j] = knots[span + j] - t;
      Scalar saved = 0;
      for (int r = 0; r < j; ++r) {
        const Scalar denominator = right[r + 1] + left[j - r];
        const Scalar term = denominator > Scalar(0) ? table[j - 1][r] / denominator : Scalar(0);
        table[j][r] = saved + right[r + 1] * term;
        saved = left[j - r] * term;
      }
      table[j][j] = saved;
    }
    *values = table[kDegree];
    if (!derivatives) return;
    for (int r = 0; r <= kDegree; ++r) {
      const int i = span - kDegree + r;  // global index of this basis function
      Scalar derivative = 0;
      if (r >= 1) {
        const Scalar width = knots[i + kDegree] - knots[i];
        if (width > Scalar(0)) derivative += kDegree * table[kDegree - 1][r - 1] / width;
      }
      if (r <= kDegree - 1) {
        const Scalar width = knots[i + kDegree + 1] - knots[i + 1];
        if (width > Scalar(0)) derivative -= kDegree * table[kDegree - 1][r] / width;
      }
      (*derivatives)[r] = derivative;
    }
  }

  std::vector<Scalar> knots_;
  Points3<Scalar> control_;
};

}  // namespace tabgrasp
