// Fuzzes KDTree (kdtree.hpp): build over points with duplicates and extreme values, then radius,
// radiusBatch, knn and anyWithin queries. Invariants: each answer equals brute force over the
// same squared distances (radius: exactly the set with d^2 <= r^2, nearest first; knn: the k
// smallest d^2; anyWithin: whether that set is empty); the exact comparison holds because the
// tree refuses coordinates beyond maxCoordinate(), where d^2 could overflow, and a negative
// radius.
#include <algorithm>

#include "fuzz_common.hpp"
#include "tabgrasp/kdtree.hpp"

using tabgrasp::Points3;
using tabgrasp::Vector3;
namespace fz = tabgrasp::fuzz;

namespace {

// nanoflann's L2_Simple_Adaptor sums the squared differences in x, y, z order: so does this.
double squaredDistance(const Points3<double>& points, Eigen::Index i, const Vector3<double>& q) {
  double sum = 0;
  for (int a = 0; a < 3; ++a) sum += (points(i, a) - q(a)) * (points(i, a) - q(a));
  return sum;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* bytes, std::size_t size) {
  FuzzedDataProvider data(bytes, size);
  const double scale = fz::pickPositive(data, 1.0);
  const Points3<double> points = fz::pickPoints(data, 300, std::isfinite(scale) ? scale : 1.0);
  const int leaf_size = data.ConsumeIntegralInRange<int>(-1, 40);
  std::unique_ptr<tabgrasp::KDTree<double>> tree;
  if (!fz::acceptsInput(
          [&] { tree = std::make_unique<tabgrasp::KDTree<double>>(points, leaf_size); })) {
    return 0;
  }
  const Eigen::Index n = points.rows();
  FUZZ_CHECK(tree->size() == n, "size");
  // Beyond maxCoordinate squared distances overflow: the tree must have refused such points.
  const double bound = tabgrasp::KDTree<double>::maxCoordinate();
  FUZZ_CHECK(fz::largestMagnitude(points) <= bound, "accepted a point beyond %g", bound);
  const int n_queries = data.ConsumeIntegralInRange<int>(1, 8);
  for (int q = 0; q < n_queries; ++q) {
    const Vector3<double> query =
        data.ConsumeBool() && n > 0
            ? Vector3<double>(points.row(data.ConsumeIntegralInRange<Eigen::Index>(0, n - 1)))
            : fz::pickVector(data, std::isfinite(scale) ? scale : 1.0);
    const double radius = data.ConsumeBool() ? fz::pickScalar(data, 2 * scale)
                                             : fz::pickPositive(data, std::abs(scale));
    const std::uint8_t which = data.ConsumeIntegralInRange<std::uint8_t>(0, 2);
    if (which == 0) {  // radius and radiusBatch
      std::vector<std::uint32_t> indices;
      std::vector<double> squared;
      if (!fz::acceptsInput([&] { tree->radius(query, radius, &indices, &squared); })) continue;
      FUZZ_CHECK(query.cwiseAbs().maxCoeff() <= bound, "radius: accepted a query beyond %g", bound);
      std::vector<std::uint32_t> expected;
      for (Eigen::Index i = 0; i < n; ++i) {
        if (squaredDistance(points, i, query) <= radius * radius) expected.push_back(i);
      }
      FUZZ_CHECK(indices.size() == squared.size(), "radius: sizes");
      for (std::size_t j = 0; j < indices.size(); ++j) {
        FUZZ_CHECK(squared[j] == squaredDistance(points, indices[j], query),
                   "radius: reported d^2 %g of point %u, brute force %g", squared[j], indices[j],
                   squaredDistance(points, indices[j], query));
        FUZZ_CHECK(j == 0 || squared[j - 1] <= squared[j], "radius: not nearest first");
      }
      std::vector<std::uint32_t> sorted = indices;
      std::sort(sorted.begin(), sorted.end());
      FUZZ_CHECK(sorted == expected, "radius %g: %zu points, brute force %zu", radius,
                 sorted.size(), expected.size());
      Points3<double> one(1, 3);
      one.row(0) = query.transpose();
      const tabgrasp::NeighborLists<double> lists = tree->radiusBatch(one, radius);
      FUZZ_CHECK(lists.offsets.size() == 2 && lists.offsets[1] == std::int64_t(indices.size()),
                 "radiusBatch: offsets");
      FUZZ_CHECK(std::equal(indices.begin(), indices.end(), lists.indices.begin()),
                 "radiusBatch differs from radius");
    } else if (which == 1) {  // knn
      const int k = data.ConsumeIntegralInRange<int>(-1, static_cast<int>(n) + 1);
      Points3<double> one(1, 3);
      one.row(0) = query.transpose();
      tabgrasp::RowMatrix<std::int64_t> indices;
      tabgrasp::RowMatrix<double> squared;
      if (!fz::acceptsInput([&] { tree->knn(one, k, &indices, &squared); })) continue;
      FUZZ_CHECK(query.cwiseAbs().maxCoeff() <= bound, "knn: accepted a query beyond %g", bound);
      std::vector<double> all(n);
      for (Eigen::Index i = 0; i < n; ++i) all[i] = squaredDistance(points, i, query);
      std::sort(all.begin(), all.end());
      for (int j = 0; j < k; ++j) {
        FUZZ_CHECK(indices(0, j) >= 0 && indices(0, j) < n, "knn: index out of range");
        FUZZ_CHECK(squared(0, j) == squaredDistance(points, indices(0, j), query),
                   "knn: reported d^2 is not the point's");
        FUZZ_CHECK(squared(0, j) == all[j], "knn: neighbour %d has d^2 %g, brute force %g", j,
                   squared(0, j), all[j]);
      }
    } else {  // anyWithin
      bool any = false;
      if (!fz::acceptsInput([&] { any = tree->anyWithin(query, radius); })) continue;
      FUZZ_CHECK(radius >= 0 && query.cwiseAbs().maxCoeff() <= bound,
                 "anyWithin: accepted radius %g or a query beyond %g", radius, bound);
      bool expected = false;
      for (Eigen::Index i = 0; i < n && !expected; ++i) {
        expected = squaredDistance(points, i, query) <= radius * radius;
      }
      FUZZ_CHECK(any == expected, "anyWithin(r = %g): %d, brute force %d", radius, int(any),
                 int(expected));
    }
  }
  return 0;
}
