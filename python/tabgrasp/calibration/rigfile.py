"""The rig file (``rig.json``): what calibration found, in a form perception loads.

The schema is documented in ``docs/calibration.md``. :func:`load_rig` checks every field and
raises ValueError naming the first one that is missing or wrong, so a corrupt file never
reaches perception as a silently wrong camera.

:class:`tabgrasp.Camera` is a pinhole: a calibrated camera's images are undistorted first
(:meth:`RigCalibration.undistort_image`, to the same K), and the Camera then projects into
the undistorted image.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .._validation import as_array
from ..camera import Camera
from .solve import ideal_pixels

__all__ = ["SCHEMA", "CalibratedCamera", "RigCalibration", "load_rig", "save_rig"]

SCHEMA = "tabgrasp.rig/1"


@dataclass(frozen=True)
class CalibratedCamera:
    """One camera of the rig.

    Attributes
    ----------
    name : str
    K : (3, 3) array
        Pixels.
    dist : (5,) array
        OpenCV's ``(k1, k2, p1, p2, k3)``.
    width, height : int
    T_rig_camera : (4, 4) array
        Camera to rig frame, m (:func:`tabgrasp.calibration.rig_frame`).
    rms_px : float
        Reprojection RMS of its intrinsic calibration, px.
    """

    name: str
    K: np.ndarray
    dist: np.ndarray
    width: int
    height: int
    T_rig_camera: np.ndarray
    rms_px: float


@dataclass(frozen=True)
class RigCalibration:
    """The calibrated stereo rig and the switch pose.

    Attributes
    ----------
    cameras : tuple of CalibratedCamera
        Left, right.
    stereo_rms_px : float
        RMS of ``cv2.stereoCalibrate`` over the shared board views, px.
    T_world_switch : (4, 4) array or None
        The switch pose the markers gave (world = robot frame), m.
    switch_rms_px : float or None
    opencv_version : str
    info : dict
        Free-form provenance (boards used, seed); not read by perception.
    """

    cameras: tuple
    stereo_rms_px: float
    T_world_switch: np.ndarray | None
    switch_rms_px: float | None
    opencv_version: str = cv2.__version__
    info: dict | None = None

    @property
    def baseline(self) -> float:
        """Distance between the two optical centres, m."""
        left, right = self.cameras
        return float(np.linalg.norm(left.T_rig_camera[:3, 3] - right.T_rig_camera[:3, 3]))

    def camera_poses(self, T_world_rig) -> list[np.ndarray]:
        """T_world_camera (4, 4) of each camera at a gantry pose."""
        T = as_array(T_world_rig, "T_world_rig", shape=(4, 4))
        return [T @ c.T_rig_camera for c in self.cameras]

    def pinhole_cameras(self, T_world_rig) -> list[Camera]:
        """:class:`tabgrasp.Camera` per camera at a gantry pose, through ``Camera.from_opencv``.

        They project into the images :meth:`undistort_image` returns.
        """
        out = []
        for camera, T_world_camera in zip(self.cameras, self.camera_poses(T_world_rig)):
            T_camera_world = np.linalg.inv(T_world_camera)
            rvec = cv2.Rodrigues(T_camera_world[:3, :3])[0]
            out.append(
                Camera.from_opencv(
                    camera.K, rvec, T_camera_world[:3, 3], camera.width, camera.height
                )
            )
        return out

    def undistort_image(self, image: np.ndarray, index: int) -> np.ndarray:
        """A captured image of camera ``index`` as the pinhole with the same K would see it."""
        camera = self.cameras[index]
        image = np.asarray(image)
        if image.shape[:2] != (camera.height, camera.width):
            raise ValueError(
                f"undistort_image: camera {camera.name} takes {camera.width} x {camera.height} "
                f"images, got {image.shape[1]} x {image.shape[0]}"
            )
        return cv2.undistort(image, camera.K, camera.dist, None, camera.K)

    def undistort_points(self, pixels, index: int) -> np.ndarray:
        """(N, 2) captured pixels of camera ``index`` moved to the pinhole image, px."""
        camera = self.cameras[index]
        pixels = as_array(pixels, "pixels", shape=(None, 2), allow_empty=True)
        if len(pixels) == 0:
            return pixels.copy()
        return ideal_pixels(pixels, camera.K, camera.dist)

    def to_dict(self) -> dict:
        return {
            "schema": SCHEMA,
            "opencv_version": self.opencv_version,
            "cameras": [
                {
                    "name": c.name,
                    "image_size": [c.width, c.height],
                    "K": c.K.tolist(),
                    "dist": c.dist.tolist(),
                    "T_rig_camera": c.T_rig_camera.tolist(),
                    "rms_px": c.rms_px,
                }
                for c in self.cameras
            ],
            "baseline_m": self.baseline,
            "stereo_rms_px": self.stereo_rms_px,
            "T_world_switch": None if self.T_world_switch is None else self.T_world_switch.tolist(),
            "switch_rms_px": self.switch_rms_px,
            "info": self.info or {},
        }


def save_rig(rig: RigCalibration, path) -> Path:
    """Write the rig file (JSON, the schema of ``docs/calibration.md``); returns the path."""
    path = Path(path)
    path.write_text(json.dumps(rig.to_dict(), indent=2) + "\n")
    return path


def load_rig(path) -> RigCalibration:
    """Read and check a rig file.

    Raises
    ------
    ValueError
        The file is missing, not JSON, of another schema (``SCHEMA`` is the only version
        read), or has a missing or wrong field (type, shape, non-finite value, a negative
        RMS, image sizes that are not positive integers, non-positive focal length, a
        T_rig_camera that is not a rigid transform); the message names the file and the
        field by its path (``cameras[1].dist``).
    """
    path = Path(path)
    try:
        raw = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(
            f"rig file {path}: not found (write one with `tabgrasp calibrate`)"
        ) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"rig file {path}: not readable JSON ({error})") from None
    try:
        return _from_dict(raw)
    except ValueError as error:
        raise ValueError(f"rig file {path}: {error}") from None


def _from_dict(raw: dict) -> RigCalibration:
    if not isinstance(raw, dict):
        raise ValueError(f"the top level must be a JSON object, got {type(raw).__name__}")
    if raw.get("schema") != SCHEMA:
        raise ValueError(f"schema must be {SCHEMA!r}, got {raw.get('schema')!r}")
    cameras = _field(raw, "cameras", "")
    if not isinstance(cameras, list) or len(cameras) != 2:
        raise ValueError("cameras must be a list of two cameras (left, right)")
    cameras = tuple(_camera(c, i) for i, c in enumerate(cameras))
    switch = _field(raw, "T_world_switch", "")
    if switch is not None:
        switch = _rigid(switch, "T_world_switch")
    switch_rms = _field(raw, "switch_rms_px", "")
    info = raw.get("info") or {}
    if not isinstance(info, dict):
        raise ValueError(f"info must be a JSON object, got {type(info).__name__}")
    return RigCalibration(
        cameras=cameras,
        stereo_rms_px=_rms(_field(raw, "stereo_rms_px", ""), "stereo_rms_px"),
        T_world_switch=switch,
        switch_rms_px=None if switch_rms is None else _rms(switch_rms, "switch_rms_px"),
        opencv_version=_text(_field(raw, "opencv_version", ""), "opencv_version"),
        info=dict(info),
    )


def _camera(raw, index: int) -> CalibratedCamera:
    where = f"cameras[{index}]"
    if not isinstance(raw, dict):
        raise ValueError(f"{where} must be a JSON object, got {type(raw).__name__}")
    size = _field(raw, "image_size", where)
    # Whole numbers only: int() would truncate 640.5 and fail on inf with OverflowError.
    if (
        not isinstance(size, list)
        or len(size) != 2
        or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size)
    ):
        raise ValueError(
            f"{where}.image_size must be [width, height], positive integers, got {size!r}"
        )
    width, height = size
    K = as_array(_field(raw, "K", where), f"{where}.K", shape=(3, 3))
    if not (K[0, 0] > 0 and K[1, 1] > 0) or not np.allclose(K[2], [0, 0, 1]):
        raise ValueError(f"{where}.K must have positive focal lengths and last row (0, 0, 1)")
    return CalibratedCamera(
        name=_text(_field(raw, "name", where), f"{where}.name"),
        K=K,
        dist=as_array(_field(raw, "dist", where), f"{where}.dist", shape=(5,)),
        width=width,
        height=height,
        T_rig_camera=_rigid(_field(raw, "T_rig_camera", where), f"{where}.T_rig_camera"),
        rms_px=_rms(_field(raw, "rms_px", where), f"{where}.rms_px"),
    )


def _field(raw: dict, key: str, where: str):
    """raw[key], or a ValueError naming the missing field by its path in the file."""
    if key not in raw:
        raise ValueError(f"missing field {where + '.' if where else ''}{key}")
    return raw[key]


def _text(value, name: str) -> str:
    if not isinstance(value, str):
        raise ValueError(f"{name} must be a string, got {value!r}")
    return value


def _rigid(value, name: str) -> np.ndarray:
    T = as_array(value, name, shape=(4, 4))
    R = T[:3, :3]
    if not (np.allclose(R.T @ R, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0):
        raise ValueError(f"{name} is not a rigid transform (its rotation is not orthonormal)")
    if not np.allclose(T[3], [0, 0, 0, 1]):
        raise ValueError(f"{name} must have last row (0, 0, 0, 1)")
    return T


def _rms(value, name: str) -> float:
    """A reprojection RMS: a finite number >= 0, px."""
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not np.isfinite(value)
        or value < 0
    ):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)
