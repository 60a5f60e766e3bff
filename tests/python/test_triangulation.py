import itertools
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import look_at

import tabgrasp
from tabgrasp.perception import DetectionConfig


def observe(cameras, points):
    return np.stack([camera.project(points) for camera in cameras])


def test_noiseless_is_exact(ring_cameras, rng):
    points = rng.uniform(-0.05, 0.05, size=(200, 3))
    result = tabgrasp.triangulate(ring_cameras, observe(ring_cameras, points))
    assert result.ok.all()
    np.testing.assert_allclose(result.points, points, atol=1e-9)
    assert result.reprojection_error.shape == (200, 6)
    assert result.reprojection_error.max() < 1e-6


def test_two_views_match_opencv(ring_cameras, rng):
    pair = [ring_cameras[0], ring_cameras[5]]
    points = rng.uniform(-0.05, 0.05, size=(100, 3))
    pixels = observe(pair, points) + rng.normal(0.0, 0.5, size=(2, 100, 2))
    homogeneous = cv2.triangulatePoints(
        pair[0].projection_matrix, pair[1].projection_matrix, pixels[0].T, pixels[1].T
    )
    opencv = (homogeneous[:3] / homogeneous[3]).T
    linear = tabgrasp.triangulate(pair, pixels, max_iterations=0)
    # OpenCV's DLT works on raw pixels, ours on normalised coordinates: equal to noise level.
    np.testing.assert_allclose(linear.points, opencv, atol=2e-5)
    refined = tabgrasp.triangulate(pair, pixels)
    assert np.all(refined.reprojection_error.sum(1) <= linear.reprojection_error.sum(1) + 1e-9)


def test_refinement_lowers_reprojection_error(ring_cameras, rng):
    points = rng.uniform(-0.05, 0.05, size=(300, 3))
    pixels = observe(ring_cameras, points) + rng.normal(0.0, 1.0, size=(6, 300, 2))
    linear = tabgrasp.triangulate(ring_cameras, pixels, max_iterations=0)
    refined = tabgrasp.triangulate(ring_cameras, pixels)
    linear_rms = np.sqrt((linear.reprojection_error**2).mean(axis=1))
    refined_rms = np.sqrt((refined.reprojection_error**2).mean(axis=1))
    assert np.all(refined_rms <= linear_rms + 1e-9)
    assert refined_rms.mean() < linear_rms.mean()


def test_parallel_rays_are_flagged_or_raise(intrinsics):
    same = [tabgrasp.Camera(intrinsics, np.eye(4), 640, 480) for _ in range(2)]
    pixels = np.full((2, 1, 2), 300.0)
    assert tabgrasp.STATUS_NAMES[tabgrasp.triangulate(same, pixels).status[0]] == "parallel_rays"
    with pytest.raises(ValueError, match="parallel_rays"):
        tabgrasp.triangulate(same, pixels, strict=True)


def test_point_behind_cameras_is_flagged(ring_cameras):
    pair = [ring_cameras[0], ring_cameras[5]]
    # Mirror a point through both centres' midpoint: the rays meet behind the cameras.
    behind = 2 * (pair[0].center + pair[1].center) / 2 - np.zeros(3)
    projections = [
        camera.K @ (camera.T_world_camera[:3, :3].T @ (behind - camera.center)) for camera in pair
    ]
    pixels = np.stack([(p[:2] / p[2])[None, :] for p in projections])
    result = tabgrasp.triangulate(pair, pixels)
    assert tabgrasp.STATUS_NAMES[result.status[0]] == "behind_camera"
    assert not result.ok[0]


@pytest.mark.parametrize(
    "n_cameras, pixels, message",
    [
        (1, np.zeros((1, 3, 2)), "at least two"),
        (2, np.zeros((3, 3, 2)), "views"),
        (2, np.zeros((2, 3, 3)), "shape"),
        (2, np.zeros((2, 0, 2)), "empty"),
        (2, np.full((2, 3, 2), np.nan), "NaN"),
    ],
)
def test_bad_inputs_raise(ring_cameras, n_cameras, pixels, message):
    with pytest.raises(ValueError, match=message):
        tabgrasp.triangulate(ring_cameras[:n_cameras], pixels)


def test_robust_ignores_one_wrong_view(ring_cameras, rng):
    points = rng.uniform(-0.05, 0.05, size=(50, 3))
    pixels = observe(ring_cameras, points)
    wrong_view = rng.integers(0, len(ring_cameras), size=50)
    pixels[wrong_view, np.arange(50)] += rng.choice([-1, 1], size=(50, 2)) * rng.uniform(
        6, 20, size=(50, 2)
    )
    robust = tabgrasp.triangulate_robust(ring_cameras, pixels, inlier_px=2.0)
    assert robust.ok.all()
    np.testing.assert_allclose(robust.points, points, atol=1e-9)
    expected_inliers = np.ones((50, 6), dtype=bool)
    expected_inliers[np.arange(50), wrong_view] = False
    np.testing.assert_array_equal(robust.inliers, expected_inliers)
    # the outlier's own error is reported; least squares is pulled by it
    assert (robust.reprojection_error[np.arange(50), wrong_view] > 6).all()
    plain = tabgrasp.triangulate(ring_cameras, pixels)
    assert np.linalg.norm(plain.points - points, axis=1).min() > 1e-5


def test_robust_accepts_every_point_some_pair_agrees_on(ring_cameras, rng):
    """Brute force as the truth: if the point of some view pair is within the threshold in
    both of that pair's views, the robust merge must accept the point (a fixed bug: a pair
    whose own views disagreed could win on the others' capped errors and reject it)."""
    cameras = ring_cameras[:4]
    points = rng.uniform(-0.05, 0.05, size=(1500, 3))
    pixels = observe(cameras, points) + rng.normal(0.0, 6.0, size=(4, 1500, 2))
    robust = tabgrasp.triangulate_robust(cameras, pixels, inlier_px=3.0)
    some_pair_agrees = np.zeros(1500, dtype=bool)
    for a, b in itertools.combinations(range(4), 2):
        pair = tabgrasp.triangulate([cameras[a], cameras[b]], pixels[[a, b]])
        some_pair_agrees |= pair.ok & (pair.reprojection_error <= 3.0).all(axis=1)
    assert 0 < (~some_pair_agrees).sum() < 1500  # both kinds of points occur
    np.testing.assert_array_equal(robust.ok, some_pair_agrees)
    # and the views each accepted point is triangulated from agree with it
    used = robust.inliers[robust.ok]
    assert (used.sum(axis=1) >= 2).all()
    assert (robust.reprojection_error[robust.ok][used] <= 3.0).all()
    # the refit on a subset of the views ran (with noise) for many of them
    assert (robust.ok & ~robust.inliers.all(axis=1)).sum() > 100


def test_robust_on_agreeing_views_is_least_squares(ring_cameras, rng):
    points = rng.uniform(-0.05, 0.05, size=(40, 3))
    pixels = observe(ring_cameras, points) + rng.normal(0.0, 0.3, size=(6, 40, 2))
    robust = tabgrasp.triangulate_robust(ring_cameras, pixels, inlier_px=5.0)
    plain = tabgrasp.triangulate(ring_cameras, pixels)
    assert robust.inliers.all()
    np.testing.assert_allclose(robust.points, plain.points, atol=1e-9)


def test_robust_without_two_agreeing_views_falls_back_and_flags(ring_cameras):
    pair = ring_cameras[:2]
    pixels = observe(pair, np.zeros((1, 3)))
    # of two shifts, the one further off the epipolar line: no pair point fits both views
    shifted = [pixels + np.array([[[0, 0]], [[d, 30.0]]]) for d in (30.0, -30.0)]
    plain = [tabgrasp.triangulate(pair, p) for p in shifted]
    worst = int(np.argmax([p.reprojection_error.max() for p in plain]))
    assert plain[worst].reprojection_error.max() > 2.0
    robust = tabgrasp.triangulate_robust(pair, shifted[worst], inlier_px=1.0)
    assert not robust.ok[0] and not robust.inliers.any()
    np.testing.assert_allclose(robust.points, plain[worst].points, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"inlier_px": 0.0}, "inlier_px"),
        ({"inlier_px": float("nan")}, "inlier_px"),
        ({"min_pair_angle": -0.1}, "min_pair_angle"),
        ({"min_pair_angle": np.pi}, "min_pair_angle"),
        ({"min_pair_angle": "wide"}, "min_pair_angle"),
    ],
)
def test_robust_bad_inputs_raise(ring_cameras, kwargs, message):
    pixels = observe(ring_cameras, np.zeros((1, 3)))
    with pytest.raises(ValueError, match=message):
        tabgrasp.triangulate_robust(ring_cameras, pixels, **kwargs)


def test_robust_refuses_more_views_than_it_can_pair(ring_cameras):
    many = ring_cameras * 6  # 36 views: 630 pair solves per point
    with pytest.raises(ValueError, match="at most 32 views"):
        tabgrasp.triangulate_robust(many, observe(many, np.zeros((1, 3))))


def _two_cameras_apart(angle_deg: float, intrinsics) -> list:
    """Two cameras 0.2 m from the origin, looking at it, their axes ``angle_deg`` apart."""
    eyes = [
        0.2 * np.array([np.sin(half), -np.cos(half), 0.0])
        for half in np.radians([-0.5 * angle_deg, 0.5 * angle_deg])
    ]
    return [tabgrasp.Camera(intrinsics, look_at(eye, [0, 0, 0]), 640, 480) for eye in eyes]


def test_a_pair_below_the_minimum_angle_proposes_nothing(intrinsics):
    point = np.array([[0.001, 0.002, -0.001]])
    for angle, proposes in ((6.0, False), (14.0, True)):
        cameras = _two_cameras_apart(angle, intrinsics)
        pixels = observe(cameras, point)
        result = tabgrasp.triangulate_robust(
            cameras, pixels, inlier_px=3.0, min_pair_angle=np.radians(10.0)
        )
        assert bool(result.ok[0]) is proposes
        assert bool(result.inliers.any()) is proposes
        # Refused or not, the point is the all-view solution of these two exact views.
        np.testing.assert_allclose(result.points, point, atol=1e-9)


def test_a_second_look_is_not_taken_over_by_one_camera_seen_twice():
    """A fixed bug, on the key points of a benchmark tab (tests/python/data): the tip seen by
    the first look's right camera 10 px off, and the same camera 2 cm higher in the second
    look, agreed with each other (0.06 px) on a point 51 mm off the tip; the robust merge took
    it. Their rays meet at 6 degrees; the stereo pairs' at 30."""
    case = json.loads((Path(__file__).parent / "data" / "second_look_weak_pair.json").read_text())
    cameras = [
        tabgrasp.Camera(K, T, case["width"], case["height"])
        for K, T in zip(case["K"], case["T_world_camera"])
    ]
    pixels, truth = np.array(case["pixels"]), np.array(case["truth"])
    before = tabgrasp.triangulate_robust(cameras, pixels, inlier_px=3.0)
    assert np.linalg.norm(before.points[4] - truth[4]) > 0.04  # the bug, reproduced
    assert before.inliers[4].tolist() == [False, True, False, True]
    shipped = DetectionConfig()  # the detector's merge, as it ships
    after = tabgrasp.triangulate_robust(
        cameras,
        pixels,
        inlier_px=shipped.max_reprojection_px,
        min_pair_angle=np.radians(shipped.min_pair_angle_deg),
    )
    assert after.ok.all()
    assert np.linalg.norm(after.points - truth, axis=1).max() < 1.5e-3


def scipy_refined(projections, pixels, start, weights=None):
    """The reprojection least squares solved by SciPy: argmin_x sum_v w_v |pi_v(x) - p_v|^2,
    projecting with the raw 3 x 4 matrices (no tabgrasp code on the way)."""
    from scipy.optimize import least_squares

    weights = np.ones(len(projections)) if weights is None else np.asarray(weights, float)

    def residuals(x):
        h = projections @ np.append(x, 1.0)  # (V, 3)
        return ((h[:, :2] / h[:, 2:] - pixels) * np.sqrt(weights)[:, None]).ravel()

    return least_squares(residuals, start, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15).x


def test_n_view_refined_points_are_scipys_least_squares(ring_cameras, rng):
    points = rng.uniform(-0.05, 0.05, size=(40, 3))
    pixels = observe(ring_cameras, points) + rng.normal(0.0, 1.0, size=(6, 40, 2))
    result = tabgrasp.triangulate(ring_cameras, pixels)
    assert result.ok.all()
    P = np.stack([camera.projection_matrix for camera in ring_cameras])
    for i in range(len(points)):
        # SciPy starts from the truth moved 5 mm: it must find the same minimum by itself.
        expected = scipy_refined(P, pixels[:, i], points[i] + 0.005)
        np.testing.assert_allclose(result.points[i], expected, atol=1e-8)
    # The linear solution alone is measurably worse: the comparison has teeth.
    linear = tabgrasp.triangulate(ring_cameras, pixels, max_iterations=0)
    assert np.abs(linear.points - result.points).max() > 1e-6


def test_robust_and_spread_weighted_points_are_scipys_least_squares(ring_cameras, rng):
    """triangulate_robust: least squares over its inlier views; the pull tab merge's
    spread-weighted refinement: least squares weighted by 1 / spread^2 over those views."""
    from tabgrasp.perception.pulltab.triangulate import _spread_weighted

    points = rng.uniform(-0.03, 0.03, size=(5, 3))
    spread = rng.uniform(0.3, 3.0, size=(6, 5))  # px; below 0.5 the merge floors it
    pixels = (
        observe(ring_cameras, points)
        + rng.normal(0.0, 1.0, size=(6, 5, 2)) * np.maximum(spread, 0.5)[..., None] / 2
    )
    pixels[2, 1] += [25.0, -18.0]  # one view misses k2
    robust = tabgrasp.triangulate_robust(ring_cameras, pixels, inlier_px=8.0)
    assert robust.ok.all() and not robust.inliers[1, 2] and robust.inliers.sum() == 29
    P = np.stack([camera.projection_matrix for camera in ring_cameras])
    weighted, _ = _spread_weighted(
        ring_cameras,
        pixels,
        spread,
        np.asarray(robust.points),
        np.asarray(robust.reprojection_error),
        np.asarray(robust.inliers),
        np.asarray(robust.ok),
        8.0,
    )
    for i in range(5):
        views = np.asarray(robust.inliers[i])
        plain = scipy_refined(P[views], pixels[views, i], points[i] + 0.005)
        np.testing.assert_allclose(robust.points[i], plain, atol=1e-8)
        w = np.maximum(spread[views, i], 0.5) ** -2.0
        expected = scipy_refined(P[views], pixels[views, i], points[i] + 0.005, w)
        np.testing.assert_allclose(weighted[i], expected, atol=1e-8)
        assert np.abs(expected - plain).max() > 1e-7  # the weights matter
