"""tabgrasp.sim.SimulatedRobot: the gantry cameras over a simulated scene.

Truth: the renderer's own geom ids, which name the gripper's geoms wherever it is drawn.
"""

from __future__ import annotations

import numpy as np
import pytest

from tabgrasp.rig import gantry_pose
from tabgrasp.sim import SimulatedRobot, make_scene
from tabgrasp.sim.render import GRIPPER_GROUP as _GRIPPER_GROUP


@pytest.fixture(scope="module")
def scene():
    return make_scene(3)


def _gripper_pixels(views, gripper_geoms: np.ndarray) -> int:
    return int(sum(np.isin(view.geom_ids, gripper_geoms).sum() for view in views))


def test_capture_hides_the_parked_gripper_and_shows_it_once_it_has_moved(scene):
    gripper_geoms = np.flatnonzero(scene.model.geom_group == _GRIPPER_GROUP)
    assert gripper_geoms.size > 0
    scene.reset()
    pose = gantry_pose(scene.p0, 0.2, (0.0, 0.03))  # the rig looking straight at p0
    parked = SimulatedRobot(scene).capture(pose)
    assert _gripper_pixels(parked, gripper_geoms) == 0
    # it is in view there: drawn when asked for
    shown = SimulatedRobot(scene, show_gripper=True).capture(pose)
    assert _gripper_pixels(shown, gripper_geoms) > 100
    assert any(not np.array_equal(a.rgb, b.rgb) for a, b in zip(parked, shown))
    scene.move_gripper(scene.p0 + np.array([[0.0, 0.0, 0.002]]))  # 2 mm up, physics on
    assert np.linalg.norm(scene.gripper_tip - scene.p0) > 1e-4
    moved = SimulatedRobot(scene).capture(pose)
    assert _gripper_pixels(moved, gripper_geoms) > 100
    # the cable scans' idealised camera sees through it wherever it is
    assert (
        _gripper_pixels(SimulatedRobot(scene, show_gripper=False).capture(pose), gripper_geoms) == 0
    )
    scene.reset()  # back at p0: hidden again
    assert _gripper_pixels(SimulatedRobot(scene).capture(pose), gripper_geoms) == 0
