"""Offscreen rendering of a scene from the robot's gantry cameras (RGB, depth, segmentation).

The rig geometry (poses, intrinsics) is :mod:`tabgrasp.rig`. MuJoCo cameras look along their
-z axis with y up; OpenCV cameras look along +z with y down, so
``R_mujoco = R_opencv @ diag(1, -1, -1)``; MuJoCo's ``fovy`` camera is the rig's pinhole
(checked by a test against the segmentation).

Rendering needs an OpenGL context: ``MUJOCO_GL=egl`` (Mesa's llvmpipe on a CPU machine, the
default chosen here when nothing is set) or ``MUJOCO_GL=osmesa`` (Debian's libosmesa6).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .._runtime import note_renderer_made

__all__ = [
    "Appearance",
    "TAB_COLORS",
    "View",
    "mujoco_camera_quat",
    "new_renderer",
    "random_appearance",
]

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
# Pull tab colours (docs/design.md): black, blue, beige, purple.
TAB_COLORS = {
    "black": (0.06, 0.06, 0.06),
    "blue": (0.10, 0.25, 0.80),
    "beige": (0.85, 0.78, 0.60),
    "purple": (0.50, 0.20, 0.65),
}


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
        The protocol's red target tab (docs/design.md).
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
    """A MuJoCo offscreen renderer, counted for :func:`tabgrasp._runtime.has_rendered`."""
    renderer = mujoco.Renderer(model, height, width)
    note_renderer_made()
    return renderer
