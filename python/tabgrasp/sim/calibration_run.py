"""Calibration in simulation: capture boards and markers, calibrate, compare with the truth.

:func:`simulate_calibration` runs the robot's procedure (:func:`tabgrasp.calibration.
calibrate_rig`) on images of a :class:`CalibrationScene` and returns the rig file's content
with every error against the simulator's truth (:func:`calibration_errors`). The switch is
placed at a random pose near the nominal one, so finding it is not finding the identity.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..calibration import CalibratedCamera, ChArUcoBoard, RigCalibration, calibrate_rig
from ..calibration.procedure import CAMERA_NAMES
from ..calibration.solve import ideal_pixels
from ..camera import Camera
from ..rig import StereoRig, gantry_pose
from .calibration_scene import CalibrationScene, Lens, _pixel_grid

__all__ = [
    "board_poses",
    "calibration_errors",
    "simulate_calibration",
    "switch_gantry_poses",
    "true_rig",
]

# Where the gantry stands while the board is shown: above the switch, looking in (+y), so
# the background is empty and the board is the only thing in view.
BOARD_GANTRY_TARGET = (0.0, -0.05, 0.15)
# Board poses (rig frame): centre offsets across (x, y), m; tilt about x and y, degrees;
# depth offsets from the working distance, m. Wide enough that corners reach the image
# borders, where distortion is largest; measured on seeds 0-1 (docs/calibration.md).
SPREAD = (0.05, 0.04)
TILT = 40.0
DEPTH = (-0.05, 0.10)


def board_poses(seed: int, count: int, rig: StereoRig, T_world_rig: np.ndarray) -> list[np.ndarray]:
    """T_world_board (4, 4) of ``count`` board poses in front of the rig.

    Centred near where the optical axes meet (both cameras see most of the board), shifted
    by up to ``SPREAD`` across and ``DEPTH`` in depth, tilted by up to ``TILT`` degrees about
    both image axes and turned up to 15 degrees about the view: tilt is what separates focal
    length from distance.
    """
    rng = np.random.default_rng([seed, 281])
    centre_board = np.array([*ChArUcoBoard().size, 0.0]) * [0.5, 0.5, 0.0]
    poses = []
    for _ in range(count):
        tilt = np.radians(rng.uniform(-1, 1, 3) * [TILT, TILT, 15])
        R = Rotation.from_euler("xyz", tilt).as_matrix()
        centre = np.array(
            [
                rng.uniform(-SPREAD[0], SPREAD[0]),
                rng.uniform(-SPREAD[1], SPREAD[1]),
                rig.working_distance,
            ]
        )
        centre[2] += rng.uniform(*DEPTH)
        T_rig_board = np.eye(4)
        T_rig_board[:3, :3] = R
        T_rig_board[:3, 3] = centre - R @ centre_board
        poses.append(np.asarray(T_world_rig) @ T_rig_board)
    return poses


def switch_gantry_poses(markers_x=(-0.2305, 0.2305)) -> list[np.ndarray]:
    """T_world_rig (4, 4) of the gantry poses that look at the switch's ear markers: three
    per ear (centred, and shifted 1.5 cm left and right), at the working distance."""
    return [
        gantry_pose((x, 0.0, 0.0), distance=0.2, offset=(dx, 0.0))
        for x in markers_x
        for dx in (-0.015, 0.0, 0.015)
    ]


def random_switch_pose(seed: int) -> np.ndarray:
    """A switch pose near the nominal one: up to +-3 mm and +-0.5 degrees per axis."""
    rng = np.random.default_rng([seed, 282])
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rng.uniform(-0.5, 0.5, 3), degrees=True).as_matrix()
    T[:3, 3] = rng.uniform(-0.003, 0.003, 3)
    return T


def simulate_calibration(
    seed: int = 0,
    boards: int = 20,
    lens: Lens | None = None,
    rig: StereoRig | None = None,
    T_world_switch: np.ndarray | None = None,
) -> tuple[RigCalibration, dict]:
    """Render, calibrate and measure one rig.

    Parameters
    ----------
    seed : int
        Board poses, switch pose and sensor noise.
    boards : int
        Board poses shown (both cameras capture each).
    lens : Lens, optional
        The simulated optics; ``Lens.ideal()`` for a noiseless pinhole.
    rig : StereoRig, optional
    T_world_switch : (4, 4) array, optional
        The true switch pose (None: :func:`random_switch_pose` of ``seed``); the task scenes'
        switch stands at the identity.

    Returns
    -------
    rig : RigCalibration
        What ``tabgrasp calibrate`` writes.
    errors : dict
        :func:`calibration_errors`.
    """
    if boards < 3:
        raise ValueError(f"simulate_calibration: boards must be at least 3, got {boards}")
    if T_world_switch is None:
        T_world_switch = random_switch_pose(seed)
    scene = CalibrationScene(T_world_switch, rig=rig, lens=lens, seed=seed)
    try:
        T_board_rig = gantry_pose(BOARD_GANTRY_TARGET, distance=0.2)
        board_images = []
        for T_world_board in board_poses(seed, boards, scene.rig, T_board_rig):
            scene.place_board(T_world_board)
            board_images.append(scene.capture(T_board_rig))
        scene.hide_board()
        switch_images = [(T, scene.capture(T)) for T in switch_gantry_poses()]
    finally:
        scene.close()
    info = {"simulated": True, "seed": int(seed), "boards": int(boards)}
    calibrated = calibrate_rig(board_images, scene.board, switch_images, scene.markers, info)
    return calibrated, calibration_errors(calibrated, scene)


def true_rig(
    lens: Lens | None = None, rig: StereoRig | None = None, T_world_switch: np.ndarray | None = None
) -> RigCalibration:
    """The rig file a perfect calibration would write: the simulated cameras' own K,
    distortion and mounting, and the true switch pose (default: the task scenes' identity).

    For measuring what calibration error costs (``tabgrasp run --truth cameras``); every
    RMS is 0.
    """
    lens = Lens() if lens is None else lens
    rig = StereoRig() if rig is None else rig
    cameras = tuple(
        CalibratedCamera(
            name, lens.K(rig, side), np.array(lens.dist[side], float), rig.width, rig.height, T, 0.0
        )
        for side, (name, T) in enumerate(zip(CAMERA_NAMES, rig.camera_poses(np.eye(4))))
    )
    switch = np.eye(4) if T_world_switch is None else np.asarray(T_world_switch, dtype=float)
    return RigCalibration(cameras, 0.0, switch, 0.0, info={"simulated": True, "truth": True})


def calibration_errors(rig: RigCalibration, scene: CalibrationScene) -> dict:
    """Every calibrated quantity against the simulator's truth.

    Returns
    -------
    dict
        Per camera: reprojection RMS, focal and principal point errors (px), the estimated and
        applied distortion; the distortion error (largest and RMS, px, over the whole image,
        of the difference between the corrections the two models apply to a pixel) and the
        lens error (the same for where each model, K included, puts the pixel's ray, in
        true pixels); the camera's position (mm) and rotation (deg) in the rig frame. The
        pair: baseline (mm) and relative rotation (deg) errors, the stereo RMS. The switch:
        position (mm) and rotation (deg) errors, marker RMS (px). And
        ``projection_px``: the loaded pinhole Cameras against the true ones on points of the
        working volume (median, max).
    """
    true_T = scene.true_T_rig_camera()
    cameras = []
    for side, camera in enumerate(rig.cameras):
        K_true = scene.true_K(side)
        grid = _pixel_grid(camera.width, camera.height, step=4)
        # Both models' ideal rays through the same captured pixel, compared in true pixels.
        est = ideal_pixels(grid, camera.K, camera.dist)
        est = (est - camera.K[:2, 2]) / np.diag(camera.K)[:2] * np.diag(K_true)[:2] + K_true[:2, 2]
        true = ideal_pixels(grid, K_true, scene.lens.dist[side])
        lens_error = np.linalg.norm(est - true, axis=1)
        # The distortion alone: the correction each model applies to a pixel, compared.
        correction = ideal_pixels(grid, camera.K, camera.dist) - grid
        dist_error = np.linalg.norm(correction - (true - grid), axis=1)
        cameras.append(
            {
                "name": camera.name,
                "rms_px": camera.rms_px,
                "fx_error_px": camera.K[0, 0] - K_true[0, 0],
                "fy_error_px": camera.K[1, 1] - K_true[1, 1],
                "cx_error_px": camera.K[0, 2] - K_true[0, 2],
                "cy_error_px": camera.K[1, 2] - K_true[1, 2],
                "dist": camera.dist.tolist(),
                "dist_true": list(scene.lens.dist[side]),
                "lens_error_max_px": float(lens_error.max()),
                "lens_error_rms_px": float(np.sqrt(np.mean(lens_error**2))),
                "distortion_error_max_px": float(dist_error.max()),
                "distortion_error_rms_px": float(np.sqrt(np.mean(dist_error**2))),
                "position_error_mm": 1e3 * _distance(camera.T_rig_camera, true_T[side]),
                "rotation_error_deg": _angle(camera.T_rig_camera, true_T[side]),
            }
        )
    est_lr = np.linalg.inv(rig.cameras[0].T_rig_camera) @ rig.cameras[1].T_rig_camera
    true_lr = np.linalg.inv(true_T[0]) @ true_T[1]
    baseline_true = float(np.linalg.norm(true_lr[:3, 3]))
    errors = {
        "cameras": cameras,
        "stereo_rms_px": rig.stereo_rms_px,
        "baseline_mm": 1e3 * rig.baseline,
        "baseline_true_mm": 1e3 * baseline_true,
        "baseline_error_mm": 1e3 * (rig.baseline - baseline_true),
        "relative_rotation_error_deg": _angle(est_lr, true_lr),
        "projection_px": _projection_check(rig, scene),
    }
    if rig.T_world_switch is not None:
        errors.update(
            switch_rms_px=rig.switch_rms_px,
            switch_position_error_mm=1e3 * _distance(rig.T_world_switch, scene.T_world_switch),
            switch_rotation_error_deg=_angle(rig.T_world_switch, scene.T_world_switch),
        )
    return errors


def _projection_check(rig: RigCalibration, scene: CalibrationScene) -> dict:
    """Pixels of points in front of the switch (the cables' and tabs' volume) through the
    loaded Cameras and through the true pinholes, at a gantry pose in front of the switch."""
    rng = np.random.default_rng(0)
    points = rng.uniform([-0.04, -0.06, -0.02], [0.04, 0.0, 0.02], size=(500, 3))
    T_world_rig = gantry_pose((0.0, 0.0, 0.0), distance=0.2)
    loaded = rig.pinhole_cameras(T_world_rig)
    true = [
        Camera(scene.true_K(side), T, scene.rig.width, scene.rig.height)
        for side, T in enumerate(scene.rig.camera_poses(T_world_rig))
    ]
    error = np.concatenate(
        [
            np.linalg.norm(a.project(points) - b.project(points), axis=1)
            for a, b in zip(loaded, true)
        ]
    )
    return {"median": float(np.median(error)), "max": float(error.max())}


def _distance(A: np.ndarray, B: np.ndarray) -> float:
    return float(np.linalg.norm(A[:3, 3] - B[:3, 3]))


def _angle(A: np.ndarray, B: np.ndarray) -> float:
    return float(np.degrees(Rotation.from_matrix(A[:3, :3].T @ B[:3, :3]).magnitude()))
