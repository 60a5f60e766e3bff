"""A calibration scene: the ChArUco board and the switch's ArUco markers seen through a real lens.

MuJoCo renders pinholes. A real lens is added after the render: each captured pixel looks up
where the ideal pinhole would have seen its ray (``cv2.undistortPointsIter`` of the captured
grid through the true K and distortion) and samples the pinhole render there (``cv2.remap``),
then sensor noise is added. The pinhole render is made larger than the image, with the same
focal length, so that barrel distortion's corners still find pixels, and it is shifted so
the principal point need not sit at the image centre.

The board is a textured plane moved between captures; the switch is a dark 19" face (rack
ears included) with port openings and the markers of
:class:`tabgrasp.calibration.SwitchMarkers` on its ears, placed at a true pose near the
nominal one (the world frame), which calibration must find.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from ..calibration import ChArUcoBoard, SwitchMarkers
from ..calibration.solve import ideal_pixels
from ..rig import StereoRig
from .render import RIG_CAMERA_NAMES, mujoco_camera_quat, new_renderer

__all__ = ["CalibrationScene", "Lens", "apply_lens", "lens_map", "lens_render_size"]

_PIXELS_PER_METRE = 8000  # board and marker prints: 8 texture pixels per mm, ~3 per image pixel
_PLANE = mujoco.mjtGeom.mjGEOM_PLANE


@dataclass(frozen=True)
class Lens:
    """The simulated cameras' optics and sensor, shared by both cameras unless noted.

    Attributes
    ----------
    dist : ((5,), (5,)) tuple
        OpenCV ``(k1, k2, p1, p2, k3)`` of the left and right lens: mild barrel distortion
        (about 6 px at the image corners) and a slight decentring, different per camera.
    principal_offset : ((2,), (2,)) tuple
        Principal point minus the image centre, px, per camera.
    noise_std : float
        Gaussian sensor noise, grey levels (0-255), independent per pixel and channel.
    """

    dist: tuple = ((-0.06, 0.03, 4e-4, -3e-4, 0.0), (-0.05, 0.02, -3e-4, 2e-4, 0.0))
    principal_offset: tuple = ((3.2, -2.1), (-2.4, 1.7))
    noise_std: float = 2.0

    @classmethod
    def ideal(cls) -> Lens:
        """A noiseless pinhole with the principal point at the image centre."""
        zero = (0.0, 0.0, 0.0, 0.0, 0.0)
        return cls(dist=(zero, zero), principal_offset=((0.0, 0.0), (0.0, 0.0)), noise_std=0.0)

    def K(self, rig: StereoRig, side: int) -> np.ndarray:
        """(3, 3) true intrinsics of camera ``side`` (0 left, 1 right), px."""
        K = rig.K.copy()
        K[:2, 2] += self.principal_offset[side]
        return K


class CalibrationScene:
    """Board and switch in one MuJoCo model, rendered by the gantry's two cameras.

    Parameters
    ----------
    T_world_switch : (4, 4) array
        True switch pose.
    rig : StereoRig, optional
    lens : Lens, optional
    board : ChArUcoBoard, optional
    markers : SwitchMarkers, optional
    seed : int
        Seeds the sensor noise.
    """

    def __init__(
        self,
        T_world_switch: np.ndarray,
        rig: StereoRig | None = None,
        lens: Lens | None = None,
        board: ChArUcoBoard | None = None,
        markers: SwitchMarkers | None = None,
        seed: int = 0,
    ) -> None:
        self.rig = StereoRig() if rig is None else rig
        self.lens = Lens() if lens is None else lens
        self.board = ChArUcoBoard() if board is None else board
        self.markers = SwitchMarkers() if markers is None else markers
        self.T_world_switch = np.asarray(T_world_switch, dtype=float)
        self._rng = np.random.default_rng([seed, 28])
        self._margin = 0.5 * self.board.square_length  # white margin round the chessboard, m
        self.model = self._build().compile()
        self.data = mujoco.MjData(self.model)
        self._board_body = self.model.body("board_holder").mocapid[0]
        self._size = lens_render_size(self.rig, self.lens)
        self._maps = [lens_map(self.rig, self.lens, side, self._size) for side in (0, 1)]
        self._renderer = None
        self.hide_board()

    # ------------------------------------------------------------------ truth
    def true_K(self, side: int) -> np.ndarray:
        return self.lens.K(self.rig, side)

    def true_T_rig_camera(self) -> list[np.ndarray]:
        return self.rig.camera_poses(np.eye(4))

    # ------------------------------------------------------------------ placing the board
    def place_board(self, T_world_board: np.ndarray) -> None:
        """Put the board's frame (:mod:`tabgrasp.calibration.board`) at a world pose."""
        width, height = self.board.size
        T_board_geom = np.eye(4)
        T_board_geom[:3, :3] = np.diag([1.0, -1.0, -1.0])  # the plane's +z faces the viewer
        T_board_geom[:3, 3] = [0.5 * width, 0.5 * height, 0.0]
        T = np.asarray(T_world_board, dtype=float) @ T_board_geom
        self.data.mocap_pos[self._board_body] = T[:3, 3]
        self.data.mocap_quat[self._board_body] = _quat(T[:3, :3])

    def hide_board(self) -> None:
        self.data.mocap_pos[self._board_body] = [0.0, 50.0, 0.0]  # far behind the switch

    # ------------------------------------------------------------------ capturing
    def capture(self, T_world_rig: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) (H, W, 3) uint8 images through the lens at a gantry pose."""
        rig = self.rig
        render_w, render_h, _ = self._size
        fovy = np.degrees(2.0 * np.arctan(0.5 * render_h / rig.K[0, 0]))
        if self._renderer is None:
            self._renderer = new_renderer(self.model, render_h, render_w)
        images = []
        for side, T in enumerate(rig.camera_poses(T_world_rig)):
            camera = self.model.camera(RIG_CAMERA_NAMES[side]).id
            self.model.cam_pos[camera] = T[:3, 3]
            self.model.cam_quat[camera] = mujoco_camera_quat(T[:3, :3])
            self.model.cam_fovy[camera] = fovy
            mujoco.mj_kinematics(self.model, self.data)
            mujoco.mj_camlight(self.model, self.data)
            self._renderer.update_scene(self.data, camera=camera)
            pinhole = self._renderer.render()
            images.append(apply_lens(pinhole, self._maps[side], self.lens.noise_std, self._rng))
        return images[0], images[1]

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ internals
    def _build(self) -> mujoco.MjSpec:
        spec = mujoco.MjSpec()
        spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 960
        spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
        spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
        world = spec.worldbody
        for name in RIG_CAMERA_NAMES:
            world.add_camera(name=name, pos=[0, -0.3, 0], fovy=self.rig.fovy_deg)
        world.add_light(pos=[0.0, -1.0, 0.5], dir=[0.0, 1.0, -0.5], diffuse=[0.2, 0.2, 0.2])
        board_image = self.board.image(_PIXELS_PER_METRE, self._margin / self.board.square_length)
        width, height = self.board.size
        _texture(spec, "board", board_image)
        # A mocap body: its pose is data, set between captures without recompiling.
        holder = world.add_body(name="board_holder", mocap=True)
        holder.add_geom(
            name="board",
            type=_PLANE,
            size=[0.5 * width + self._margin, 0.5 * height + self._margin, 0.01],
            material="board",
            contype=0,
            conaffinity=0,
        )
        self._add_switch(spec)
        return spec

    def _add_switch(self, spec: mujoco.MjSpec) -> None:
        T = self.T_world_switch
        switch = spec.worldbody.add_body(name="switch", pos=T[:3, 3], quat=_quat(T[:3, :3]))
        box = dict(type=mujoco.mjtGeom.mjGEOM_BOX, contype=0, conaffinity=0)
        # The face 0.3 mm behind the markers (no z-fighting); 482.6 mm with ears, 1U high.
        switch.add_geom(
            size=[0.2413, 0.002, 0.0222], pos=[0, 0.0023, 0], rgba=[0.2, 0.2, 0.22, 1], **box
        )
        for row_z in (-0.007, 0.007):
            for column in range(18):
                x = (column - 8.5) * 0.021
                switch.add_geom(
                    size=[0.0097, 0.0002, 0.0048],
                    pos=[x, 0.0001, row_z],
                    rgba=[0.04, 0.04, 0.04, 1],
                    **box,
                )
        markers = self.markers
        quiet = 0.0025  # white border round each marker, m
        side_px = round(markers.marker_length * _PIXELS_PER_METRE)
        quiet_px = round(quiet * _PIXELS_PER_METRE)
        # The plane's x is the face's x, its y the face's z (up), its +z the face's -y.
        facing = _quat(np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]))
        for marker_id, (x, z) in zip(markers.ids, markers.centres):
            image = cv2.copyMakeBorder(
                markers.image(marker_id, side_px), *(quiet_px,) * 4, cv2.BORDER_CONSTANT, value=255
            )
            _texture(spec, f"marker{marker_id}", image)
            half = 0.5 * markers.marker_length + quiet
            switch.add_geom(
                type=_PLANE,
                size=[half, half, 0.01],
                pos=[x, 0.0, z],
                quat=facing,
                material=f"marker{marker_id}",
                contype=0,
                conaffinity=0,
            )


def lens_render_size(rig: StereoRig, lens: Lens) -> tuple[int, int, int]:
    """(width, height, margin) px of the pinhole render a lensed image is sampled from: the
    image plus a border wide enough for the distortion and the principal point offsets."""
    reach = 0.0
    for side in (0, 1):
        grid = _pixel_grid(rig.width, rig.height, step=8)
        ideal = ideal_pixels(grid, lens.K(rig, side), lens.dist[side])
        centred = np.abs(ideal - lens.K(rig, side)[:2, 2])
        reach = max(reach, np.max(centred - [0.5 * rig.width, 0.5 * rig.height]))
    margin = int(np.ceil(max(reach, 0.0))) + 4
    return rig.width + 2 * margin, rig.height + 2 * margin, margin


def lens_map(
    rig: StereoRig, lens: Lens, side: int, size: tuple[int, int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """``cv2.remap`` maps, (H, W) float32 each, from the captured image of camera ``side`` to
    the pinhole render of ``size`` (:func:`lens_render_size`, principal point at its centre)."""
    render_w, render_h, _ = size
    grid = _pixel_grid(rig.width, rig.height)
    K = lens.K(rig, side)
    ideal = ideal_pixels(grid, K, lens.dist[side])
    # The render's principal point is its centre; the ideal pixel is relative to the true K.
    shift = np.array([0.5 * (render_w - 1), 0.5 * (render_h - 1)]) - K[:2, 2]
    source = (ideal + shift).reshape(rig.height, rig.width, 2).astype(np.float32)
    return np.ascontiguousarray(source[..., 0]), np.ascontiguousarray(source[..., 1])


def apply_lens(
    pinhole: np.ndarray, maps: tuple[np.ndarray, np.ndarray], noise_std: float, rng
) -> np.ndarray:
    """The captured (H, W, 3) uint8 image: the pinhole render sampled through the lens
    ``maps`` (:func:`lens_map`), plus Gaussian noise of ``noise_std`` grey levels."""
    image = cv2.remap(pinhole, maps[0], maps[1], cv2.INTER_LINEAR, cv2.BORDER_REPLICATE)
    if noise_std > 0:
        noise = rng.normal(0.0, noise_std, image.shape)
        image = np.clip(image + noise, 0, 255).astype(np.uint8)
    return image


def _texture(spec: mujoco.MjSpec, name: str, grey: np.ndarray) -> None:
    """A 2D texture and its matte material from an (H, W) uint8 print (row 0 at the plane's +y
    edge, column 0 at its -x edge: MuJoCo's 2D texture on a plane)."""
    height, width = grey.shape
    texture = spec.add_texture(
        name=name, type=mujoco.mjtTexture.mjTEXTURE_2D, width=width, height=height, nchannel=3
    )
    texture.data = np.repeat(grey[:, :, None], 3, axis=2).tobytes()
    material = spec.add_material(name=name, texrepeat=[1, 1], texuniform=False, specular=0.0)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = name


def _quat(R: np.ndarray) -> np.ndarray:
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R, dtype=float).ravel())
    return quat


def _pixel_grid(width: int, height: int, step: int = 1) -> np.ndarray:
    u, v = np.meshgrid(np.arange(0, width, step), np.arange(0, height, step))
    return np.column_stack([u.ravel(), v.ravel()]).astype(np.float64)
