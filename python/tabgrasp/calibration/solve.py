"""Intrinsics (``cv2.calibrateCamera``), the stereo pair (``cv2.stereoCalibrate``) and the rig
frame defined by the pair.

The lens model is OpenCV's five-coefficient one, ``(k1, k2, p1, p2, k3)``: radial and
tangential distortion of normalised image coordinates. ``k3`` is held at zero by default: a
4-6 mm lens over a 640 x 480 field is described by k1, k2 and the tangential terms, and a free
k3 trades off against k1, k2 where the boards do not reach the image corners.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .board import BoardDetection

__all__ = [
    "IntrinsicCalibration",
    "StereoCalibration",
    "calibrate_intrinsics",
    "calibrate_stereo",
    "ideal_pixels",
    "rig_frame",
]

# Enough iterations for the Levenberg-Marquardt solver to converge to 1e-12 on 20+ boards.
_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)


@dataclass(frozen=True)
class IntrinsicCalibration:
    """One camera's intrinsics.

    Attributes
    ----------
    K : (3, 3) array
        Pixels; zero skew.
    dist : (5,) array
        ``(k1, k2, p1, p2, k3)``.
    width, height : int
        Image size, pixels.
    rms_px : float
        Root mean square reprojection error over every corner of every board, px.
    views : int
        Board images used.
    """

    K: np.ndarray
    dist: np.ndarray
    width: int
    height: int
    rms_px: float
    views: int


@dataclass(frozen=True)
class StereoCalibration:
    """The pose of the right camera in the left camera's frame.

    Attributes
    ----------
    T_left_right : (4, 4) array
        Maps right-camera coordinates to left-camera coordinates; metres.
    rms_px : float
        RMS reprojection error over both cameras' corners of the shared board views, px.
    views : int
        Board poses seen by both cameras.
    """

    T_left_right: np.ndarray
    rms_px: float
    views: int

    @property
    def baseline(self) -> float:
        """Distance between the optical centres, m."""
        return float(np.linalg.norm(self.T_left_right[:3, 3]))


def calibrate_intrinsics(
    detections: list[BoardDetection], width: int, height: int, fix_k3: bool = True
) -> IntrinsicCalibration:
    """Intrinsics and lens distortion from board detections in one camera.

    Parameters
    ----------
    detections : list of BoardDetection
        One per image (at least 3, each with at least 6 corners).
    width, height : int
        Image size, pixels.
    fix_k3 : bool
        Hold k3 at zero (see the module docstring).

    Returns
    -------
    IntrinsicCalibration

    Raises
    ------
    ValueError
        Fewer than 3 board views.
    """
    if len(detections) < 3:
        raise ValueError(
            f"calibrate_intrinsics: {len(detections)} board views, need at least 3 "
            "(at different tilts) to separate focal length from distance"
        )
    objects = [d.object_points.astype(np.float32) for d in detections]
    images = [d.image_points.astype(np.float32) for d in detections]
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    rms, K, dist, _, _ = cv2.calibrateCamera(
        objects, images, (int(width), int(height)), None, None, flags=flags, criteria=_CRITERIA
    )
    return IntrinsicCalibration(
        K=np.asarray(K, dtype=np.float64),
        dist=np.asarray(dist, dtype=np.float64).reshape(-1)[:5],
        width=int(width),
        height=int(height),
        rms_px=float(rms),
        views=len(detections),
    )


def calibrate_stereo(
    pairs: list[tuple[BoardDetection, BoardDetection]],
    left: IntrinsicCalibration,
    right: IntrinsicCalibration,
    min_shared: int = 6,
) -> StereoCalibration:
    """The right camera's pose relative to the left from boards both cameras saw.

    The intrinsics are held fixed (``CALIB_FIX_INTRINSIC``): each camera's own boards,
    including those the other camera missed, determine them better than the shared ones.

    Parameters
    ----------
    pairs : list of (BoardDetection, BoardDetection)
        Left and right detection of the same board pose.
    left, right : IntrinsicCalibration
    min_shared : int
        A pair with fewer corners seen by both is skipped.

    Raises
    ------
    ValueError
        Fewer than 3 usable pairs.
    """
    shared = [a.common(b) for a, b in pairs]
    shared = [(a, b) for a, b in shared if len(a.ids) >= min_shared]
    if len(shared) < 3:
        raise ValueError(
            f"calibrate_stereo: {len(shared)} board poses seen by both cameras with at least "
            f"{min_shared} shared corners, need at least 3"
        )
    objects = [a.object_points.astype(np.float32) for a, _ in shared]
    points_l = [a.image_points.astype(np.float32) for a, _ in shared]
    points_r = [b.image_points.astype(np.float32) for _, b in shared]
    rms, *_, R, T, _, _ = cv2.stereoCalibrate(
        objects,
        points_l,
        points_r,
        left.K,
        left.dist,
        right.K,
        right.dist,
        (left.width, left.height),
        flags=cv2.CALIB_FIX_INTRINSIC,
        criteria=_CRITERIA,
    )
    # OpenCV's (R, T) maps left-camera points into the right camera: it is T_right_left.
    T_right_left = np.eye(4)
    T_right_left[:3, :3], T_right_left[:3, 3] = R, np.reshape(T, 3)
    return StereoCalibration(np.linalg.inv(T_right_left), float(rms), len(shared))


def rig_frame(T_left_right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """T_rig_camera (4, 4) of the left and right camera in the frame the pair defines.

    The rig frame of :mod:`tabgrasp.rig`: origin midway between the optical centres, x from
    the left to the right centre, z along the bisector of the two optical axes (made
    orthogonal to x), y = z x x (down). For the nominal rig it is exactly
    :meth:`tabgrasp.rig.StereoRig.camera_poses`' frame, so a gantry that reports that frame
    places calibrated cameras with no hand-eye step.

    Parameters
    ----------
    T_left_right : (4, 4) array
        Right-camera to left-camera transform, m.
    """
    T_left_right = np.asarray(T_left_right, dtype=np.float64)
    centre_r = T_left_right[:3, 3]
    if not np.linalg.norm(centre_r) > 1e-6:
        raise ValueError("rig_frame: the two optical centres coincide")
    x = centre_r / np.linalg.norm(centre_r)
    z = np.array([0.0, 0.0, 1.0]) + T_left_right[:3, 2]
    z -= (z @ x) * x
    if not np.linalg.norm(z) > 1e-6:
        raise ValueError("rig_frame: the optical axes are parallel to the baseline")
    z /= np.linalg.norm(z)
    T_left_rig = np.eye(4)
    T_left_rig[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T_left_rig[:3, 3] = 0.5 * centre_r
    T_rig_left = np.linalg.inv(T_left_rig)
    return T_rig_left, T_rig_left @ T_left_right


def ideal_pixels(pixels: np.ndarray, K: np.ndarray, dist) -> np.ndarray:
    """Where the pinhole with the same K sees the rays through captured pixels.

    Parameters
    ----------
    pixels : (N, 2) array
        Captured (distorted) pixels, px.
    K : (3, 3) array
    dist : (5,) array
        ``(k1, k2, p1, p2, k3)``.

    Returns
    -------
    (N, 2) float64 array, px.
    """
    # The iterative inversion to 1e-10: the default 5 iterations leave ~0.01 px at the corners.
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 50, 1e-10)
    points = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
    dist = np.asarray(dist, dtype=np.float64)
    out = cv2.undistortPoints(points, K, dist, R=None, P=K, criteria=criteria)
    return out.reshape(-1, 2).astype(np.float64)
