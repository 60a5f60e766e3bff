// k-d tree over an (N, 3) row-major point matrix, built with nanoflann without copying the
// points. Compiles against nanoflann 1.4.x (Debian 12) and 1.5+.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <nanoflann.hpp>
#include <vector>

#include "tabgrasp/types.hpp"

namespace tabgrasp {

namespace nanoflann_compat {
// nanoflann 1.5 renamed SearchParams to SearchParameters and the radius-search result pair
// to ResultItem; both keep the .first (index) / .second (squared distance) members.
#if defined(NANOFLANN_VERSION) && NANOFLANN_VERSION >= 0x150
using SearchParameters = nanoflann::SearchParameters;
template <typename Index, typename Distance>
using RadiusMatch = nanoflann::ResultItem<Index, Distance>;
#else
using SearchParameters = nanoflann::SearchParams;
template <typename Index, typename Distance>
using RadiusMatch = std::pair<Index, Distance>;
#endif

inline SearchParameters sortedSearch() {
  SearchParameters parameters;
  parameters.sorted = true;
  return parameters;
}
}  // namespace nanoflann_compat

/// Neighbours of a batch of queries in compressed-row form: the neighbours of query q are
/// indices[offsets[q] .. offsets[q + 1]), nearest first.
template <typename Scalar>
struct NeighborLists {
  std::vector<std::int64_t> offsets;
  std::vector<std::int64_t> indices;
  std::vector<Scalar> squared_distances;
};

template <typename Scalar>
class KDTree {
 public:
  using Index = std::uint32_t;
  using ConstPointsRef = Eigen::Ref<const Points3<Scalar>>;
  using PointsView = Eigen::Map<const Points3<Scalar>>;

  /// The tree keeps a view of `points`: they must outlive the tree and stay unchanged.
  explicit KDTree(const Points3<Scalar>& points, int leaf_size = 10)
      : KDTree(points.data(), points.rows(), leaf_size) {}
  /// A temporary would leave the tree viewing freed memory.
  explicit KDTree(Points3<Scalar>&& points, int leaf_size = 10) = delete;

  /// View of `rows` contiguous xyz triples at `data` (e.g. a numpy buffer), not copied.
  KDTree(const Scalar* data, Eigen::Index rows, int leaf_size = 10)
      : points_(checked(data, rows, leaf_size), rows, 3),
        adaptor_{&points_},
        index_(3, adaptor_, nanoflann::KDTreeSingleIndexAdaptorParams(leaf_size)) {}

  KDTree(const KDTree&) = delete;
  KDTree& operator=(const KDTree&) = delete;

  /// The largest coordinate magnitude of a point or query; larger ones are refused
  /// (std::invalid_argument). Every answer compares squared distances, and beyond this bound
  /// (detail::maxSquarableCoordinate, 3.35e153 m in double) one can overflow to inf, which
  /// nanoflann never admits (its initial worst distance is max()): knn would then report
  /// slots it never filled. A radius whose square overflows holds every point.
  static Scalar maxCoordinate() { return detail::maxSquarableCoordinate<Scalar>(); }

  Eigen::Index size() const { return points_.rows(); }
  const PointsView& points() const { return points_; }

  /// Indices and squared distances of the points within `radius` of `query`, nearest first.
  void radius(const Vector3<Scalar>& query, Scalar radius, std::vector<Index>* indices,
              std::vector<Scalar>* squared_distances) const {
    detail::require(radius >= Scalar(0) && std::isfinite(radius),
                    "radius must be finite and non-negative");
    detail::requireSquarable(query, "query");
    std::vector<nanoflann_compat::RadiusMatch<Index, Scalar>> matches;
    // nanoflann keeps d^2 < r^2 strictly; the next float up makes it d^2 <= r^2, as SciPy does.
    const Scalar inclusive =
        std::nextafter(radius * radius, std::numeric_limits<Scalar>::infinity());
    index_.radiusSearch(query.data(), inclusive, matches, nanoflann_compat::sortedSearch());
    indices->resize(matches.size());
    squared_distances->resize(matches.size());
    for (std::size_t j = 0; j < matches.size(); ++j) {
      (*indices)[j] = matches[j].first;
      (*squared_distances)[j] = matches[j].second;
    }
  }

  /// Whether any point lies within `radius` of `query` (distance <= radius, as in radius()),
  /// without collecting them. A negative or non-finite radius is refused like radius() does.
  bool anyWithin(const Vector3<Scalar>& query, Scalar radius) const {
    detail::require(radius >= Scalar(0) && std::isfinite(radius),
                    "radius must be finite and non-negative");
    detail::requireSquarable(query, "query");
    Index index;
    Scalar squared;
    nanoflann::KNNResultSet<Scalar, Index> nearest(1);
    nearest.init(&index, &squared);
    index_.findNeighbors(nearest, query.data(), nanoflann_compat::SearchParameters());
    return squared <= radius * radius;
  }

  NeighborLists<Scalar> radiusBatch(const ConstPointsRef& queries, Scalar radius) const {
    detail::requireSquarable(queries, "queries");
    NeighborLists<Scalar> lists;
    lists.offsets.reserve(queries.rows() + 1);
    lists.offsets.push_back(0);
    std::vector<Index> indices;
    std::vector<Scalar> squared;
    for (Eigen::Index q = 0; q < queries.rows(); ++q) {
      this->radius(queries.row(q).transpose(), radius, &indices, &squared);
      lists.indices.insert(lists.indices.end(), indices.begin(), indices.end());
      lists.squared_distances.insert(lists.squared_distances.end(), squared.begin(), squared.end());
      lists.offsets.push_back(static_cast<std::int64_t>(lists.indices.size()));
    }
    return lists;
  }

  /// The k nearest points of each query: (Q, k) indices and squared distances, nearest first.
  void knn(const ConstPointsRef& queries, int k, RowMatrix<std::int64_t>* indices,
           RowMatrix<Scalar>* squared_distances) const {
    detail::require(k >= 1, "k must be at least 1");
    detail::require(k <= size(), "k must not exceed the number of points in the tree");
    detail::requireSquarable(queries, "queries");
    indices->resize(queries.rows(), k);
    squared_distances->resize(queries.rows(), k);
    std::vector<Index> row_indices(k);
    std::vector<Scalar> row_squared(k);
    for (Eigen::Index q = 0; q < queries.rows(); ++q) {
      nanoflann::KNNResultSet<Scalar, Index> nearest(static_cast<std::size_t>(k));
      nearest.init(row_indices.data(), row_squared.data());
      const Vector3<Scalar> query = queries.row(q).transpose();
      index_.findNeighbors(nearest, query.data(), nanoflann_compat::SearchParameters());
      for (int j = 0; j < k; ++j) {
        (*indices)(q, j) = row_indices[j];
        (*squared_distances)(q, j) = row_squared[j];
      }
    }
  }

 private:
  struct Adaptor {
    const PointsView* points;
    std::size_t kdtree_get_point_count() const { return static_cast<std::size_t>(points->rows()); }
    Scalar kdtree_get_pt(std::size_t i, std::size_t dim) const {
      return (*points)(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(dim));
    }
    template <class BoundingBox>
    bool kdtree_get_bbox(BoundingBox&) const {
      return false;
    }
  };
  using Index3 = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<Scalar, Adaptor>,
                                                     Adaptor, 3, Index>;

  static const Scalar* checked(const Scalar* data, Eigen::Index rows, int leaf_size) {
    detail::require(leaf_size >= 1, "leaf_size must be at least 1");
    detail::require(data != nullptr && rows > 0, "points is empty");
    detail::require(rows < static_cast<Eigen::Index>(UINT32_MAX),
                    "too many points for a 32-bit index");
    detail::requireSquarable(PointsView(data, rows, 3), "points");
    return data;
  }

  PointsView points_;
  Adaptor adaptor_;
  Index3 index_;
};

}  // namespace tabgrasp
