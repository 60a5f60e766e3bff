"""Pinhole cameras in the OpenCV convention (x right, y down, z forward)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from . import _core
from ._validation import as_array, as_points


class Camera:
    """A calibrated pinhole camera.

    Parameters
    ----------
    K : array_like, shape (3, 3)
        Intrinsics ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` in pixels.
    T_world_camera : array_like, shape (4, 4)
        Pose of the camera in the world: maps camera coordinates to world coordinates.
    width, height : int
        Image size in pixels. Pixel (u, v) = (column, row), origin at the top-left pixel centre.
    """

    def __init__(self, K: ArrayLike, T_world_camera: ArrayLike, width: int, height: int) -> None:
        K = as_array(K, "K", shape=(3, 3))
        T = as_array(T_world_camera, "T_world_camera", shape=(4, 4))
        self._native = _core.Camera(
            K, T, _image_side(width, "width"), _image_side(height, "height")
        )

    @classmethod
    def from_opencv(
        cls, K: ArrayLike, rvec: ArrayLike, tvec: ArrayLike, width: int, height: int
    ) -> Camera:
        """Camera from OpenCV extrinsics: ``x_camera = R(rvec) @ x_world + tvec``.

        Parameters
        ----------
        K : array_like, shape (3, 3)
        rvec : array_like, shape (3,) or (3, 1)
            Rodrigues rotation vector (as returned by ``cv2.solvePnP`` / ``cv2.calibrateCamera``).
        tvec : array_like, shape (3,) or (3, 1)
        width, height : int
        """
        rvec = as_array(np.reshape(np.asarray(rvec, dtype=float), -1), "rvec", shape=(3,))
        tvec = as_array(np.reshape(np.asarray(tvec, dtype=float), -1), "tvec", shape=(3,))
        R = Rotation.from_rotvec(rvec).as_matrix()
        T = np.eye(4)
        T[:3, :3] = R.T
        T[:3, 3] = -R.T @ tvec
        return cls(K, T, width, height)

    @property
    def K(self) -> np.ndarray:
        """(3, 3) intrinsics."""
        return self._native.K

    @property
    def T_world_camera(self) -> np.ndarray:
        """(4, 4) camera-to-world pose."""
        return self._native.T_world_camera

    @property
    def width(self) -> int:
        return self._native.width

    @property
    def height(self) -> int:
        return self._native.height

    @property
    def center(self) -> np.ndarray:
        """(3,) optical centre in the world."""
        return self._native.center

    @property
    def projection_matrix(self) -> np.ndarray:
        """(3, 4) ``K [R | t]`` mapping homogeneous world points to homogeneous pixels."""
        return self._native.projection_matrix()

    def project(self, points: ArrayLike) -> np.ndarray:
        """Pixels of world points.

        Parameters
        ----------
        points : array_like, shape (N, 3)

        Returns
        -------
        numpy.ndarray, shape (N, 2)
            (u, v) per point; NaN for points at or behind the camera.
        """
        return self._native.project(as_points(points, allow_empty=True))

    def depth(self, points: ArrayLike) -> np.ndarray:
        """Camera-frame z of world points, shape (N,)."""
        return self._native.depth(as_points(points, allow_empty=True))

    def visible(self, points: ArrayLike) -> np.ndarray:
        """Boolean (N,): in front of the camera and projecting inside the image."""
        return self._native.visible(as_points(points, allow_empty=True))

    def rays(self, pixels: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """World rays through pixels.

        Parameters
        ----------
        pixels : array_like, shape (N, 2)

        Returns
        -------
        origins : numpy.ndarray, shape (N, 3)
            The optical centre, repeated.
        directions : numpy.ndarray, shape (N, 3)
            Unit directions.
        """
        pixels = as_array(pixels, "pixels", shape=(None, 2), allow_empty=True)
        directions = self._native.ray_directions(pixels)
        return np.repeat(self.center[None, :], len(pixels), axis=0), directions

    def __repr__(self) -> str:
        return f"Camera(width={self.width}, height={self.height}, center={self.center.round(4)})"


def _image_side(value: int, name: str) -> int:
    if isinstance(value, bool) or int(value) != value or value <= 0:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)
