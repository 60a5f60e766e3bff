"""Offscreen rendering of a scene from the robot's gantry cameras (RGB, depth, segmentation).

The gantry carries a stereo pair whose optical axes meet at ``convergence_deg`` (30 degrees,
the robot of the paper) at ``working_distance`` in front of the rig. A rig pose is
``T_world_rig`` (4 x 4) in the OpenCV convention of DESIGN.md section 3: the rig's z axis
points from the midpoint between the cameras to where the axes meet, x from the left to the
right camera, y down.

MuJoCo cameras look along their -z axis with y up; OpenCV cameras look along +z with y down,
so ``R_mujoco = R_opencv @ diag(1, -1, -1)``. MuJoCo's ``fovy`` is the vertical field of view
of a pinhole whose principal point is the image centre; with pixel centres at integers from
the top-left (our convention) that is ``f = (H / 2) / tan(fovy / 2)``,
``(cx, cy) = ((W - 1) / 2, (H - 1) / 2)`` (checked by a test against the segmentation).

Rendering needs an OpenGL context: ``MUJOCO_GL=egl`` (Mesa's llvmpipe on a CPU machine, the
default chosen here when nothing is set) or ``MUJOCO_GL=osmesa`` (Debian's libosmesa6).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = [
    "Appearance",
    "StereoRig",
    "View",
    "look_at",
    "random_appearance",
    "gantry_pose",
    "has_rendered",
    "new_renderer",
]

_renderers_made = 0  # by new_renderer, in this process

# Fiber jacket colours (TIA-598): OS2 yellow, OM1/OM2 orange, OM3/OM4 aqua, OM4 violet,
# OM5 lime; plus black, blue and white patch cords, common in data centres.
FIBER_COLORS = {
    "yellow": (0.95, 0.80, 0.10),
    "orange": (0.95, 0.45, 0.10),
    "aqua": (0.20, 0.80, 0.85),
    "violet": (0.60, 0.30, 0.75),
    "lime": (0.55, 0.85, 0.20),
    "black": (0.05, 0.05, 0.05),
    "blue": (0.10, 0.30, 0.85),
    "white": (0.90, 0.90, 0.88),
}
# Pull tab colours (DESIGN.md table): black, blue, beige, purple.
TAB_COLORS = {
    "black": (0.06, 0.06, 0.06),
    "blue": (0.10, 0.25, 0.80),
    "beige": (0.85, 0.78, 0.60),
    "purple": (0.50, 0.20, 0.65),
}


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
        from ..camera import Camera  # the compiled module is needed only here

        return [Camera(self.K, T, self.width, self.height) for T in self.camera_poses(T_world_rig)]


@dataclass(frozen=True)
class Appearance:
    """Colours and lighting of a render (never affects physics).

    Attributes
    ----------
    cable_rgb : (n_cables, 3) array or None
        Jacket colour per cable; None keeps the scene's colours.
    tab_rgb : (n_cables, 3) array or None
        Pull tab colour per transceiver (the target's too, unless ``keep_target_red``).
    keep_target_red : bool
        The protocol's red target tab (DESIGN.md section 4).
    panel_rgb : (3,) array or None
    light_dir : (3,) array or None
        Direction of the scene light.
    light_diffuse, ambient : float
        Light intensities (0..1).
    """

    cable_rgb: np.ndarray | None = None
    tab_rgb: np.ndarray | None = None
    keep_target_red: bool = True
    panel_rgb: np.ndarray | None = None
    light_dir: np.ndarray | None = None
    light_diffuse: float = 0.7
    ambient: float = 0.1


def random_appearance(seed: int, n_cables: int, keep_target_red: bool = True) -> Appearance:
    """Fiber and tab colours from the usual palettes, a dark panel and a random light.

    Parameters
    ----------
    seed : int
        The same seed gives the same appearance.
    n_cables : int
        Number of cables (and tabs) in the scene.
    """
    if not isinstance(n_cables, (int, np.integer)) or n_cables < 1:
        raise ValueError("random_appearance: n_cables must be a positive int")
    rng = np.random.default_rng([seed, 4])
    fibers = np.array(list(FIBER_COLORS.values()))
    tabs = np.array(list(TAB_COLORS.values()))
    jitter = lambda rgb: np.clip(rgb * rng.uniform(0.85, 1.15, rgb.shape), 0.0, 1.0)  # noqa: E731
    cable_rgb = jitter(fibers[rng.integers(len(fibers), size=n_cables)])
    tab_rgb = jitter(tabs[rng.integers(len(tabs), size=n_cables)])
    grey = rng.uniform(0.08, 0.35)
    panel_rgb = np.clip(grey + rng.normal(0.0, 0.02, 3), 0.0, 1.0)
    light_dir = np.array([rng.uniform(-0.5, 0.5), 1.0, rng.uniform(-1.0, 0.2)])
    return Appearance(
        cable_rgb=cable_rgb,
        tab_rgb=tab_rgb,
        keep_target_red=keep_target_red,
        panel_rgb=panel_rgb,
        light_dir=light_dir / np.linalg.norm(light_dir),
        light_diffuse=float(rng.uniform(0.4, 0.9)),
        ambient=float(rng.uniform(0.05, 0.3)),
    )


@dataclass
class View:
    """One rendered camera view.

    Attributes
    ----------
    camera : tabgrasp.Camera
    rgb : (H, W, 3) uint8 array
    depth : (H, W) float32 array
        Distance along the optical axis (camera z) in metres; 0 where nothing was hit.
    geom_ids : (H, W) int32 array
        MuJoCo geom id per pixel, -1 for background.
    cable_ids : (H, W) int16 array
        Cable index per pixel (boots included), -1 elsewhere.
    tab_ids : (H, W) int16 array
        Transceiver index of the pull tab seen in a pixel, -1 elsewhere.
    """

    camera: object
    rgb: np.ndarray
    depth: np.ndarray
    geom_ids: np.ndarray
    cable_ids: np.ndarray
    tab_ids: np.ndarray

    @property
    def cable_mask(self) -> np.ndarray:
        """(H, W) bool ground-truth mask of every cable."""
        return self.cable_ids >= 0


def mujoco_camera_quat(R_world_opencv: np.ndarray) -> np.ndarray:
    """MuJoCo camera quaternion (w, x, y, z) for an OpenCV camera orientation."""
    R = np.asarray(R_world_opencv) @ np.diag([1.0, -1.0, -1.0])
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R).ravel())
    return quat


def new_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """A MuJoCo offscreen renderer, counted for :func:`has_rendered`."""
    global _renderers_made
    renderer = mujoco.Renderer(model, height, width)
    _renderers_made += 1
    return renderer


def has_rendered() -> bool:
    """Whether this process has opened an OpenGL context: a renderer made by
    :func:`new_renderer` (as every tabgrasp render is), or an EGL display MuJoCo opened. An
    OSMesa or GLFW context opened some other way is not seen.

    A child forked from such a process inherits the context without the driver threads
    behind it (Mesa's llvmpipe rasterisers), and its first render hangs: process pools must
    then start fresh interpreters instead.
    """
    egl = sys.modules.get("mujoco.egl")
    return _renderers_made > 0 or getattr(egl, "EGL_DISPLAY", None) is not None
