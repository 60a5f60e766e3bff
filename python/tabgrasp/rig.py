"""The gantry's stereo rig: camera poses and intrinsics, in the robot's and the simulator's terms.

The gantry carries a stereo pair whose optical axes meet at ``convergence_deg`` (30 degrees,
the robot of the paper) at ``working_distance`` in front of the rig. A rig pose is
``T_world_rig`` (4 x 4) in the OpenCV convention of ``docs/design.md``: the rig's z axis
points from the midpoint between the cameras to where the axes meet, x from the left to the
right camera, y down.

The intrinsics are those of a pinhole with the principal point at the image centre and the
vertical field of view ``fovy_deg`` (MuJoCo's camera model): with pixel centres at integers
from the top-left, ``f = (H / 2) / tan(fovy / 2)``, ``(cx, cy) = ((W - 1) / 2, (H - 1) / 2)``.

Pure geometry (numpy; :meth:`StereoRig.cameras` loads the compiled :class:`tabgrasp.Camera`):
perception and planning use it without the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["StereoRig", "gantry_pose", "look_at"]


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """T_world_camera (4, 4) of an OpenCV camera at ``eye`` looking at ``target``.

    Parameters
    ----------
    eye, target : array_like, shape (3,)
    up : array_like, shape (3,)
        World direction that appears up in the image (not parallel to the view direction).
    """
    eye, target, up = (np.asarray(v, dtype=float).reshape(3) for v in (eye, target, up))
    forward = target - eye
    norm = np.linalg.norm(forward)
    if not np.isfinite(norm) or norm == 0.0:
        raise ValueError("look_at: eye and target must be finite and distinct")
    forward /= norm
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:
        raise ValueError("look_at: up is parallel to the viewing direction")
    right /= np.linalg.norm(right)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([right, np.cross(forward, right), forward])
    T[:3, 3] = eye
    return T


def gantry_pose(target, distance: float = 0.2, offset=(0.0, 0.0)) -> np.ndarray:
    """Rig pose in front of the switch, axes meeting at ``target`` + (offset x, 0, offset z).

    The gantry only translates: the rig looks along +y (into the switch) and is moved in the
    x-z plane. ``offset`` shifts the rig sideways / up while it keeps looking straight in.

    Parameters
    ----------
    target : array_like, shape (3,)
        Point the rig is centred on (world).
    distance : float
        Along -y from the point where the axes meet to the rig (the working distance).
    offset : (float, float)
        (x, z) shift of the whole rig.

    Returns
    -------
    (4, 4) array
        T_world_rig.
    """
    target = np.asarray(target, dtype=float).reshape(3)
    centre = target + np.array([offset[0], 0.0, offset[1]])
    return look_at(centre - np.array([0.0, distance, 0.0]), centre)


@dataclass(frozen=True)
class StereoRig:
    """Two identical pinhole cameras on the gantry, axes meeting at ``convergence_deg``.

    Attributes
    ----------
    width, height : int
        Image size in pixels (640 x 480).
    fovy_deg : float
        Vertical field of view, 45 degrees (a typical 4-6 mm lens on a 1/3" sensor);
        0.35 mm per pixel at 0.2 m, so a 2 mm cable is about 6 px wide.
    convergence_deg : float
        Angle between the two optical axes (the paper's robot: 30 degrees).
    working_distance : float
        From the rig centre to the point where the axes meet, 0.2 m; the baseline is then
        2 * 0.2 * tan(15 deg) = 10.7 cm.
    """

    width: int = 640
    height: int = 480
    fovy_deg: float = 45.0
    convergence_deg: float = 30.0
    working_distance: float = 0.2

    def __post_init__(self) -> None:
        if not (16 <= self.width <= 4096 and 16 <= self.height <= 4096):
            raise ValueError("StereoRig: width and height must be in [16, 4096] pixels")
        if not 1.0 < self.fovy_deg < 170.0:
            raise ValueError("StereoRig: fovy_deg must be in (1, 170)")
        if not 0.0 <= self.convergence_deg < 90.0:
            raise ValueError("StereoRig: convergence_deg must be in [0, 90)")
        if not self.working_distance > 0.0:
            raise ValueError("StereoRig: working_distance must be positive")

    @property
    def baseline(self) -> float:
        half = np.radians(0.5 * self.convergence_deg)
        return 2.0 * self.working_distance * np.tan(half)

    @property
    def K(self) -> np.ndarray:
        """(3, 3) intrinsics shared by both cameras (see the module docstring)."""
        f = 0.5 * self.height / np.tan(np.radians(0.5 * self.fovy_deg))
        return np.array(
            [[f, 0.0, 0.5 * (self.width - 1)], [0.0, f, 0.5 * (self.height - 1)], [0, 0, 1.0]]
        )

    def camera_poses(self, T_world_rig) -> list[np.ndarray]:
        """T_world_camera (4, 4) of the left and right camera for a rig pose."""
        T_world_rig = np.asarray(T_world_rig, dtype=float)
        if T_world_rig.shape != (4, 4) or not np.isfinite(T_world_rig).all():
            raise ValueError("T_world_rig must be a finite (4, 4) array")
        half = np.radians(0.5 * self.convergence_deg)
        poses = []
        for side in (-1.0, 1.0):
            # The camera on the left (-x) turns right (+yaw about the rig's y axis) and v.v.
            angle = -side * half
            c, s = np.cos(angle), np.sin(angle)
            T_rig_camera = np.eye(4)
            T_rig_camera[:3, :3] = [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
            T_rig_camera[0, 3] = side * 0.5 * self.baseline
            poses.append(T_world_rig @ T_rig_camera)
        return poses

    def cameras(self, T_world_rig) -> list:
        """The two calibrated cameras (:class:`tabgrasp.Camera`) of a rig pose."""
        from .camera import Camera  # the compiled module is needed only here

        return [Camera(self.K, T, self.width, self.height) for T in self.camera_poses(T_world_rig)]
