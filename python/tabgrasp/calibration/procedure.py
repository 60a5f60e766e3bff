"""The whole rig calibration from captured images, as the robot runs it.

1. Board phase: the ChArUco board at many poses in front of the rig, both cameras capture
   each pose. Intrinsics per camera from every image that shows the board; the stereo pair
   from the poses both cameras saw.
2. Switch phase: the gantry moves to poses in front of the switch's markers and both cameras
   capture; with the gantry's reported pose and the calibrated cameras, the markers give the
   switch pose.

Images in, :class:`RigCalibration` out; nothing here knows where the images came from.
"""

from __future__ import annotations

import cv2
import numpy as np

from .board import BoardDetection, ChArUcoBoard, detect_board
from .markers import MarkerView, SwitchMarkers, detect_markers, estimate_switch_pose
from .rigfile import CalibratedCamera, RigCalibration
from .solve import calibrate_intrinsics, calibrate_stereo, rig_frame

__all__ = ["calibrate_rig"]

CAMERA_NAMES = ("left", "right")


def calibrate_rig(
    board_images: list[tuple[np.ndarray, np.ndarray]],
    board: ChArUcoBoard,
    switch_images: list[tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]] = (),
    markers: SwitchMarkers | None = None,
    info: dict | None = None,
) -> RigCalibration:
    """Calibrate the stereo rig and, if switch images are given, the switch pose.

    Parameters
    ----------
    board_images : list of (left, right) images
        (H, W, 3) or (H, W) uint8 each, one pair per board pose. A pose where a camera does
        not find the board is skipped for that camera (and for the stereo pair).
    board : ChArUcoBoard
    switch_images : list of (T_world_rig, (left, right))
        Gantry pose (4, 4), m, and the pair captured there.
    markers : SwitchMarkers, optional
        Required when ``switch_images`` is given.
    info : dict, optional
        Provenance stored in the rig file.

    Returns
    -------
    RigCalibration

    Raises
    ------
    ValueError
        Images of different sizes, the board found in fewer than 3 images of a camera, too
        few shared views, or switch images without markers.
    """
    if len(board_images) == 0:
        raise ValueError("calibrate_rig: no board images")
    height, width = np.asarray(board_images[0][0]).shape[:2]
    detections: list[list[BoardDetection | None]] = [[], []]
    for pair in board_images:
        if len(pair) != 2:
            raise ValueError("calibrate_rig: board_images must be (left, right) pairs")
        for side, image in enumerate(pair):
            if np.asarray(image).shape[:2] != (height, width):
                raise ValueError("calibrate_rig: every image must have the same size")
            detections[side].append(_try_detect(image, board))
    intrinsics = []
    for side, found in enumerate(detections):
        seen = [d for d in found if d is not None]
        if len(seen) < 3:
            raise ValueError(
                f"calibrate_rig: the board was found in {len(seen)} of {len(found)} "
                f"{CAMERA_NAMES[side]} images, need at least 3"
            )
        intrinsics.append(calibrate_intrinsics(seen, width, height))
    pairs = [(a, b) for a, b in zip(*detections) if a is not None and b is not None]
    stereo = calibrate_stereo(pairs, *intrinsics)
    T_rig_cameras = rig_frame(stereo.T_left_right)
    cameras = tuple(
        CalibratedCamera(name, c.K, c.dist, c.width, c.height, T, c.rms_px)
        for name, c, T in zip(CAMERA_NAMES, intrinsics, T_rig_cameras)
    )
    rig = RigCalibration(cameras, stereo.rms_px, None, None, cv2.__version__, dict(info or {}))
    rig.info.update(board_views=[c.views for c in intrinsics], stereo_views=stereo.views)
    if len(switch_images) == 0:
        return rig
    if markers is None:
        raise ValueError("calibrate_rig: switch_images need the switch's markers")
    pose = estimate_switch_pose(_marker_views(rig, switch_images, markers))
    rig.info.update(switch_views=pose.views, switch_corners=pose.corners)
    return RigCalibration(
        cameras, stereo.rms_px, pose.T_world_switch, pose.rms_px, cv2.__version__, rig.info
    )


def _try_detect(image: np.ndarray, board: ChArUcoBoard) -> BoardDetection | None:
    try:
        return detect_board(image, board)
    except ValueError as error:
        if "board corners" not in str(error):
            raise  # a bad image, not a missed board
        return None


def _marker_views(rig: RigCalibration, switch_images, markers: SwitchMarkers) -> list[MarkerView]:
    views = []
    for T_world_rig, pair in switch_images:
        for camera, T_world_camera, image in zip(rig.cameras, rig.camera_poses(T_world_rig), pair):
            objects, pixels = detect_markers(image, markers)
            views.append(MarkerView(T_world_camera, camera.K, camera.dist, objects, pixels))
    return views
