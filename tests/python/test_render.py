"""Offscreen renders of the gantry cameras against the simulator's own geometry."""

import numpy as np
import pytest

from tabgrasp.sim import StereoRig, gantry_pose, make_scene, random_appearance


@pytest.fixture(scope="module")
def scene():
    return make_scene(3)


@pytest.fixture(scope="module")
def views(scene):
    k5 = scene.keypoints[scene.target_cable][4]
    return scene.render(gantry_pose(k5, offset=(0.01, 0.03)))


def capsule_geoms(scene):
    return np.flatnonzero(scene._geom_cable >= 0)


def test_the_rig_axes_meet_at_thirty_degrees_at_the_working_distance():
    rig = StereoRig()
    target = np.array([0.02, -0.03, 0.01])
    left, right = rig.camera_poses(gantry_pose(target, distance=rig.working_distance))
    axes = left[:3, 2], right[:3, 2]
    assert np.degrees(np.arccos(axes[0] @ axes[1])) == pytest.approx(30.0)
    for T in (left, right):  # both axes pass through the target
        to_target = target - T[:3, 3]
        assert np.linalg.norm(np.cross(to_target, T[:3, 2])) == pytest.approx(0.0, abs=1e-12)
    assert rig.baseline == pytest.approx(2 * 0.2 * np.tan(np.radians(15.0)))


def test_capsule_centres_project_onto_their_own_cable_or_behind_something(scene, views):
    """The Camera's projection agrees with MuJoCo's render pixel for pixel."""
    geoms = capsule_geoms(scene)
    centres = scene.data.geom_xpos[geoms]
    for view in views:
        pixels = np.rint(view.camera.project(centres)).astype(int)
        depth = view.camera.depth(centres)
        inside = (pixels >= 0).all(1) & (pixels[:, 0] < 640) & (pixels[:, 1] < 480)
        assert inside.sum() > 50
        u, v = pixels[inside].T
        own = view.cable_ids[v, u] == scene._geom_cable[geoms[inside]]
        # Where another object shows instead, it is in front of the capsule centre.
        occluded = (view.depth[v, u] > 0) & (view.depth[v, u] < depth[inside] - 5e-4)
        assert (own | occluded).all()
        assert own.mean() > 0.7


def test_depth_back_projects_onto_the_capsule_surfaces(scene, views):
    geoms = set(capsule_geoms(scene))
    model, data = scene.model, scene.data
    for view in views:
        rows, cols = np.nonzero(view.cable_mask)
        geom = view.geom_ids[rows, cols]
        assert set(geom) <= geoms
        origins, directions = view.camera.rays(np.column_stack([cols, rows]).astype(float))
        axis_z = view.camera.T_world_camera[:3, 2]
        points = origins + directions * (view.depth[rows, cols] / (directions @ axis_z))[:, None]
        axis = data.geom_xmat[geom].reshape(-1, 3, 3)[:, :, 2]
        half = model.geom_size[geom, 1]
        offset = points - data.geom_xpos[geom]
        along = np.clip(np.sum(offset * axis, axis=1), -half, half)
        distance = np.linalg.norm(offset - along[:, None] * axis, axis=1)
        # A principal point off by half a pixel would already move these by ~0.1 mm.
        assert np.percentile(np.abs(distance - model.geom_size[geom, 0]), 99) < 5e-5


def test_tab_pixels_belong_to_tabs_and_the_gripper_is_hidden(scene, views):
    tab_geoms = np.flatnonzero(scene._geom_tab >= 0)
    for view in views:
        assert (view.tab_ids >= 0).sum() > 50
        assert np.isin(view.geom_ids[view.tab_ids >= 0], tab_geoms).all()
        assert not (view.geom_ids == scene._gripper_geom).any()


def test_appearance_is_seeded_and_leaves_physics_alone():
    scene = make_scene(5)
    pose = gantry_pose(scene.keypoints[scene.target_cable][4], offset=(0.0, 0.03))
    rig = StereoRig(width=320, height=240)
    qpos = scene.data.qpos.copy()
    first = scene.render(pose, rig, random_appearance(7, scene.n_cables))
    again = scene.render(pose, rig, random_appearance(7, scene.n_cables))
    other = scene.render(pose, rig, random_appearance(8, scene.n_cables))
    plain = scene.render(pose, rig)
    assert np.array_equal(first[0].rgb, again[0].rgb)
    assert not np.array_equal(first[0].rgb, other[0].rgb)
    assert np.array_equal(first[0].geom_ids, other[0].geom_ids)  # same geometry
    assert np.array_equal(scene.data.qpos, qpos)
    # With no appearance the protocol's colours come back: the target tab is red.
    target = plain[0].rgb[plain[0].tab_ids == scene.target_cable].astype(float)
    assert len(target) and np.median(target[:, 0] - target[:, 1]) > 60  # edges are blended


def test_bad_render_input_is_rejected(scene):
    with pytest.raises(ValueError):
        scene.render(np.eye(3))
    with pytest.raises(ValueError):
        scene.render(gantry_pose(scene.pp), StereoRig(width=4000, height=3000))
    with pytest.raises(ValueError):
        StereoRig(fovy_deg=0.0)
    with pytest.raises(ValueError):
        random_appearance(0, 0)
