"""MuJoCo simulation of the paper's scenes: switch, transceivers, pull tabs, cables, gripper.

Only numpy, scipy and mujoco are imported here (no compiled tabgrasp module), so the
simulator works on its own.

Example::

    from tabgrasp.sim import make_scene
    scene = make_scene(0)
    points = scene.cable_points()       # planner input: per-cable (M_i, 3) joint positions
    outcome = scene.execute(path)       # path: (T, 3) tip positions from p0 to pp
    print(outcome.to_dict())
"""

from .config import SceneConfig
from .scene import Outcome, Scene, make_scene, tab_keypoints

__all__ = ["SceneConfig", "Scene", "Outcome", "make_scene", "tab_keypoints"]
