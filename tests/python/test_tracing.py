"""Cable tracing against synthetic tubes whose centre lines are known exactly."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

import tabgrasp
from tabgrasp.tracing import POINT_KINDS

CABLE_RADIUS = 0.001  # the simulated fibre cables' radius (paper)


def straight(start, end):
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    return lambda s: start + np.asarray(s, dtype=float)[:, None] * (end - start)


def tube(curve, count, rng, noise=1e-4, regular=False):
    """``count`` points on the surface of a tube of CABLE_RADIUS around ``curve`` (s in [0, 1]),
    uniform in arc length and angle, plus Gaussian noise; and the dense true centre line.
    ``regular`` places them on an even grid in arc length and a golden-angle spiral instead."""
    s = np.linspace(0.0, 1.0, 4001)
    centre = curve(s)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(centre, axis=0), axis=1))]
    along = np.linspace(0.0, arc[-1], count) if regular else rng.uniform(0.0, arc[-1], count)
    at = np.interp(along, arc, s)
    tangent = curve(np.minimum(at + 1e-5, 1.0)) - curve(np.maximum(at - 1e-5, 0.0))
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    helper = np.where(np.abs(tangent[:, 2:]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    u = np.cross(tangent, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(tangent, u)
    golden = np.pi * (3.0 - np.sqrt(5.0))
    angle = golden * np.arange(count) if regular else rng.uniform(0.0, 2.0 * np.pi, count)
    angle = angle[:, None]
    points = curve(at) + CABLE_RADIUS * (np.cos(angle) * u + np.sin(angle) * w)
    return points + rng.normal(0.0, noise, points.shape), centre


def scene(*cables):
    """Stack (points, centre line) pairs: points (N, 3), truth label (N,), centre lines."""
    points = np.vstack([points for points, _ in cables])
    truth = np.concatenate([np.full(len(points), k) for k, (points, _) in enumerate(cables)])
    return points, truth, [centre for _, centre in cables]


def spline_to_truth(cable, centre):
    """Largest distance from the traced spline to the true centre line (dense: 0.05 mm)."""
    return cKDTree(centre).query(cable.spline.sample(500))[0].max()


def interior(centre, margin):
    """The true centre line without ``margin`` metres of arc length at each end."""
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(centre, axis=0), axis=1))]
    return centre[(arc >= margin) & (arc <= arc[-1] - margin)]


def purity_and_owner(cable, truth):
    counts = np.bincount(truth[cable.indices])
    return counts.max() / counts.sum(), int(counts.argmax())


def test_straight_tube_matches_the_closed_form_pca(rng):
    length, radius = 0.2, 0.015
    line = straight([0.0, 0.0, 0.0], [length, 0.0, 0.0])
    points, centre = tube(line, 8000, rng, noise=0.0, regular=True)
    tracing = tabgrasp.trace_cables(points, radius=radius)
    # Far from the ends a point's neighbourhood is the tube within +-radius along the axis:
    # axial variance radius^2 / 3, and r^2 / 2 across it (a ring of radius r, uniform angle).
    inner = (points[:, 0] > radius) & (points[:, 0] < length - radius)
    axial, across = radius**2 / 3.0, CABLE_RADIUS**2 / 2.0
    np.testing.assert_allclose(tracing.eigenvalues[inner, 0], axial, rtol=0.02)
    np.testing.assert_allclose(tracing.eigenvalues[inner, 1:], across, rtol=0.1)
    assert tracing.linearity[inner].min() > 0.7 * axial / across
    assert np.abs(tracing.directions[inner, 0]).min() > np.cos(np.deg2rad(1.0))
    assert np.all(tracing.tube)
    assert len(tracing.cables) == 1 and len(tracing.obstacles) == 0
    cable = tracing.cables[0]
    assert spline_to_truth(cable, centre) < 0.3e-3
    assert cable.spline.length == pytest.approx(length, abs=0.006)
    # Ordered along the cable, evenly spaced at about 2 mm.
    steps = np.diff(cable.points, axis=0)
    assert np.all(steps[:, 0] > 0)
    np.testing.assert_allclose(np.linalg.norm(steps, axis=1), 0.002, rtol=0.1)


def test_eigenvalues_match_numpy(rng):
    cable, _ = tube(straight([0.0, 0.0, 0.0], [0.06, 0.02, 0.0]), 400, rng)
    blob = rng.normal(0.03, 0.01, (200, 3))
    points = np.vstack([cable, blob])
    tracing = tabgrasp.trace_cables(points, min_neighbours=3)
    within = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2) <= 0.015
    for i in range(len(points)):
        covariance = np.cov(points[within[i]].T, bias=True)
        expected = np.linalg.eigh(covariance)[0][::-1].clip(min=0.0)
        np.testing.assert_allclose(tracing.eigenvalues[i], expected, rtol=1e-9, atol=1e-15)
        if expected[1] > 0:
            assert tracing.linearity[i] == pytest.approx(expected[0] / expected[1], rel=1e-9)


@pytest.mark.parametrize("angle_deg", [90.0, 40.0])
def test_crossing_cables_are_traced_apart(rng, angle_deg):
    half = 0.1
    direction = np.array([np.cos(np.deg2rad(angle_deg)), np.sin(np.deg2rad(angle_deg)), 0.0])
    on_top = np.array([0.0, 0.0, 2 * CABLE_RADIUS])  # the upper cable lies on the lower one
    points, truth, centres = scene(
        tube(straight([-half, 0.0, 0.0], [half, 0.0, 0.0]), 4000, rng),
        tube(straight(-half * direction + on_top, half * direction + on_top), 4000, rng),
    )
    tracing = tabgrasp.trace_cables(points)
    assert len(tracing.cables) == 2
    owners = set()
    for cable in tracing.cables:
        purity, owner = purity_and_owner(cable, truth)
        owners.add(owner)
        assert purity >= 0.95
        assert np.count_nonzero(truth[cable.indices] == owner) >= 0.85 * 4000
        assert spline_to_truth(cable, centres[owner]) < 1e-3
        # The spline bridges the crossing: it follows the whole true cable but its very ends.
        assert cable.spline.distance(interior(centres[owner], 0.01)).max() < 1e-3
    assert owners == {0, 1}
    # The obstacles are the crossing: flagged by PCA (at 90 degrees, and where the other cable
    # enters the 15 mm ball) or by the second-line test (at 40 degrees).
    assert len(tracing.obstacles) > 0
    assert np.linalg.norm(tracing.obstacles[:, :2], axis=1).max() < 0.025


def test_isotropic_blob_is_an_obstacle(rng):
    directions = rng.normal(size=(3000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    points = 0.02 * directions * rng.uniform(0.0, 1.0, (3000, 1)) ** (1.0 / 3.0)
    tracing = tabgrasp.trace_cables(points)
    assert tracing.cables == []
    assert np.all(tracing.labels == -1)
    np.testing.assert_array_equal(tracing.obstacles, points)
    assert tracing.linearity.max() < 2.5
    assert np.all(tracing.kinds == POINT_KINDS.index("spread"))


def test_parallel_cables_8mm_apart_stay_separate(rng):
    points, truth, centres = scene(
        tube(straight([-0.1, 0.0, 0.0], [0.1, 0.0, 0.0]), 4000, rng),
        tube(straight([-0.1, 0.008, 0.0], [0.1, 0.008, 0.0]), 4000, rng),
    )
    tracing = tabgrasp.trace_cables(points)
    assert len(tracing.cables) == 2
    assert {purity_and_owner(cable, truth)[1] for cable in tracing.cables} == {0, 1}
    for cable in tracing.cables:
        purity, owner = purity_and_owner(cable, truth)
        assert purity == 1.0
        assert spline_to_truth(cable, centres[owner]) < 1e-3


def test_curved_cable_is_one_ordered_spline(rng):
    def s_curve(s):
        s = np.asarray(s, dtype=float)
        return np.c_[0.2 * s, 0.03 * np.sin(2 * np.pi * s), 0.01 * s]  # bend radius >= 21 mm

    points, centre = tube(s_curve, 5000, rng)
    tracing = tabgrasp.trace_cables(points)
    assert len(tracing.cables) == 1 and tracing.cables[0].segments == 1
    cable = tracing.cables[0]
    assert len(cable.indices) >= 0.98 * len(points)
    assert spline_to_truth(cable, centre) < 1e-3
    assert cable.spline.distance(interior(centre, 0.005)).max() < 1e-3


def test_a_20mm_gap_is_linked(rng):
    points, centre = tube(straight([-0.1, 0.0, 0.0], [0.1, 0.0, 0.0]), 4000, rng)
    points = points[np.abs(points[:, 0]) > 0.01]
    tracing = tabgrasp.trace_cables(points)
    assert len(tracing.cables) == 1
    cable = tracing.cables[0]
    assert cable.segments == 2
    assert len(cable.indices) == len(points)
    in_gap = centre[np.abs(centre[:, 0]) <= 0.01]
    assert cable.spline.distance(in_gap).max() < 1e-3


def test_ends_at_right_angles_are_not_linked(rng):
    points, truth, _ = scene(
        tube(straight([-0.1, 0.0, 0.0], [-0.01, 0.0, 0.0]), 2000, rng),
        tube(straight([0.0, 0.01, 0.0], [0.0, 0.1, 0.0]), 2000, rng),
    )
    tracing = tabgrasp.trace_cables(points)
    assert len(tracing.cables) == 2
    for cable in tracing.cables:
        assert cable.segments == 1
        assert purity_and_owner(cable, truth)[0] == 1.0
    # With linking widened to 95 degrees the same ends do join.
    assert len(tabgrasp.trace_cables(points, max_link_angle=np.deg2rad(95)).cables) == 1


def test_same_input_same_output_and_order_independence(rng):
    points, _, _ = scene(
        tube(straight([-0.1, 0.0, 0.0], [0.1, 0.0, 0.0]), 2500, rng),
        tube(straight([-0.07, -0.07, 0.002], [0.07, 0.07, 0.002]), 2500, rng),
    )
    first, second = tabgrasp.trace_cables(points), tabgrasp.trace_cables(points)
    np.testing.assert_array_equal(first.labels, second.labels)
    for a, b in zip(first.cables, second.cables):
        np.testing.assert_array_equal(a.points, b.points)
        np.testing.assert_array_equal(a.spline.control_points, b.spline.control_points)

    order = rng.permutation(len(points))
    shuffled = tabgrasp.trace_cables(points[order])
    assert len(shuffled.cables) == len(first.cables) == 2
    for a, b in zip(first.cables, shuffled.cables):
        np.testing.assert_array_equal(a.indices, np.sort(order[b.indices]))
        np.testing.assert_allclose(a.points, b.points, atol=1e-9)
    np.testing.assert_array_equal(first.labels[order], shuffled.labels)


def test_labels_partition_the_points(rng):
    points, _, _ = scene(
        tube(straight([-0.1, 0.0, 0.0], [0.1, 0.0, 0.0]), 2000, rng),
        (rng.uniform(-0.01, 0.01, (500, 3)) + [0.0, 0.05, 0.0], None),
    )
    tracing = tabgrasp.trace_cables(points)
    assert tracing.labels.shape == (len(points),)
    for index, cable in enumerate(tracing.cables):
        np.testing.assert_array_equal(np.flatnonzero(tracing.labels == index), cable.indices)
        assert isinstance(cable.spline, tabgrasp.CubicSpline3)
    np.testing.assert_array_equal(tracing.obstacle_indices, np.flatnonzero(tracing.labels == -1))
    np.testing.assert_array_equal(tracing.obstacles, points[tracing.labels == -1])
    assert np.all(tracing.labels[2000:] == -1)


@pytest.mark.parametrize(
    "points, kwargs, message",
    [
        (np.full((20, 3), np.nan), {}, "NaN"),
        (np.zeros((20, 2)), {}, "shape"),
        (np.zeros((0, 3)), {}, "empty"),
        ("cables", {}, "numeric"),
        (np.zeros((20, 3)), {"radius": 0.0}, "radius"),
        (np.zeros((20, 3)), {"radius": -0.01}, "radius"),
        (np.zeros((20, 3)), {"radius": np.inf}, "radius"),
        (np.zeros((20, 3)), {"ratio": 1.0}, "ratio"),
        (np.zeros((20, 3)), {"ratio": 0.5}, "ratio"),
        (np.zeros((20, 3)), {"ratio": "high"}, "ratio"),
        (np.zeros((20, 3)), {"min_neighbours": 2.5}, "min_neighbours"),
        (np.zeros((20, 3)), {"min_neighbours": True}, "min_neighbours"),
        (np.zeros((20, 3)), {"min_neighbours": 2**40}, "min_neighbours"),
        (np.zeros((20, 3)), {"spacing": 0.0}, "spacing"),
        (np.zeros((20, 3)), {"direction_agreement": 1.5}, "direction_agreement"),
        (np.zeros((20, 3)), {"max_link_angle": -0.1}, "max_link_angle"),
        (np.zeros((20, 3)), {"core_radius": 0.02}, "core_radius"),
        (np.zeros((20, 3)), {"max_points": 10}, "max_points"),
    ],
)
def test_rejects_invalid_input(points, kwargs, message):
    with pytest.raises(ValueError, match=message):
        tabgrasp.trace_cables(points, **kwargs)


def test_too_fine_spacing_is_refused_not_exhausting_memory(rng):
    points, _ = tube(straight([0.0, 0.0, 0.0], [0.1, 0.0, 0.0]), 1000, rng)
    with pytest.raises(ValueError, match="spacing"):
        tabgrasp.trace_cables(points, spacing=1e-9)
