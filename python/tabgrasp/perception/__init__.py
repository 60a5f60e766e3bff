"""Perception: from calibrated images and masks to cable points and pull tab key points.

It never imports the simulator, so it runs unchanged on a real robot.
"""

from .local import LocalReconstruction, reconstruct_local
from .pulltab import (
    DetectionConfig,
    PullTab,
    detect_pulltab,
    load_pulltab_models,
    merge_detections,
)

__all__ = [
    "DetectionConfig",
    "LocalReconstruction",
    "PullTab",
    "detect_pulltab",
    "load_pulltab_models",
    "merge_detections",
    "reconstruct_local",
]
