import numpy as np
import pytest
from scipy.interpolate import make_lsq_spline

import tabgrasp


def known_cubic(s):
    return np.stack([0.2 * s, 0.05 * s**2 - 0.02 * s, 0.03 * s**3], axis=-1)


def test_matches_scipy_least_squares_with_same_knots(rng):
    points = known_cubic(np.sort(rng.uniform(0, 1, 60))) + rng.normal(0, 1e-3, (60, 3))
    spline = tabgrasp.CubicSpline3.fit(points, n_control=9)
    reference = make_lsq_spline(spline.parameters, points, spline.knots, k=3)
    t = np.linspace(0, 1, 101)
    np.testing.assert_allclose(spline.evaluate(t), reference(t), atol=1e-10)
    np.testing.assert_allclose(spline.tangent(t), reference.derivative()(t), atol=1e-8)


def test_recovers_known_cubic_curve():
    truth = known_cubic(np.linspace(0, 1, 2001))
    spline = tabgrasp.CubicSpline3.fit(known_cubic(np.linspace(0, 1, 40)), n_control=10)
    # Both directions of the Hausdorff distance between the fit and the true curve.
    assert spline.distance(truth).max() < 1e-5
    assert spline.distance(known_cubic(np.linspace(0, 1, 40))).max() < 1e-5
    true_length = np.linalg.norm(np.diff(truth, axis=0), axis=1).sum()
    assert spline.length == pytest.approx(true_length, rel=1e-5)


def test_distance_agrees_with_dense_sampling(rng):
    spline = tabgrasp.CubicSpline3.fit(
        known_cubic(np.linspace(0, 1, 30)) + rng.normal(0, 2e-3, (30, 3))
    )
    dense = spline.sample(200001)
    queries = rng.uniform([-0.02, -0.05, -0.02], [0.22, 0.05, 0.05], size=(50, 3))
    brute = np.min(np.linalg.norm(dense[None, :, :] - queries[:, None, :], axis=2), axis=1)
    distances, parameters, closest = spline.project(queries)
    np.testing.assert_allclose(distances, brute, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(closest - queries, axis=1), distances, atol=1e-12)
    assert np.all((parameters >= 0) & (parameters <= 1))


def test_smoothing_shortens_a_noisy_fit(rng):
    points = known_cubic(np.linspace(0, 1, 80)) + rng.normal(0, 2e-3, (80, 3))
    rough = tabgrasp.CubicSpline3.fit(points, n_control=40)
    smooth = tabgrasp.CubicSpline3.fit(points, n_control=40, smoothing=1.0)
    assert smooth.length < rough.length


@pytest.mark.parametrize(
    "points, kwargs, message",
    [
        (np.zeros((3, 3)), {}, "at least 4"),
        (np.zeros((6, 3)), {}, "identical"),
        (np.random.default_rng(0).uniform(size=(6, 3)), {"n_control": 7}, "n_control"),
        (np.random.default_rng(0).uniform(size=(6, 3)), {"smoothing": -1.0}, "smoothing"),
        (np.full((6, 3), np.nan), {}, "NaN"),
    ],
)
def test_bad_fits_raise(points, kwargs, message):
    with pytest.raises(ValueError, match=message):
        tabgrasp.CubicSpline3.fit(points, **kwargs)


def test_unclamped_knots_and_repeated_points_raise():
    # Regression: unclamped knots made evaluation read before the first control point.
    with pytest.raises(ValueError, match="clamped"):
        tabgrasp.CubicSpline3(np.arange(8.0), np.ones((4, 3)))
    with pytest.raises(ValueError, match="empty"):
        tabgrasp.CubicSpline3(np.zeros(8), np.ones((4, 3)))
    # Regression: a repeated point gave a semidefinite system and a garbage control point.
    points = [[0, 0, 0], [0, 0, 0], [0, 0, 0], [1, 0, 0], [2, 0, 1]]
    with pytest.raises(ValueError, match="distinct"):
        tabgrasp.CubicSpline3.fit(points, n_control=5)


def test_projection_of_far_queries():
    # The segment 0 -> 1 on x. A query whose squared distance overflows is refused (project
    # once answered inf, fuzz_spline); a large one inside the bound gets its exact distance.
    third = 1.0 / 3.0
    line = tabgrasp.CubicSpline3(
        [0, 0, 0, 0, 1, 1, 1, 1], [[0, 0, 0], [third, 0, 0], [2 * third, 0, 0], [1, 0, 0]]
    )
    with pytest.raises(ValueError, match="beyond"):
        line.project([1e300, 0.0, 0.0])
    distances, _, _ = line.project([[0.5, 0.0, 1e150], [0.5, 0.25, 0.0]])
    np.testing.assert_allclose(distances, [1e150, 0.25], rtol=1e-12)


def test_a_fit_through_a_point_whose_chord_overflows_raises():
    # The chord length to -DBL_MAX was inf, the parameters NaN, and the fit wrote past its
    # normal equations (the process aborted: "corrupted size vs. prev_size").
    points = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 1, 0], [4, 0, 0], [0, -np.finfo(float).max, 0]]
    with pytest.raises(ValueError, match="beyond"):
        tabgrasp.CubicSpline3.fit(points, n_control=4)


def test_a_fit_whose_normalisation_merges_two_parameters_raises():
    # The chord lengths strictly increase, but p and the next double after it divided by the
    # total round to one value: two equal parameters, which the fit took as increasing.
    p, total = float.fromhex("0x1.eafa59d63ca82p+0"), float.fromhex("0x1.a55a6ca25bf00p+1")
    following = np.nextafter(p, 2.0)
    assert p / total == following / total
    points = [[0, 0, 0], [0.5, 0, 0], [1, 0, 0], [p, 0, 0], [following, 0, 0], [total, 0, 0]]
    with pytest.raises(ValueError, match="too small to resolve"):
        tabgrasp.CubicSpline3.fit(points, n_control=4)
    points[3][0] = p - 1e-3
    spline = tabgrasp.CubicSpline3.fit(points, n_control=4)
    assert np.all(np.diff(spline.parameters) > 0)
