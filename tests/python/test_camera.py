import cv2
import numpy as np
import pytest

import tabgrasp


def test_projection_matches_opencv(intrinsics, rng):
    rvec = np.array([0.1, -0.2, 0.05])
    tvec = np.array([0.02, -0.01, 0.5])
    camera = tabgrasp.Camera.from_opencv(intrinsics, rvec, tvec, 640, 480)
    points = rng.uniform(-0.1, 0.1, size=(50, 3))
    expected, _ = cv2.projectPoints(points, rvec, tvec, intrinsics, None)
    np.testing.assert_allclose(camera.project(points), expected[:, 0, :], atol=1e-9)


def test_rays_pass_through_their_points(ring_cameras, rng):
    camera = ring_cameras[2]
    points = rng.uniform(-0.05, 0.05, size=(20, 3))
    origins, directions = camera.rays(camera.project(points))
    to_points = points - origins
    along = np.sum(to_points * directions, axis=1)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0)
    np.testing.assert_allclose(origins + along[:, None] * directions, points, atol=1e-12)


def test_visibility_and_behind_camera(ring_cameras):
    camera = ring_cameras[0]
    behind = camera.center - 0.1 * camera.T_world_camera[:3, 2]
    far_side = (
        camera.center + 0.4 * camera.T_world_camera[:3, 2] + 10.0 * camera.T_world_camera[:3, 0]
    )
    visible = camera.visible(np.stack([[0.0, 0.0, 0.0], behind, far_side]))
    assert visible.tolist() == [True, False, False]
    assert np.all(np.isnan(camera.project(behind[None, :])))
    assert camera.depth(behind[None, :])[0] < 0


@pytest.mark.parametrize(
    "K, T, message",
    [
        (np.eye(3) * [1, 1, 2], np.eye(4), "K"),
        (np.diag([-1.0, 1.0, 1.0]), np.eye(4), "focal"),
        (np.eye(3), np.diag([1.0, 1.0, -1.0, 1.0]), "rotation"),
        (np.eye(3), np.full((4, 4), np.nan), "NaN"),
        (np.eye(3), np.eye(3), "shape"),
    ],
)
def test_bad_cameras_raise(K, T, message):
    with pytest.raises(ValueError, match=message):
        tabgrasp.Camera(K, T, 640, 480)


def test_bad_image_size_and_points(intrinsics):
    with pytest.raises(ValueError, match="width"):
        tabgrasp.Camera(intrinsics, np.eye(4), 0, 480)
    camera = tabgrasp.Camera(intrinsics, np.eye(4), 640, 480)
    with pytest.raises(ValueError, match="shape"):
        camera.project(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="NaN"):
        camera.project([[np.nan, 0.0, 1.0]])
