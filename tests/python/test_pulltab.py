"""The parametric pull tab (tabgrasp.sim.pulltab) and its use in the MuJoCo scenes.

Truths used: closed forms of the flat and of the circularly bent tab, the divergence theorem
for the mesh volume, and the renderer's own segmentation and depth.
"""

from __future__ import annotations

import dataclasses
from collections import Counter

import numpy as np
import pytest
from scipy.spatial import cKDTree

from tabgrasp.perception.prompts import expected_tab_region
from tabgrasp.sim import SceneConfig, gantry_pose, make_scene
from tabgrasp.sim.layout import sample_layout
from tabgrasp.sim.pulltab import (
    PullTabParams,
    deform_sheet_points,
    hinge_pose,
    pulltab_keypoints,
    sample_pulltab_params,
    transform_points,
)
from tabgrasp.sim.pulltab_meshing import pulltab_collision_boxes, pulltab_mesh

LOOP = PullTabParams(
    style="loop",
    length=0.04,
    width=0.011,
    thickness=0.001,
    opening_length=0.02,
    opening_width=0.007,
    tip_bar_length=0.004,
)
SOLID = dataclasses.replace(LOOP, style="solid")
PARAMETRIC = SceneConfig(tab_model="parametric")


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def directed_edges(faces: np.ndarray) -> Counter:
    return Counter(
        map(tuple, np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]))
    )


# ====================================================================== key points
@pytest.mark.parametrize("params", [LOOP, SOLID], ids=["loop", "solid"])
def test_flat_tab_key_points_are_where_the_geometry_says(params):
    w, t, length = params.width, params.thickness, params.length
    if params.style == "loop":  # the opening's far corners
        half, far = params.opening_width / 2, length - params.tip_bar_length
    else:  # 2.25 mm in from the long edges, 3.5 mm back from the tip
        half, far = w / 2 - 0.00225, length - 0.0035
    expected = [
        [w / 2, 0, t / 2],
        [-w / 2, 0, t / 2],
        [half, far, t / 2],
        [-half, far, t / 2],
        [0, length, t / 2],
    ]
    np.testing.assert_allclose(pulltab_keypoints(params), expected, rtol=0, atol=1e-15)


def test_solid_tab_key_points_follow_the_outline_not_the_hidden_opening():
    # A solid tab shows no opening, so its parameters must not move any key point.
    other_opening = dataclasses.replace(
        SOLID, opening_length=0.01, opening_width=0.004, tip_bar_length=0.002
    )
    np.testing.assert_array_equal(pulltab_keypoints(other_opening), pulltab_keypoints(SOLID))
    wider = pulltab_keypoints(dataclasses.replace(SOLID, width=SOLID.width + 0.002))
    np.testing.assert_allclose(wider[2:4, 0], pulltab_keypoints(SOLID)[2:4, 0] + [1e-3, -1e-3])


@pytest.mark.parametrize("changes", [{"width": 0.0045}, {"length": 0.0035}])
def test_a_solid_tab_too_small_for_its_far_corners_is_refused(changes):
    # The loop of the same size is fine; only a solid tab places k3, k4 by the insets.
    small = {"opening_width": 0.002, "opening_length": 0.0005, "tip_bar_length": 0.001}
    loop = dataclasses.replace(LOOP, **small, **changes)
    with pytest.raises(ValueError, match="solid PullTabParams needs"):
        dataclasses.replace(loop, style="solid")
    # 0.1 mm more and the same solid tab is accepted.
    bigger = {name: value + 0.0001 for name, value in changes.items()}
    solid = dataclasses.replace(loop, **bigger, style="solid")
    assert solid.far_corner[0] > 0 and solid.far_corner[1] > 0


@pytest.mark.parametrize("bend_deg", [-30.0, -5.0, 0.5, 25.0])
def test_bent_tab_key_points_lie_on_the_circular_arc(bend_deg):
    params = dataclasses.replace(LOOP, bend_deg=bend_deg, twist_deg=6.0)
    keypoints = pulltab_keypoints(params)
    beta = np.radians(bend_deg)  # positive: the tip curls down
    radius = params.length / beta
    t = params.thickness

    def arc(s):  # the bent mid-surface centre line, closed form
        angle = beta * s / params.length
        return np.array([0.0, radius * np.sin(angle), t / 2 - radius * (1 - np.cos(angle))])

    # The twist turns sections about the centre line, so k5 stays on the arc.
    np.testing.assert_allclose(keypoints[4], arc(params.length), rtol=0, atol=1e-12)
    # The hinge corners do not move at all.
    np.testing.assert_allclose(keypoints[:2], pulltab_keypoints(LOOP)[:2], atol=1e-15)
    # Without twist, k3 / k4 are the arc point at the opening's far edge -/+ half its width.
    untwisted = pulltab_keypoints(dataclasses.replace(params, twist_deg=0.0))
    far = arc(params.opening_far)
    half = np.array([params.opening_width / 2, 0.0, 0.0])
    np.testing.assert_allclose(untwisted[2:4], [far + half, far - half], atol=1e-12)


def test_twist_turns_the_far_corners_about_the_long_axis():
    params = dataclasses.replace(LOOP, twist_deg=8.0)
    phi = np.radians(8.0) * params.opening_far / params.length
    half, mid = params.opening_width / 2, params.thickness / 2
    k3 = [half * np.cos(phi), params.opening_far, mid + half * np.sin(phi)]
    np.testing.assert_allclose(pulltab_keypoints(params)[2], k3, atol=1e-15)
    np.testing.assert_allclose(pulltab_keypoints(params)[4], [0, params.length, mid], atol=1e-15)


# ====================================================================== mesh
@pytest.mark.parametrize("style", ["loop", "solid"])
@pytest.mark.parametrize("bend_deg, twist_deg", [(0.0, 0.0), (25.0, -7.0), (-30.0, 8.0)])
def test_mesh_is_closed_and_wound_outwards(style, bend_deg, twist_deg):
    params = dataclasses.replace(LOOP, style=style, bend_deg=bend_deg, twist_deg=twist_deg)
    vertices, faces = pulltab_mesh(params)
    edges = directed_edges(faces)
    # Watertight and consistently oriented: each directed edge once, its reverse once.
    assert all(count == 1 for count in edges.values())
    assert all(edges[(b, a)] == 1 for a, b in edges)
    assert len(np.unique(faces)) == len(vertices)  # no stray vertices
    opening = params.opening_length * params.opening_width if style == "loop" else 0.0
    flat_volume = params.thickness * (params.length * params.width - opening)
    # Positive volume = outward normals. A bend keeps the mid-surface length and a small
    # twist stretches the off-axis strips by < 1e-3 %, so the volume is kept up to the
    # chords of the 24 segments.
    assert signed_volume(vertices, faces) == pytest.approx(flat_volume, rel=5e-4)


@pytest.mark.parametrize("params", [LOOP, SOLID], ids=["loop", "solid"])
def test_flat_mesh_has_the_exact_extent_volume_and_outward_faces(params):
    vertices, faces = pulltab_mesh(params)
    np.testing.assert_allclose(vertices.min(axis=0), [-params.width / 2, 0, 0], atol=1e-15)
    np.testing.assert_allclose(
        vertices.max(axis=0), [params.width / 2, params.length, params.thickness], atol=1e-15
    )
    opening = params.opening_length * params.opening_width if params.style == "loop" else 0.0
    expected = params.thickness * (params.length * params.width - opening)
    assert signed_volume(vertices, faces) == pytest.approx(expected, rel=1e-12)

    def inside(points):  # the flat tab as a point set
        x, y, z = points.T
        solid = (np.abs(x) < params.width / 2) & (y > 0) & (y < params.length)
        solid &= (z > 0) & (z < params.thickness)
        if params.style == "loop":
            hole = (np.abs(x) < params.opening_width / 2) & (y > params.opening_near)
            solid &= ~(hole & (y < params.opening_far))
        return solid

    a, b, c = (vertices[faces[:, k]] for k in range(3))
    normals = np.cross(b - a, c - a)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    centroids = (a + b + c) / 3
    assert inside(centroids - 1e-5 * normals).all()
    assert not inside(centroids + 1e-5 * normals).any()


def test_mesh_keeps_the_thickness_under_bend_and_twist():
    params = dataclasses.replace(LOOP, bend_deg=25.0, twist_deg=8.0)
    sheet = np.array([[0.004, 0.03, 0.0], [0.004, 0.03, params.thickness]])
    low, high = deform_sheet_points(params, sheet)
    assert np.linalg.norm(high - low) == pytest.approx(params.thickness, rel=1e-12)


def test_contact_boxes_cover_the_mesh():
    for bend, twist in ((0.0, 0.0), (28.0, 8.0), (-30.0, -8.0)):
        params = dataclasses.replace(LOOP, bend_deg=bend, twist_deg=twist)
        vertices, _ = pulltab_mesh(params)
        boxes = pulltab_collision_boxes(params, 6)
        outside = np.full(len(vertices), np.inf)
        for centre, rotation, half in boxes:
            local = np.abs((vertices - centre) @ rotation) - half
            outside = np.minimum(outside, np.linalg.norm(np.maximum(local, 0.0), axis=1))
        assert outside.max() < 1e-4  # every vertex within 0.1 mm of a box


# ====================================================================== params
def test_sampling_is_seeded_and_stays_in_its_ranges():
    first = [sample_pulltab_params(np.random.default_rng(5)) for _ in range(2)]
    assert first[0] == first[1]
    rng = np.random.default_rng(0)
    tabs = [sample_pulltab_params(rng) for _ in range(300)]
    lengths = np.array([t.length for t in tabs])
    widths = np.array([t.width for t in tabs])
    assert lengths.min() >= 0.030 and lengths.max() <= 0.045
    assert widths.min() >= 0.008 and widths.max() <= 0.012
    assert {t.style for t in tabs} == {"loop", "solid"}
    assert max(abs(t.bend_deg) for t in tabs) > 25.0  # strong bends are drawn
    assert min(np.mean(t.rgb) for t in tabs) < 0.08  # black tabs too
    assert all(t.hinge_bar_length >= 0.002 - 1e-12 for t in tabs)
    solid = sample_pulltab_params(np.random.default_rng(5), style="solid")
    assert solid == dataclasses.replace(first[0], style="solid")


@pytest.mark.parametrize(
    "changes",
    [
        {"style": "ring"},
        {"length": -0.01},
        {"width": float("nan")},
        {"opening_width": 0.0107},
        {"opening_length": 0.036},
        {"tip_bar_length": 0.0},
        {"bend_deg": 91.0},
        {"twist_deg": -50.0},
        {"thickness": 0.006},
        {"rgb": (1.2, 0.0, 0.0)},
        {"rgb": (0.5, 0.5)},
        {"length": True},
    ],
)
def test_bad_params_raise(changes):
    with pytest.raises(ValueError):
        dataclasses.replace(LOOP, **changes)


def test_bad_arguments_raise():
    with pytest.raises(ValueError):
        pulltab_mesh(LOOP, segments=0)
    with pytest.raises(ValueError):
        pulltab_keypoints("loop")
    with pytest.raises(ValueError):
        sample_pulltab_params(np.random.default_rng(0), style="round")
    with pytest.raises(ValueError):
        sample_pulltab_params(0)
    with pytest.raises(ValueError):
        hinge_pose(np.zeros(3), 2.0)
    with pytest.raises(ValueError):
        deform_sheet_points(LOOP, np.zeros((3, 2)))
    with pytest.raises(ValueError):
        SceneConfig(tab_model="mesh")


def test_hinge_pose_maps_the_tab_out_of_the_switch_and_down():
    droop = np.radians(3.0)
    pose = hinge_pose(np.array([0.1, -0.015, 0.01]), droop)
    assert np.allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3))
    assert np.linalg.det(pose[:3, :3]) == pytest.approx(1.0)
    k = transform_points(pose, pulltab_keypoints(LOOP))
    assert k[0, 0] < k[1, 0]  # k1 on world -x (image left), as the box tabs
    assert k[4, 1] < -0.015 - 0.039  # the tip is out of the switch ...
    assert k[4, 2] < 0.01  # ... and below the hinge


# ====================================================================== scenes
@pytest.fixture(scope="module")
def scene():
    return make_scene(8, PARAMETRIC)


def test_parametric_scene_keeps_the_layout_and_is_reproducible(scene):
    boxes = make_scene(8)
    again = make_scene(8, PARAMETRIC)
    assert scene.occupied_ports == boxes.occupied_ports
    assert scene.target_port == boxes.target_port
    np.testing.assert_array_equal(scene.cable_ends, boxes.cable_ends)
    np.testing.assert_array_equal(scene.keypoints, again.keypoints)
    np.testing.assert_array_equal(scene.data.qpos, again.data.qpos)
    assert scene.tab_params == again.tab_params
    assert len(set(scene.tab_params)) == scene.n_cables  # every tab its own
    assert boxes.tab_params is None and boxes.tab_poses is None
    assert scene.is_physically_sane()


def test_scene_key_points_are_the_model_placed_at_the_hinge(scene):
    config = scene.config
    for index, (column, tab) in enumerate(zip(scene.occupied_ports, scene.tab_params)):
        hinge = [config.column_x(column), -config.module_standout, 0.5 * config.module_height]
        hinge[2] += config.top_row_z
        pose = scene.tab_poses[index]
        np.testing.assert_allclose(pose[:3, 3], hinge, atol=1e-15)
        np.testing.assert_allclose(
            scene.keypoints[index], transform_points(pose, pulltab_keypoints(tab)), atol=1e-15
        )
        droop = np.degrees(np.arctan2(-pose[2, 1], -pose[1, 1]))
        assert 1.0 <= droop <= 4.0  # the config's droop range, hinged as the box tabs
    target = scene.keypoints[scene.target_cable]
    # p_p below k5, but no higher than the gripper's top face 1 mm under the target's boot
    # (its axis at the module centre, top_row_z; closed form of the config's geometry)
    ceiling = (
        config.top_row_z
        - config.cable_radius
        - 0.5 * config.gripper_height
        - config.pregrasp_boot_clearance
    )
    expected = target[4] - [0, 0, config.pregrasp_drop]
    expected[2] = min(expected[2], ceiling)
    np.testing.assert_allclose(scene.pp, expected, atol=1e-15)


def test_tab_geoms_are_named_visual_meshes_and_hidden_boxes(scene):
    model = scene.model
    for index in range(scene.n_cables):
        geoms = np.flatnonzero(scene._geom_tab == index)
        names = {model.geom(g).name for g in geoms}
        assert f"tab{index}_mesh" in names and len(names) == 7
        mesh = model.geom(f"tab{index}_mesh").id
        assert model.geom_contype[mesh] == 0 and model.geom_conaffinity[mesh] == 0
        boxes = [g for g in geoms if g != mesh]
        assert all(model.geom_group[g] == 4 and model.geom_contype[g] != 0 for g in boxes)


def test_tabs_clear_their_own_cable():
    """Downward bends are limited so the tab never presses into its cable's boot."""
    config = PARAMETRIC
    cable_top = config.top_row_z + config.cable_radius
    for seed in range(20):
        layout = sample_layout(seed, config)
        for column, droop, tab in zip(layout.occupied_ports, layout.tab_droop, layout.tab_params):
            hinge = [config.column_x(column), -config.module_standout, 0.0]
            hinge[2] = config.top_row_z + 0.5 * config.module_height
            vertices, _ = pulltab_mesh(tab)
            world = transform_points(hinge_pose(np.array(hinge), droop), vertices)
            over_cable = np.abs(world[:, 0] - hinge[0]) < config.cable_radius
            assert (world[over_cable, 2] >= cable_top + 2.4e-4).all()
            # ... and stays in the region the first prompt expects (perception.prompts).
            region = expected_tab_region(np.array(hinge))
            assert (world >= region.min(axis=0)).all() and (world <= region.max(axis=0)).all()


@pytest.fixture(scope="module")
def views(scene):
    k5 = scene.keypoints[scene.target_cable][4]
    return scene.render(gantry_pose(k5)) + scene.render(gantry_pose(k5, offset=(0.0, 0.03)))


def test_rendered_key_points_match_projected_key_points(scene, views):
    checked = 0
    for view in views:
        for index in range(scene.n_cables):
            pixels = np.argwhere(view.tab_ids == index)[:, ::-1]
            projected = view.camera.project(scene.keypoints[index])
            if len(pixels) < 30 or not view.camera.visible(scene.keypoints[index]).all():
                continue
            # Skip key points hidden behind another object (a cable in front of the tab).
            u, v = np.rint(projected).astype(int).T
            surface = view.depth[v, u]
            hidden = (view.tab_ids[v, u] != index) & (surface > 0)
            hidden &= surface < view.camera.depth(scene.keypoints[index]) - 1.5e-3
            distance, _ = cKDTree(pixels).query(projected)
            limit = np.array([1.5, 1.5, 1.5, 1.5, 2.0])  # k5 sits on the tip's edge
            assert (distance[~hidden] <= limit[~hidden]).all(), (index, distance)
            checked += int((~hidden).sum())
    assert checked >= 100


def test_tab_pixels_back_project_onto_the_tab_mesh(scene, views):
    """The MuJoCo mesh sits exactly where the model puts it (depth to a micrometre)."""
    rng = np.random.default_rng(0)
    for view in views[2:]:
        for index in range(scene.n_cables):
            rows, cols = np.nonzero(view.tab_ids == index)
            if len(rows) < 30:
                continue
            vertices, faces = pulltab_mesh(scene.tab_params[index])
            vertices = transform_points(scene.tab_poses[index], vertices)
            origins, directions = view.camera.rays(np.column_stack([cols, rows]).astype(float))
            axis_z = view.camera.T_world_camera[:3, 2]
            along = view.depth[rows, cols] / (directions @ axis_z)
            points = origins + directions * along[:, None]
            distance = distance_to_mesh(points, vertices, faces, rng)
            assert np.percentile(distance, 99) < 1e-6  # measured: 2-5e-8 m


def distance_to_mesh(points, vertices, faces, rng, count=100_000):
    """Upper bound of each point's distance to a triangle mesh (tight to ~1e-6 m).

    The nearest of ``count`` area-uniform surface samples bounds it; where the point's
    foot on the plane of a nearby sample's triangle falls inside that triangle, the plane
    distance (exact for that triangle) bounds it tighter.
    """
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    chosen = rng.choice(len(faces), size=count, p=area / area.sum())
    r1, r2 = rng.uniform(size=(2, count))
    flip = r1 + r2 > 1
    r1[flip], r2[flip] = 1 - r1[flip], 1 - r2[flip]
    samples = a[chosen] + r1[:, None] * (b - a)[chosen] + r2[:, None] * (c - a)[chosen]
    distance, nearest = cKDTree(samples).query(points, k=8)
    best = distance[:, 0].copy()
    for column in range(nearest.shape[1]):
        tri = chosen[nearest[:, column]]
        ta, tb, tc = a[tri], b[tri], c[tri]
        normal = np.cross(tb - ta, tc - ta)
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        height = np.einsum("ij,ij->i", points - ta, normal)
        foot = points - height[:, None] * normal
        # Barycentric test of the foot point.
        inside = np.ones(len(points), dtype=bool)
        for p, q in ((ta, tb), (tb, tc), (tc, ta)):
            inside &= np.einsum("ij,ij->i", np.cross(q - p, foot - p), normal) >= -1e-12
        best = np.where(inside, np.minimum(best, np.abs(height)), best)
    return best
