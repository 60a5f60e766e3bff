"""MuJoCo simulation of the paper's scenes: switch, transceivers, pull tabs, cables, gripper.

Only numpy, scipy and mujoco are imported here; the compiled tabgrasp module is loaded only
when a render asks for its :class:`tabgrasp.Camera` objects.

Example::

    from tabgrasp.sim import make_scene
    scene = make_scene(0)
    points = scene.cable_points()       # planner input: per-cable (M_i, 3) joint positions
    outcome = scene.execute(path)       # path: (T, 3) tip positions from p0 to pp
    print(outcome.to_dict())
"""

from .._runtime import configure_gl

# Offscreen rendering without a display; MuJoCo reads the backend when it is first imported.
configure_gl()

from ..rig import StereoRig, gantry_pose, look_at  # noqa: E402
from .config import SceneConfig  # noqa: E402
from .layout import tab_keypoints  # noqa: E402
from .outcome import Outcome  # noqa: E402
from .pulltab import PullTabParams, pulltab_keypoints, sample_pulltab_params  # noqa: E402
from .pulltab_meshing import pulltab_mesh  # noqa: E402
from .render import Appearance, View, random_appearance  # noqa: E402
from .robot import SimulatedRobot, loop_appearance  # noqa: E402
from .scene import Scene, make_scene  # noqa: E402

__all__ = [
    "Appearance",
    "Outcome",
    "PullTabParams",
    "Scene",
    "SimulatedRobot",
    "SceneConfig",
    "StereoRig",
    "View",
    "gantry_pose",
    "look_at",
    "loop_appearance",
    "make_scene",
    "pulltab_keypoints",
    "pulltab_mesh",
    "random_appearance",
    "sample_pulltab_params",
    "tab_keypoints",
]
