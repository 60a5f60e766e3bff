"""Local ray-casting reconstruction against exact masks of a known cable."""

import numpy as np
import pytest
from conftest import look_at

import tabgrasp
from tabgrasp.perception import reconstruct_local

RADIUS = 0.001
A, B = np.array([-0.04, 0.0, -0.005]), np.array([0.04, -0.01, 0.005])


def cameras():
    """The robot's rig: two cameras whose axes meet at 30 degrees, at three gantry heights."""
    K = np.array([[600.0, 0, 319.5], [0, 600.0, 239.5], [0, 0, 1]])
    half = np.radians(15.0)
    eyes = [
        (side * 0.3 * np.sin(half), -0.3 * np.cos(half), height)
        for height in (0.0, 0.08, -0.08)
        for side in (-1, 1)
    ]
    return [tabgrasp.Camera(K, look_at(eye, [0, 0, 0]), 640, 480) for eye in eyes]


def exact_mask(camera):
    """Pixels whose ray passes within RADIUS of the cable's axis segment (closed form)."""
    u, v = np.meshgrid(np.arange(camera.width), np.arange(camera.height))
    origins, d = camera.rays(np.column_stack([u.ravel(), v.ravel()]).astype(float))
    e, w = B - A, origins[0] - A
    b, c = d @ e, e @ e
    dd, ee = d @ w, w @ e
    s = np.clip((ee - b * dd) / (c - b * b), 0.0, 1.0)
    t = s * b - dd
    distance = np.linalg.norm(w + t[:, None] * d - s[:, None] * e, axis=1)
    return (distance < RADIUS).reshape(camera.height, camera.width)


def distance_to_axis(points):
    e = B - A
    s = np.clip((points - A) @ e / (e @ e), 0, 1)
    return np.linalg.norm(points - (A + s[:, None] * e), axis=1)


@pytest.fixture(scope="module")
def views():
    cams = cameras()
    return cams, [exact_mask(camera) for camera in cams]


def test_reconstruction_hugs_the_true_cable(views):
    cams, masks = views
    result = reconstruct_local(cams, masks, ref=0, depth_range=(0.25, 0.35))
    assert not result.budget_exhausted and len(result.points) > 100
    distance = distance_to_axis(result.points)
    # Every sample lies in the visual hull of a 1 mm cable seen from six views; its depth
    # extent is about the cable width times distance over baseline (2 mm * 0.3 / 0.16).
    assert np.median(distance) < 0.0015 and distance.max() < 0.0045
    # And the hull covers the cable: every 2 mm of the axis has a point within 2 mm.
    axis = A + np.linspace(0.05, 0.95, 40)[:, None] * (B - A)
    nearest = np.min(np.linalg.norm(axis[:, None] - result.points[None], axis=2), axis=1)
    assert nearest.max() < 0.002
    # Each point came from a cable pixel of the reference view.
    u, v = result.pixels.T
    assert masks[0][v, u].all()


def test_a_misaligned_view_vetoes_the_samples(views):
    cams, masks = views
    shifted = list(masks)
    shifted[3] = np.roll(masks[3], 6, axis=0)  # 6 px off: a calibration error of ~3 mm
    assert len(reconstruct_local(cams, shifted, depth_range=(0.25, 0.35)).points) == 0
    loose = reconstruct_local(cams, shifted, depth_range=(0.25, 0.35), min_views=4)
    assert len(loose.points) > 0


def test_fewer_agreeing_views_keep_more_points(views):
    cams, masks = views
    strict = reconstruct_local(cams, masks, depth_range=(0.25, 0.35))
    loose = reconstruct_local(cams, masks, depth_range=(0.25, 0.35), min_views=1)
    assert len(loose.points) > len(strict.points)


def test_threads_do_not_change_the_result(views):
    cams, masks = views
    one = reconstruct_local(cams, masks, depth_range=(0.25, 0.35), threads=1)
    two = reconstruct_local(cams, masks, depth_range=(0.25, 0.35), threads=2)
    np.testing.assert_array_equal(one.points, two.points)
    np.testing.assert_array_equal(one.pixels, two.pixels)


def test_budget_and_workspace_bound_the_work(views):
    cams, masks = views
    small = reconstruct_local(cams, masks, depth_range=(0.25, 0.35), max_samples=2000)
    assert small.budget_exhausted and small.samples_tested <= 2000
    boxed = reconstruct_local(
        cams, masks, depth_range=(0.25, 0.35), workspace=([0.0, -0.1, -0.1], [0.1, 0.1, 0.1])
    )
    assert len(boxed.points) > 0 and np.all(boxed.points[:, 0] >= 0.0)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"ref": 6}, "ref"),
        ({"depth_range": (0.3, 0.2)}, "depth_range"),
        ({"min_views": 6}, "min_views"),
        ({"step": 0.0}, "step"),
    ],
)
def test_bad_arguments_raise(views, kwargs, message):
    cams, masks = views
    with pytest.raises(ValueError, match=message):
        reconstruct_local(cams, masks, **kwargs)


def test_mismatched_masks_raise(views):
    cams, masks = views
    with pytest.raises(ValueError, match="masks"):
        reconstruct_local(cams, masks[:2])
    with pytest.raises(ValueError, match="shape"):
        reconstruct_local(cams, [np.zeros((10, 10))] * 6)


def test_workspace_clipping_keeps_exactly_the_samples_inside_the_box(views):
    cams, masks = views
    lower, upper = np.array([-0.02, -0.05, -0.004]), np.array([0.03, 0.05, 0.004])
    everything = reconstruct_local(cams, masks, depth_range=(0.25, 0.35))
    inside = np.all((everything.points >= lower) & (everything.points <= upper), axis=1)
    boxed = reconstruct_local(cams, masks, depth_range=(0.25, 0.35), workspace=(lower, upper))
    np.testing.assert_allclose(boxed.points, everything.points[inside], atol=1e-12)


def test_colour_images_are_validated(views):
    cams, masks = views
    good = [np.zeros((480, 640, 3), np.uint8)] * 6
    with pytest.raises(ValueError, match="colour images"):
        reconstruct_local(cams, masks, colours=good[:5])
    with pytest.raises(ValueError, match="uint8"):
        reconstruct_local(cams, masks, colours=[np.zeros((480, 640, 3))] * 6)
    with pytest.raises(ValueError, match="min_colour_views"):
        reconstruct_local(cams, masks, colours=good, min_colour_views=6)
    with pytest.raises(ValueError, match="needs colours"):
        reconstruct_local(cams, masks, min_colour_views=2)
