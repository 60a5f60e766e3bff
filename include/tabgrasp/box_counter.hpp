// Counts points inside axis-aligned boxes in O(1) per query, via a summed-volume table over a
// fixed voxel grid. The planner asks such box questions thousands of times per plan (did a
// cable point cross the gripper's face during this move?), so a per-query scan or even a tree
// descent would dominate its run time.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "tabgrasp/types.hpp"

namespace tabgrasp {

template <typename Scalar>
class BoxCounter {
 public:
  using Vec3 = Vector3<Scalar>;

  /// Voxel grid of `cell`-sized cubes covering [lower, upper]; points outside are ignored.
  BoxCounter(const Vec3& lower, const Vec3& upper, Scalar cell) : lower_(lower), cell_(cell) {
    detail::requireFinite(lower, "box counter lower corner");
    detail::requireFinite(upper, "box counter upper corner");
    detail::require(cell > Scalar(0) && std::isfinite(cell), "box counter cell must be positive");
    detail::require((upper.array() > lower.array()).all(), "box counter bounds are empty");
    for (int axis = 0; axis < 3; ++axis) {
      const Scalar cells = std::ceil((upper(axis) - lower(axis)) / cell);
      detail::require(cells < Scalar(4096), "box counter grid is too fine for its bounds");
      size_[axis] = std::max(1, static_cast<int>(cells));
    }
    const double cells = double(size_[0] + 1) * (size_[1] + 1) * (size_[2] + 1);
    detail::require(cells <= 64e6,
                    "box counter grid needs over 64 million cells: use a coarser cell");
    // One extra zero plane per axis so that prefix lookups need no bounds tests.
    table_.assign(static_cast<std::size_t>(size_[0] + 1) * (size_[1] + 1) * (size_[2] + 1), 0);
  }

  /// Adds points (N, 3); call build() once after the last insertion.
  template <typename Derived>
  void insert(const Eigen::MatrixBase<Derived>& points) {
    detail::require(points.cols() == 3, "points must have 3 columns");
    inserted_ += points.rows();
    detail::require(inserted_ < INT32_MAX, "too many points for a box counter");
    for (Eigen::Index i = 0; i < points.rows(); ++i) {
      int cell[3];
      bool inside = true;
      for (int axis = 0; axis < 3; ++axis) {
        // Test the range before the cast: a far point's cell overflows an int (undefined).
        const Scalar at = std::floor((points(i, axis) - lower_(axis)) / cell_);
        inside = inside && at >= Scalar(0) && at < Scalar(size_[axis]);
        cell[axis] = inside ? static_cast<int>(at) : 0;
      }
      if (inside) ++table_[index(cell[0] + 1, cell[1] + 1, cell[2] + 1)];
    }
  }

  /// Turns the counts into a summed-volume table: three separable prefix sums whose inner
  /// loops run over contiguous memory.
  void build() {
    const std::size_t nz = size_[2] + 1, nyz = (size_[1] + 1) * nz;
    for (std::size_t row = 0; row < table_.size(); row += nz) {
      for (std::size_t z = 1; z < nz; ++z) table_[row + z] += table_[row + z - 1];
    }
    for (std::size_t plane = 0; plane < table_.size(); plane += nyz) {
      for (std::size_t i = plane + nz; i < plane + nyz; ++i) table_[i] += table_[i - nz];
    }
    for (std::size_t i = nyz; i < table_.size(); ++i) table_[i] += table_[i - nyz];
  }

  /// Points in the voxels that the closed box [lower, upper] touches (resolution: one cell).
  std::int64_t count(const Vec3& lower, const Vec3& upper) const {
    int from[3], to[3];
    for (int axis = 0; axis < 3; ++axis) {
      from[axis] = clampCell(std::floor((lower(axis) - lower_(axis)) / cell_), axis);
      to[axis] = clampCell(std::floor((upper(axis) - lower_(axis)) / cell_), axis);
      if (upper(axis) < lower(axis) || upper(axis) < lower_(axis) ||
          lower(axis) >= lower_(axis) + cell_ * size_[axis]) {
        return 0;
      }
    }
    const int x0 = from[0], y0 = from[1], z0 = from[2];
    const int x1 = to[0] + 1, y1 = to[1] + 1, z1 = to[2] + 1;
    return at(x1, y1, z1) - at(x0, y1, z1) - at(x1, y0, z1) - at(x1, y1, z0) + at(x0, y0, z1) +
           at(x0, y1, z0) + at(x1, y0, z0) - at(x0, y0, z0);
  }

  bool any(const Vec3& lower, const Vec3& upper) const { return count(lower, upper) > 0; }

 private:
  std::size_t index(int x, int y, int z) const {
    return (static_cast<std::size_t>(x) * (size_[1] + 1) + y) * (size_[2] + 1) + z;
  }
  std::int64_t at(int x, int y, int z) const { return table_[index(x, y, z)]; }
  int clampCell(Scalar cell, int axis) const {
    return static_cast<int>(std::clamp<Scalar>(cell, Scalar(0), Scalar(size_[axis] - 1)));
  }

  Vec3 lower_;
  Scalar cell_;
  int size_[3];
  std::int64_t inserted_ = 0;
  std::vector<std::int32_t> table_;  // int32: a plan sees far fewer than 2^31 points
};

}  // namespace tabgrasp
