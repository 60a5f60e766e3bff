// Shared Eigen aliases and input checks used by every tabgrasp kernel.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>

namespace tabgrasp {

// Row-major so that an (N, 3) C-contiguous numpy array maps onto it without a copy.
template <typename Scalar>
using Points3 = Eigen::Matrix<Scalar, Eigen::Dynamic, 3, Eigen::RowMajor>;
template <typename Scalar>
using Points2 = Eigen::Matrix<Scalar, Eigen::Dynamic, 2, Eigen::RowMajor>;
template <typename Scalar>
using RowMatrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <typename Scalar>
using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
template <typename Scalar>
using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
template <typename Scalar>
using Matrix4 = Eigen::Matrix<Scalar, 4, 4>;

namespace detail {

template <typename Derived>
void requireFinite(const Eigen::DenseBase<Derived>& values, const std::string& what) {
  if (!values.allFinite()) {
    throw std::invalid_argument(what + " contains NaN or infinite values");
  }
}

template <typename Derived>
void requireNonEmpty(const Eigen::DenseBase<Derived>& values, const std::string& what) {
  if (values.rows() == 0) {
    throw std::invalid_argument(what + " is empty");
  }
}

inline void require(bool condition, const std::string& message) {
  if (!condition) throw std::invalid_argument(message);
}

/// The largest coordinate magnitude for which every squared distance between two points (or
/// a point and a convex combination of points) is finite: with |x| <= b on each axis a
/// squared distance is at most 3 (2 b)^2 = 0.75 max for b = sqrt(max) / 4 (3.35e153 m in
/// double). Kernels that compare squared distances refuse coordinates beyond it.
template <typename Scalar>
Scalar maxSquarableCoordinate() {
  return std::sqrt(std::numeric_limits<Scalar>::max()) / Scalar(4);
}

/// Refuses NaN / inf and coordinates beyond maxSquarableCoordinate(), saying why.
template <typename Derived>
void requireSquarable(const Eigen::MatrixBase<Derived>& values, const std::string& what) {
  using Scalar = typename Derived::Scalar;
  requireFinite(values, what);
  if (values.size() > 0 && !(values.cwiseAbs().maxCoeff() <= maxSquarableCoordinate<Scalar>())) {
    char bound[32];
    std::snprintf(bound, sizeof bound, "%.3g",
                  static_cast<double>(maxSquarableCoordinate<Scalar>()));
    throw std::invalid_argument(what + " has a coordinate beyond " + bound +
                                " m in magnitude, where squared distances overflow");
  }
}

}  // namespace detail
}  // namespace tabgrasp
