"""Perception stages on rendered scenes, measured against the simulator's cable centre lines."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from tabgrasp.perception import reconstruct_local
from tabgrasp.sim import gantry_pose, make_scene, random_appearance
from tabgrasp.sim.geometry import resample_polyline


@pytest.fixture(scope="module")
def rendered():
    scene = make_scene(2)
    k5 = scene.keypoints[scene.target_cable][4]
    appearance = random_appearance(2, scene.n_cables)
    views = [
        view
        for dz in (0.0, 0.05, -0.05)
        for view in scene.render(gantry_pose(k5, offset=(0.0, dz)), appearance=appearance)
    ]
    lower, upper = k5 + [-0.08, -0.12, -0.05], k5 + [0.08, 0.0, 0.04]
    upper[1] = -0.0005
    truth = np.vstack([resample_polyline(p, 0.0005) for p in scene.cable_points()])
    truth = truth[np.all((truth >= lower) & (truth <= upper), axis=1)]
    return scene, views, (lower, upper), truth


def test_colour_votes_remove_phantom_points_and_keep_the_cables(rendered):
    scene, views, workspace, truth = rendered
    cameras, masks = [v.camera for v in views], [v.cable_mask for v in views]
    plain = reconstruct_local(cameras, masks, depth_range=(0.1, 0.4), workspace=workspace)
    voted = reconstruct_local(
        cameras, masks, depth_range=(0.1, 0.4), workspace=workspace, colours=[v.rgb for v in views]
    )
    tree = cKDTree(truth)
    phantom = [np.mean(tree.query(r.points)[0] > 0.003) for r in (plain, voted)]
    assert phantom[1] < 0.5 * phantom[0]
    # Near the target (the planner's crop) the cables are still found.
    crop = np.all(np.abs(truth - scene.crop_center) <= scene.crop_size / 2, axis=1)
    covered = cKDTree(voted.points).query(truth[crop])[0] < 0.002
    assert covered.mean() > 0.9
