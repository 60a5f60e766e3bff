"""Offscreen rendering of a scene from the robot's gantry cameras (RGB, depth, segmentation).

The rig geometry (poses, intrinsics) is :mod:`tabgrasp.rig`. MuJoCo cameras look along their
-z axis with y up; OpenCV cameras look along +z with y down, so
``R_mujoco = R_opencv @ diag(1, -1, -1)``; MuJoCo's ``fovy`` camera is the rig's pinhole
(checked by a test against the segmentation).

Rendering needs an OpenGL context: ``MUJOCO_GL=egl`` (Mesa's llvmpipe on a CPU machine, the
default chosen here when nothing is set) or ``MUJOCO_GL=osmesa`` (Debian's libosmesa6).
"""

from __future__ import annotations

import atexit
import weakref
from dataclasses import dataclass

import mujoco
import numpy as np

from .._runtime import keep_triton_out_after_mesa_llvm, note_renderer_made
from ..rig import StereoRig

keep_triton_out_after_mesa_llvm()  # MUJOCO_GL=osmesa maps Mesa's LLVM on import (_runtime, 2)

__all__ = [
    "Appearance",
    "GRIPPER_GROUP",
    "OFFSCREEN_SIZE",
    "RIG_CAMERA_NAMES",
    "SceneRendering",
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

RIG_CAMERA_NAMES = ("rig_left", "rig_right")
GRIPPER_GROUP = 3  # geom group of the gripper, hidden in perception renders
OFFSCREEN_SIZE = (1280, 960)  # largest render (width, height) the model allows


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
    keep_triton_out_after_mesa_llvm()  # EGL maps Mesa's LLVM at its first context
    _open_renderers.add(renderer)
    return renderer


# Renderers still open at exit are closed while their GL modules still exist: under OSMesa a
# renderer's __del__ at interpreter teardown finds PyOpenGL's module gone and prints a trace.
_open_renderers: weakref.WeakSet = weakref.WeakSet()


@atexit.register
def _close_open_renderers() -> None:
    for renderer in list(_open_renderers):
        renderer.close()


class SceneRendering:
    """Rendering of :class:`tabgrasp.sim.Scene` (mixed into it: it reads the scene's model,
    data and geom tables)."""

    # ------------------------------------------------------------------ rendering
    def render(
        self,
        pose: np.ndarray,
        rig: StereoRig | None = None,
        appearance: Appearance | None = None,
        show_gripper: bool = False,
    ) -> list[View]:
        """Render both gantry cameras at a rig pose, offscreen on the CPU.

        Parameters
        ----------
        pose : (4, 4) array
            T_world_rig (see :func:`tabgrasp.rig.gantry_pose`).
        rig : StereoRig, optional
            Camera geometry and image size; defaults to ``StereoRig()``.
        appearance : Appearance, optional
            Colours and light for this render; None renders the protocol's colours.
        show_gripper : bool
            The gripper is hidden by default: the robot looks before it reaches in.

        Returns
        -------
        list of View
            Left and right camera: RGB, depth, geom / cable / tab ids and the Camera.
        """
        rig = StereoRig() if rig is None else rig
        if not isinstance(rig, StereoRig):
            raise ValueError("rig must be a StereoRig")
        width, height = OFFSCREEN_SIZE
        if rig.width > width or rig.height > height:
            raise ValueError(f"rig images must be at most {width} x {height} pixels")
        cameras = rig.cameras(pose)  # validates the pose
        self._apply_appearance(Appearance() if appearance is None else appearance)
        renderer = self._renderer(rig.width, rig.height)
        option = mujoco.MjvOption()
        option.geomgroup[GRIPPER_GROUP] = 1 if show_gripper else 0
        views = []
        for name, camera in zip(RIG_CAMERA_NAMES, cameras):
            camera_id = self.model.camera(name).id
            self.model.cam_pos[camera_id] = camera.center
            self.model.cam_quat[camera_id] = mujoco_camera_quat(camera.T_world_camera[:3, :3])
            self.model.cam_fovy[camera_id] = rig.fovy_deg
            mujoco.mj_camlight(self.model, self.data)
            views.append(self._render_view(renderer, camera_id, option, camera))
        return views

    def _renderer(self, width: int, height: int) -> mujoco.Renderer:
        cached = getattr(self, "_cached_renderer", None)
        if cached is not None and (cached.width, cached.height) == (width, height):
            return cached
        if cached is not None:
            cached.close()
        self._cached_renderer = new_renderer(self.model, height, width)
        return self._cached_renderer

    def _render_view(self, renderer, camera_id: int, option, camera) -> View:
        renderer.update_scene(self.data, camera=camera_id, scene_option=option)
        rgb = renderer.render().copy()
        renderer.enable_depth_rendering()
        depth = renderer.render().astype(np.float32)
        renderer.disable_depth_rendering()
        renderer.enable_segmentation_rendering()
        segmentation = renderer.render()
        renderer.disable_segmentation_rendering()
        is_geom = segmentation[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
        geom_ids = np.where(is_geom, segmentation[..., 0], -1).astype(np.int32)
        depth[geom_ids < 0] = 0.0
        lookup = np.append(self._geom_cable, -1).astype(np.int16)  # index -1 -> -1
        tab_lookup = np.append(self._geom_tab, -1).astype(np.int16)
        return View(
            camera=camera,
            rgb=rgb,
            depth=depth,
            geom_ids=geom_ids,
            cable_ids=lookup[geom_ids],
            tab_ids=tab_lookup[geom_ids],
        )

    def _apply_appearance(self, appearance: Appearance) -> None:
        model = self.model
        if not hasattr(self, "_default_rgba"):
            self._default_rgba = model.geom_rgba.copy()
            self._default_light = (
                model.light_dir.copy(),
                model.light_diffuse.copy(),
                model.vis.headlight.ambient.copy(),
            )
        model.geom_rgba[:] = self._default_rgba
        model.light_dir[:], model.light_diffuse[:], model.vis.headlight.ambient[:] = (
            a.copy() for a in self._default_light
        )
        n = self.n_cables
        for name, colours, ids in (
            ("cable_rgb", appearance.cable_rgb, self._geom_cable),
            ("tab_rgb", appearance.tab_rgb, self._geom_tab),
        ):
            if colours is None:
                continue
            colours = np.asarray(colours, dtype=float)
            if colours.shape != (n, 3):
                raise ValueError(f"appearance.{name} must have shape ({n}, 3)")
            for geom_id in np.flatnonzero(ids >= 0):
                if (
                    name == "tab_rgb"
                    and appearance.keep_target_red
                    and (ids[geom_id] == self.target_cable)
                ):
                    continue
                model.geom_rgba[geom_id, :3] = colours[ids[geom_id]]
        if appearance.panel_rgb is not None:
            model.geom_rgba[model.geom("panel").id, :3] = appearance.panel_rgb
        if appearance.light_dir is not None:
            model.light_dir[0] = appearance.light_dir
            model.light_diffuse[0] = appearance.light_diffuse
            model.vis.headlight.ambient[:] = appearance.ambient
