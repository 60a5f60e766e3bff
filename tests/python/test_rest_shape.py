"""The straight stress-free cable (``SceneConfig(cable_rest_shape="straight")``).

Truths: closed form. At the springs' reference pose every cable is the straight chain out of
its boot (capsule joints 1 cm apart along -y); under 'routing' the reference is the built
routing itself.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from tabgrasp.sim import SceneConfig, make_scene


def _joint_points_at(scene, qpos: np.ndarray) -> list[np.ndarray]:
    data = mujoco.MjData(scene.model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(scene.model, data)
    return [data.xpos[bodies].copy() for bodies in scene._cable_bodies]


@pytest.mark.parametrize("physics", ["paper-replication", "faithful"])
def test_the_spring_reference_is_the_straight_chain(physics):
    config = SceneConfig(physics=physics, cable_rest_shape="straight")
    scene = make_scene(4, config)
    seg = config.cable_segment_length
    for boot, points in zip(scene._boot_points, _joint_points_at(scene, scene.model.qpos_spring)):
        start = boot[-1] + seg * np.array([0.0, -1.0, 0.0])  # the boot's end
        along = start + seg * np.arange(len(points))[:, None] * np.array([0.0, -1.0, 0.0])
        np.testing.assert_allclose(points, along, atol=1e-9)


@pytest.mark.parametrize("shape", ["routing", "straight"])
def test_the_springs_pull_towards_the_reference_pose(shape):
    # Gravity off, no contact forces in the passive term: the cable springs are at rest at
    # qpos_spring, and at the built pose only when the routing is the reference.
    scene = make_scene(4, SceneConfig(cable_rest_shape=shape))
    model = scene.model
    model.opt.gravity[:] = 0.0
    dofs = np.concatenate([np.arange(model.body_dofadr[b], model.body_dofadr[b] + 3)
                           for bodies in scene._cable_bodies for b in bodies])  # fmt: skip
    data = mujoco.MjData(model)
    for qpos, at_rest in [(model.qpos_spring, True), (model.qpos0, shape == "routing")]:
        data.qpos[:] = qpos
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        spring = np.abs(data.qfrc_spring[dofs]).max()
        assert (spring < 1e-12) == at_rest, (shape, spring)


def test_routing_keeps_the_built_shape_as_its_reference():
    scene = make_scene(4, SceneConfig())
    reference = _joint_points_at(scene, scene.model.qpos0)
    straight = _joint_points_at(scene, scene.model.qpos_spring)
    for a, b in zip(reference, straight):
        np.testing.assert_array_equal(a, b)


def test_an_unknown_rest_shape_is_refused():
    with pytest.raises(ValueError, match="cable_rest_shape"):
        SceneConfig(cable_rest_shape="coiled")


def test_each_physics_model_has_its_own_rest_shape_unless_told():
    assert SceneConfig().rest_shape == "routing"  # the published records' model, bit for bit
    assert SceneConfig(physics="faithful").rest_shape == "straight"
    assert SceneConfig(physics="faithful", cable_rest_shape="routing").rest_shape == "routing"
    assert SceneConfig(physics="faithful").changes() == {"physics": "faithful"}


def test_changes_compare_sequences_by_value():
    assert SceneConfig(crop_size=[0.08, 0.04, 0.04]).changes() == {}  # the default, as a list
    assert SceneConfig(crop_size=np.array([0.09, 0.04, 0.04])).changes() == {
        "crop_size": [0.09, 0.04, 0.04]
    }
