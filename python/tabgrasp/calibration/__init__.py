"""Rig calibration with OpenCV: ChArUco boards for the cameras, ArUco markers for the switch.

Pure OpenCV and numpy (the simulator renders the images elsewhere, :mod:`tabgrasp.sim`), so a
robot runs it on its own captures. The result is a rig file (``docs/calibration.md``) that
perception loads as :class:`tabgrasp.Camera` objects::

    from tabgrasp.calibration import load_rig
    rig = load_rig("rig.json")
    left, right = rig.pinhole_cameras(T_world_rig)      # at a gantry pose
    image = rig.undistort_image(captured_left, 0)       # what `left` projects into
"""

from .board import BoardDetection, ChArUcoBoard, detect_board
from .markers import MarkerView, SwitchMarkers, SwitchPose, detect_markers, estimate_switch_pose
from .procedure import calibrate_rig
from .rigfile import SCHEMA, CalibratedCamera, RigCalibration, load_rig, save_rig
from .solve import (
    IntrinsicCalibration,
    StereoCalibration,
    calibrate_intrinsics,
    calibrate_stereo,
    ideal_pixels,
    rig_frame,
)

__all__ = [
    "BoardDetection",
    "CalibratedCamera",
    "ChArUcoBoard",
    "IntrinsicCalibration",
    "MarkerView",
    "RigCalibration",
    "SCHEMA",
    "StereoCalibration",
    "SwitchMarkers",
    "SwitchPose",
    "calibrate_intrinsics",
    "calibrate_rig",
    "calibrate_stereo",
    "detect_board",
    "detect_markers",
    "estimate_switch_pose",
    "ideal_pixels",
    "load_rig",
    "rig_frame",
    "save_rig",
]
