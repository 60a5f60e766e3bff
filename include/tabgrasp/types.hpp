// Shared Eigen aliases and input checks used by every tabgrasp kernel.
#pragma once

#include <Eigen/Core>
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

}  // namespace detail
}  // namespace tabgrasp
