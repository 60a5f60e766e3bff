import numpy as np
import pytest
from scipy.spatial import cKDTree

import tabgrasp


def cable_like_cloud(rng, n=5000):
    """Points scattered 1 mm around a few random sine-shaped curves."""
    t = rng.uniform(0.0, 1.0, size=n)
    which = rng.integers(0, 6, size=n)
    centre = np.stack([0.3 * t - 0.15, 0.02 * np.sin(6 * t + which), 0.01 * which], axis=1)
    return centre + rng.normal(0.0, 0.001, size=(n, 3))


def test_radius_matches_scipy(rng):
    points = cable_like_cloud(rng)
    queries = points[rng.choice(len(points), 200, replace=False)] + 0.002
    ours = tabgrasp.KDTree(points).radius(queries, 0.015, return_distance=True)
    reference = cKDTree(points).query_ball_point(queries, 0.015)
    for indices, distances, expected, query in zip(*ours, reference, queries):
        assert set(indices.tolist()) == set(expected)
        assert np.all(np.diff(distances) >= 0)
        np.testing.assert_allclose(distances, np.linalg.norm(points[indices] - query, axis=1))


def test_knn_matches_scipy(rng):
    points = rng.uniform(-1, 1, size=(3000, 3))
    queries = rng.uniform(-1, 1, size=(100, 3))
    distances, indices = tabgrasp.KDTree(points).knn(queries, 8)
    expected_distances, expected_indices = cKDTree(points).query(queries, 8)
    np.testing.assert_allclose(distances, expected_distances, rtol=1e-12)
    np.testing.assert_array_equal(indices, expected_indices)


def test_single_query_and_no_copy(rng):
    points = rng.uniform(size=(100, 3))
    tree = tabgrasp.KDTree(points)
    assert np.shares_memory(tree.points, points)
    distances, indices = tree.knn(points[7], 1)
    assert indices.tolist() == [7] and distances[0] == 0.0
    assert 7 in tree.radius(points[7], 0.0)


@pytest.mark.parametrize(
    "points, message",
    [(np.zeros((0, 3)), "empty"), (np.zeros((5, 2)), "shape"), ([[np.inf, 0, 0]], "NaN")],
)
def test_bad_points_raise(points, message):
    with pytest.raises(ValueError, match=message):
        tabgrasp.KDTree(points)


def test_bad_queries_raise(rng):
    tree = tabgrasp.KDTree(rng.uniform(size=(10, 3)))
    with pytest.raises(ValueError, match="k must"):
        tree.knn([0, 0, 0], 11)
    with pytest.raises(ValueError, match="radius"):
        tree.radius([0, 0, 0], -1.0)
    with pytest.raises(ValueError, match="NaN"):
        tree.radius([[np.nan, 0, 0]], 0.1)


def test_coordinates_whose_squared_distances_overflow_raise():
    # Beyond sqrt(max) / 4 a squared distance can overflow to inf, which nanoflann never
    # admits: knn once answered such a query with slots it had not filled (fuzz_kdtree).
    with pytest.raises(ValueError, match="beyond"):
        tabgrasp.KDTree([[0.0, 1e200, 0.0], [0.0, 0.0, 0.0]])
    points = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]])
    tree = tabgrasp.KDTree(points)
    with pytest.raises(ValueError, match="beyond"):
        tree.knn([1e12, 0.0, np.finfo(float).max], 1)
    with pytest.raises(ValueError, match="beyond"):
        tree.radius([1e300, 0.0, 0.0], 1.0)
    # Large but inside the bound: the answers are SciPy's.
    large = np.array([[0.0, 0.0, 0.0], [1e150, 1e149, -3e149]])
    query = np.array([[1e150, 0.0, 1.0]])
    distances, indices = tabgrasp.KDTree(large).knn(query, 2)
    expected_distances, expected_indices = cKDTree(large).query(query, 2)
    assert indices.tolist() == expected_indices.tolist()
    np.testing.assert_allclose(distances, expected_distances, rtol=1e-15)
