#include <gtest/gtest.h>

#include <algorithm>
#include <set>

#include "tabgrasp/kdtree.hpp"
#include "test_helpers.hpp"

using namespace tabgrasp;

TEST(KDTree, RadiusSearchMatchesBruteForce) {
  const Points3<double> points = fixtures::randomPoints(2000, 0.1, 1);
  const KDTree<double> tree(points);
  const Points3<double> queries = fixtures::randomPoints(50, 0.1, 2);
  const auto lists = tree.radiusBatch(queries, 0.02);
  for (int q = 0; q < queries.rows(); ++q) {
    std::set<std::int64_t> expected, found(lists.indices.begin() + lists.offsets[q],
                                           lists.indices.begin() + lists.offsets[q + 1]);
    for (int i = 0; i < points.rows(); ++i) {
      if ((points.row(i) - queries.row(q)).norm() <= 0.02) expected.insert(i);
    }
    EXPECT_EQ(found, expected);
    EXPECT_TRUE(std::is_sorted(lists.squared_distances.begin() + lists.offsets[q],
                               lists.squared_distances.begin() + lists.offsets[q + 1]));
  }
}

TEST(KDTree, KnnMatchesBruteForce) {
  const Points3<double> points = fixtures::randomPoints(500, 0.1, 3);
  const KDTree<double> tree(points);
  const Points3<double> queries = fixtures::randomPoints(20, 0.1, 4);
  RowMatrix<std::int64_t> indices;
  RowMatrix<double> squared;
  tree.knn(queries, 5, &indices, &squared);
  for (int q = 0; q < queries.rows(); ++q) {
    std::vector<std::pair<double, int>> all;
    for (int i = 0; i < points.rows(); ++i)
      all.emplace_back((points.row(i) - queries.row(q)).squaredNorm(), i);
    std::sort(all.begin(), all.end());
    for (int j = 0; j < 5; ++j) {
      EXPECT_EQ(indices(q, j), all[j].second);
      EXPECT_DOUBLE_EQ(squared(q, j), all[j].first);
    }
  }
}

TEST(KDTree, RejectsEmptyAndNonFinitePoints) {
  Points3<double> empty(0, 3);
  EXPECT_THROW(KDTree<double>{empty}, std::invalid_argument);
  Points3<double> bad = Points3<double>::Zero(3, 3);
  bad(1, 1) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(KDTree<double>{bad}, std::invalid_argument);
  const Points3<double> points = fixtures::randomPoints(5, 1.0, 5);
  const KDTree<double> tree(points);
  RowMatrix<std::int64_t> indices;
  RowMatrix<double> squared;
  EXPECT_THROW(tree.knn(points, 6, &indices, &squared), std::invalid_argument);
}
