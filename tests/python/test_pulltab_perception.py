"""Pull tab detection (tabgrasp.perception.detect_pulltab) and its benchmark.

Truths: the simulator's key points projected into the cameras, the paper's refinement rule
written out here, and a held-out benchmark scene.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from tabgrasp import triangulate
from tabgrasp.perception import DetectionConfig, detect_pulltab, load_pulltab_models
from tabgrasp.sim import SceneConfig, SimulatedRobot, StereoRig, gantry_pose, make_scene
from tabgrasp.switch import port_hinge

try:  # before any render (see load_pulltab_models); the model tests skip without torch
    import torchvision  # noqa: F401
except ImportError:
    torchvision = None

NOMINAL_TIP = np.array([0.0, -0.0375, 0.0])
BENCH_SEED = 4242  # tabgrasp.bench.scene_seed keys: never a training scene


@pytest.fixture(scope="module")
def scene():
    from tabgrasp.bench import scene_seed

    return make_scene(scene_seed(BENCH_SEED, 0), SceneConfig(tab_model="parametric"))


def rig_pose(scene, tab: int) -> tuple[np.ndarray, np.ndarray]:
    hinge = port_hinge(scene, scene.occupied_ports[tab])
    return hinge, gantry_pose(hinge + NOMINAL_TIP, 0.2, (0.0, 0.03))


def test_noiseless_key_points_triangulate_to_the_truth(scene):
    """Projections of the true key points into the stereo pair come back within 0.1 mm."""
    rig = StereoRig()
    for tab in range(scene.n_cables):
        _, pose = rig_pose(scene, tab)
        cameras = rig.cameras(pose)
        truth = scene.keypoints[tab]
        pixels = np.stack([camera.project(truth) for camera in cameras])
        result = triangulate(cameras, pixels)
        assert result.ok.all()
        assert np.linalg.norm(result.points - truth, axis=1).max() < 1e-4


class RecordingSegmenter:
    """Returns a fixed mask and remembers every prompt."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def segment(self, image, box, points, labels):
        self.calls.append((np.array(box), np.array(points), np.array(labels)))
        mask = np.zeros(image.shape[:2], dtype=bool)
        mask[60:100, 50:110] = True
        return mask


class FixedKeypoints:
    """Returns the given crop key points for every crop."""

    def __init__(self, keypoints: np.ndarray) -> None:
        self.keypoints = keypoints

    def predict(self, crops, masks, boxes):
        return np.repeat(self.keypoints[None], len(crops), 0), np.ones((len(crops), 5))


def test_refined_prompt_is_the_papers_rule(scene):
    hinge, pose = rig_pose(scene, 0)
    views = scene.render(pose)
    keypoints = np.array([[60.0, 70.0], [100.0, 72.0], [66.0, 90.0], [96.0, 91.0], [81.0, 99.0]])
    segmenter = RecordingSegmenter()
    images = np.stack([v.rgb for v in views])
    tab = detect_pulltab(
        images, [v.camera for v in views], hinge, segmenter, FixedKeypoints(keypoints)
    )
    assert len(segmenter.calls) == 4  # two views, first and refined prompt
    first_box, first_points, first_labels = segmenter.calls[0]
    box, points, labels = segmenter.calls[2]  # the first view's refined prompt
    np.testing.assert_array_equal(box, first_box)  # the box is kept
    assert first_labels.tolist() == [0] and labels.tolist() == [0, 1, 1]
    np.testing.assert_allclose(points[0], keypoints[:4].mean(axis=0))  # centre of k1..k4
    np.testing.assert_allclose(points[1], (keypoints[2] + keypoints[4]) / 2)  # k3-k5
    np.testing.assert_allclose(points[2], (keypoints[3] + keypoints[4]) / 2)  # k4-k5
    origin = tab.crop_origins[0]
    np.testing.assert_allclose(tab.prompts[0]["refined"]["points"], points + origin)
    np.testing.assert_allclose(tab.keypoints_2d[0], keypoints + origin)


class PerViewKeypoints:
    """Returns given crop key points, one (5, 2) set per view, for both passes."""

    def __init__(self, per_view: np.ndarray) -> None:
        self.per_view = per_view

    def predict(self, crops, masks, boxes):
        assert len(crops) == len(self.per_view)
        return self.per_view.copy(), np.ones((len(crops), 5))


def two_pose_views(scene, tab_index: int) -> tuple[np.ndarray, list]:
    """The tab's hinge and its views from the benchmark pose and 2 cm higher (4 views)."""
    hinge = port_hinge(scene, scene.occupied_ports[tab_index])
    views = [
        view
        for height in (0.03, 0.05)
        for view in scene.render(gantry_pose(hinge + NOMINAL_TIP, 0.2, (0.0, height)))
    ]
    return hinge, views


def two_pose_truth(scene) -> tuple[np.ndarray, list, np.ndarray, np.ndarray]:
    """The target's hinge, its four views (:func:`two_pose_views`), its true key points (5, 3)
    and their crop pixels in each view (4, 5, 2)."""
    from tabgrasp.perception.prompts import first_prompt
    from tabgrasp.switch import crop_origin

    tab_index = scene.target_cable
    hinge, views = two_pose_views(scene, tab_index)
    truth = scene.keypoints[tab_index]
    cameras = [v.camera for v in views]
    origins = [crop_origin(first_prompt(c, hinge).box, 160, c.width, c.height) for c in cameras]
    crop_pixels = np.stack([c.project(truth) - o for c, o in zip(cameras, origins)])
    return hinge, views, truth, crop_pixels


def test_a_second_pose_outvotes_one_views_miss(scene):
    """Four views (two rig poses): a tip 8 px off in one view is left out, not averaged."""
    hinge, views, truth, crop_pixels = two_pose_truth(scene)
    cameras = [v.camera for v in views]
    crop_pixels[2, 4] += (8.0, 0.0)  # the upper pair's left view misses the tip
    images = np.stack([v.rgb for v in views])
    tab = detect_pulltab(
        images, cameras, hinge, RecordingSegmenter(), PerViewKeypoints(crop_pixels)
    )
    assert tab.ok.all()
    np.testing.assert_array_equal(tab.inliers[4], [True, True, False, True])
    assert tab.inliers[:4].all()
    assert np.linalg.norm(tab.keypoints - truth, axis=1).max() < 1e-4
    assert tab.reprojection_error[4, 2] > 7.0
    # the stereo pair alone cannot tell: a horizontal miss there is a depth error
    pair = detect_pulltab(
        images[2:], cameras[2:], hinge, RecordingSegmenter(), PerViewKeypoints(crop_pixels[2:])
    )
    assert pair.ok[4] and np.linalg.norm(pair.keypoints[4] - truth[4]) > 1e-3
    assert tab.confidence[4] < tab.confidence[0]  # a view left out costs confidence


class SpreadKeypoints(PerViewKeypoints):
    """:class:`PerViewKeypoints` that also reports a given spread (V, 5) per view."""

    def __init__(self, per_view: np.ndarray, spread: np.ndarray) -> None:
        super().__init__(per_view)
        self.spread = spread

    def predict(self, crops, masks, boxes):
        return self.per_view.copy(), self.spread.copy()


def test_spread_weighting_trusts_the_sharp_views(scene):
    """A tip 2 px off in one view (an inlier still) with a flat heatmap there: the plain merge
    averages the miss in, the spread-weighted one mostly leaves it out; exact views stay
    exact."""
    from tabgrasp.perception import DetectionConfig

    hinge, views, truth, crop_pixels = two_pose_truth(scene)
    cameras = [v.camera for v in views]
    crop_pixels[2, 4] += (2.0, 0.0)
    spread = np.ones((4, 5))
    spread[2, 4] = 8.0  # the network says it is unsure there
    images = np.stack([v.rgb for v in views])

    def detect(weighted: bool):
        models = (RecordingSegmenter(), SpreadKeypoints(crop_pixels, spread))
        config = DetectionConfig(spread_weighted=weighted)
        return detect_pulltab(images, cameras, hinge, *models, config)

    plain, weighted = detect(False), detect(True)
    assert plain.inliers.all() and weighted.inliers.all()  # 2 px is within the 3 px
    plain_miss = np.linalg.norm(plain.keypoints[4] - truth[4])
    weighted_miss = np.linalg.norm(weighted.keypoints[4] - truth[4])
    assert plain_miss > 2e-4 and weighted_miss < plain_miss / 10
    np.testing.assert_allclose(weighted.keypoints[:4], truth[:4], atol=1e-9)
    # the weighted tip is SciPy's minimum of the same weighted reprojection errors
    from scipy.optimize import least_squares

    observed, scale = weighted.keypoints_2d[:, 4], spread[:, 4]

    def residuals(x):
        return (
            (np.stack([c.project(x[None])[0] for c in cameras]) - observed) / scale[:, None]
        ).ravel()

    reference = least_squares(residuals, plain.keypoints[4], xtol=1e-15, ftol=1e-15, gtol=1e-15)
    np.testing.assert_allclose(weighted.keypoints[4], reference.x, atol=1e-10)
    # the reprojection errors are the weighted points' own
    reprojected = np.stack([c.project(weighted.keypoints) for c in cameras])  # (V, 5, 2)
    np.testing.assert_allclose(
        weighted.reprojection_error,
        np.linalg.norm(reprojected - weighted.keypoints_2d, axis=-1).T,
        atol=1e-6,
    )


def _pair_and_pixels(miss_px: float):
    """A stereo pair, five points 20 cm in front, their pixels (2, 5, 2) with the tip missed
    by ``miss_px`` along v in the right view (across the epipolar lines of the side-by-side
    pair, so no depth can explain it), and the plain triangulation of those."""
    cameras = StereoRig().cameras(gantry_pose(np.zeros(3), 0.2, (0.0, 0.03)))
    truth = np.array([[0.002 * i - 0.004, 0.0, 0.001 * i] for i in range(5)])
    pixels = np.stack([c.project(truth) for c in cameras])
    pixels[1, 4, 1] += miss_px
    plain = triangulate(cameras, pixels)
    return cameras, truth, pixels, np.asarray(plain.points), np.asarray(plain.reprojection_error)


def test_spread_weighting_leaves_unrefinable_points_and_keeps_inliers_inliers():
    from tabgrasp.perception.pulltab.triangulate import _spread_weighted

    cameras, truth, pixels, points, errors = _pair_and_pixels(5.0)
    inliers, ok = np.ones((5, 2), dtype=bool), np.ones(5, dtype=bool)
    spread = np.ones((2, 5))
    spread[1, 4] = 8.0
    # plain least squares shares the 5 px miss (about 2.5 px a view, within 3 px); weighted,
    # the flat view would take nearly all of it, so the tip keeps its plain value
    assert errors[4].max() < 3.0
    refined, refined_errors = _spread_weighted(
        cameras, pixels, spread, points, errors, inliers, ok, 3.0
    )
    np.testing.assert_array_equal(refined[4], points[4])
    np.testing.assert_array_equal(refined_errors[4], errors[4])
    np.testing.assert_allclose(refined[:4], truth[:4], atol=1e-9)  # exact views: exact
    # with a looser threshold the same tip moves to the sharp view's ray
    loose, loose_errors = _spread_weighted(
        cameras, pixels, spread, points, errors, inliers, ok, 10.0
    )
    assert loose_errors[4, 0] < 0.2 < 3.0 < loose_errors[4, 1]
    # rejected, one inlier, or a spread that is not finite: the robust value stays
    cameras, truth, pixels, points, errors = _pair_and_pixels(1.0)
    for bad_ok, bad_inliers, bad_spread in (
        (np.array([1, 1, 1, 1, 0], bool), inliers, spread),
        (ok, np.r_[inliers[:4], [[True, False]]], spread),
        (ok, inliers, np.where(np.arange(5) == 4, np.nan, spread)),
    ):
        kept, kept_errors = _spread_weighted(
            cameras, pixels, bad_spread, points, errors, bad_inliers, bad_ok, 3.0
        )
        np.testing.assert_array_equal(kept[4], points[4])
        np.testing.assert_array_equal(kept_errors[4], errors[4])
        assert np.isfinite(kept).all()


class PoseOrderKeypoints:
    """Crop key points of the stereo pair of each look in turn (two calls per detection:
    the first and the refined prompt)."""

    def __init__(self, per_view: np.ndarray) -> None:
        self.per_view = per_view
        self.calls = 0

    def predict(self, crops, masks, boxes):
        look = self.calls // 2
        self.calls += 1
        assert len(crops) == 2
        return self.per_view[2 * look : 2 * look + 2].copy(), np.ones((2, 5))


@pytest.mark.parametrize("first_view_wrong", [False, True])
def test_second_look_only_when_the_first_is_unsure(scene, first_view_wrong):
    from tabgrasp.perception.prompts import first_prompt
    from tabgrasp.perception.pulltab.look import LookConfig, look_and_detect
    from tabgrasp.switch import crop_origin

    tab_index = scene.target_cable
    hinge = port_hinge(scene, scene.occupied_ports[tab_index])
    config = LookConfig(extra_heights=(0.05,), second_look_below=0.1)
    cameras = [
        camera
        for height in (config.height, 0.05)
        for camera in StereoRig().cameras(gantry_pose(hinge + NOMINAL_TIP, 0.2, (0.0, height)))
    ]
    truth = scene.keypoints[tab_index]
    origins = [crop_origin(first_prompt(c, hinge).box, 160, c.width, c.height) for c in cameras]
    crop_pixels = np.stack([c.project(truth) - o for c, o in zip(cameras, origins)])
    if first_view_wrong:
        crop_pixels[1] += (0.0, 10.0)  # the right view 10 px low: the pair disagrees
    capture = SimulatedRobot(scene).capture
    look = look_and_detect(
        capture, hinge, config, (RecordingSegmenter(), PoseOrderKeypoints(crop_pixels))
    )
    assert look.poses == (2 if first_view_wrong else 1)
    assert len(look.views) == 2 * look.poses
    assert look.detection.ok.all() and look.seconds > 0
    assert np.linalg.norm(look.detection.keypoints - truth, axis=1).max() < 1e-4
    assert look.detection.inliers[:, 1].all() != first_view_wrong
    models = (RecordingSegmenter(), PoseOrderKeypoints(crop_pixels))
    always = look_and_detect(capture, hinge, LookConfig(extra_heights=(0.05,)), models)
    assert always.poses == 2 and len(always.views) == 4


def test_a_look_at_given_offsets_takes_every_pose_and_triangulates_the_truth(scene):
    from tabgrasp.perception.prompts import first_prompt
    from tabgrasp.perception.pulltab.look import LookConfig, check_offsets, look_and_detect
    from tabgrasp.switch import crop_origin

    tab_index = scene.target_cable
    hinge = port_hinge(scene, scene.occupied_ports[tab_index])
    # extra_heights and second_look_below have no say once the poses are given
    config = LookConfig(extra_heights=(0.05,), second_look_below=1.0)
    offsets = [(-0.01, config.height), (0.01, config.height)]
    poses = [gantry_pose(hinge + NOMINAL_TIP, 0.2, offset) for offset in offsets]
    cameras = [camera for pose in poses for camera in StereoRig().cameras(pose)]
    truth = scene.keypoints[tab_index]
    origins = [crop_origin(first_prompt(c, hinge).box, 160, c.width, c.height) for c in cameras]
    crop_pixels = np.stack([c.project(truth) - o for c, o in zip(cameras, origins)])
    models = (RecordingSegmenter(), PoseOrderKeypoints(crop_pixels))
    look = look_and_detect(SimulatedRobot(scene).capture, hinge, config, models, offsets=offsets)
    assert look.poses == 2 and len(look.views) == 4
    # Truth: the rendered cameras are the rig's at the two sideways poses, and exact key
    # points in all four views triangulate to the simulator's.
    for view, camera in zip(look.views, cameras):
        np.testing.assert_allclose(view.camera.T_world_camera, camera.T_world_camera, atol=1e-12)
    assert np.linalg.norm(look.detection.keypoints - truth, axis=1).max() < 1e-4
    for bad in [(), [(0.2, 0.03)], [(np.nan, 0.03)], [("left", 0.03)], [(0.01,)]]:
        with pytest.raises(ValueError, match="offsets"):
            check_offsets(bad)
    assert check_offsets([[0.01, 0.03]]) == ((0.01, 0.03),)  # lists become tuples


def test_merged_looks_equal_one_detection_of_all_views(scene):
    from tabgrasp.perception import merge_detections

    tab_index = scene.target_cable
    hinge, views = two_pose_views(scene, tab_index)
    images, cameras = np.stack([v.rgb for v in views]), [v.camera for v in views]
    crop_pixels = np.random.default_rng(3).uniform(60.0, 100.0, size=(4, 5, 2))

    def detect(first: int, count: int, at=hinge):
        models = (RecordingSegmenter(), PerViewKeypoints(crop_pixels[first : first + count]))
        return detect_pulltab(
            images[first : first + count], cameras[first : first + count], at, *models
        )

    joint = detect(0, 4)
    looks = [detect(0, 2), detect(2, 2)]
    merged, used = merge_detections(looks, [cameras[:2], cameras[2:]])
    assert used == [0, 1]
    np.testing.assert_allclose(merged.keypoints, joint.keypoints, atol=1e-12)
    np.testing.assert_array_equal(merged.inliers, joint.inliers)
    np.testing.assert_allclose(merged.confidence, joint.confidence, atol=1e-12)
    assert len(merged.masks) == 4 and merged.crop_origins.shape == (4, 2)
    # a look that found nothing is left out; the other comes back as it was
    lost = detect(0, 2, at=hinge + np.array([0.5, 0.0, 0.0]))
    assert not lost.found
    alone, used = merge_detections([lost, looks[1]], [cameras[:2], cameras[2:]])
    assert used == [1] and alone is looks[1]
    nothing, used = merge_detections([lost, lost], [cameras[:2], cameras[2:]])
    assert used == [] and nothing is lost
    with pytest.raises(ValueError, match="camera"):
        merge_detections(looks, [cameras[:2]])


def test_no_tab_in_view_is_reported_not_raised(scene):
    hinge, pose = rig_pose(scene, 0)
    views = scene.render(pose)
    images = np.stack([v.rgb for v in views])
    far = hinge + np.array([0.5, 0.0, 0.0])  # a port half a metre to the side
    keypoints = FixedKeypoints(np.full((5, 2), 80.0))
    tab = detect_pulltab(images, [v.camera for v in views], far, RecordingSegmenter(), keypoints)
    assert not tab.found and "leaves the image" in tab.failure
    assert np.isnan(tab.keypoints).all() and not tab.ok.any()


def test_target_ports_are_the_targets_seen_as_among_all_ports():
    import dataclasses

    from tabgrasp.bench.pulltabs import PullTabBenchConfig, benchmark_ports

    target_tabs = []
    for index in range(3):  # targets at tabs 2, 0 and 4: a wrong draw order shows
        everything = list(benchmark_ports(index, BENCH_SEED, None))
        targets = list(benchmark_ports(index, BENCH_SEED, None, target_only=True))
        assert len(targets) == 1 and len(everything) > 1
        scene, tab, hinge, appearance = targets[0]
        assert tab == scene.target_cable
        target_tabs.append(tab)
        np.testing.assert_array_equal(hinge, port_hinge(scene, scene.target_port))
        assert everything[tab][1] == tab
        for field in dataclasses.fields(appearance):
            np.testing.assert_array_equal(
                getattr(everything[tab][3], field.name), getattr(appearance, field.name)
            )
    assert max(target_tabs) > 0
    assert PullTabBenchConfig(ports="target").ports == "target"
    with pytest.raises(ValueError, match="ports"):
        PullTabBenchConfig(ports="targets")
    with pytest.raises(ValueError, match="max_tabs_per_scene"):
        PullTabBenchConfig(ports="target", max_tabs_per_scene=1)


def test_second_look_settings_and_confidence_inputs_are_checked():
    from tabgrasp.bench.pulltabs import PullTabBenchConfig
    from tabgrasp.perception.pulltab import PullTab, keypoint_confidence
    from tabgrasp.perception.pulltab.look import LookConfig, is_unsure

    with pytest.raises(ValueError, match="needs extra_heights"):
        PullTabBenchConfig(second_look_below=0.1)
    with pytest.raises(ValueError, match="needs extra_heights"):
        LookConfig(second_look_below=0.1)
    # the benchmark's look is the robot's: a list of heights becomes a tuple
    bench = PullTabBenchConfig(extra_heights=[0.05], second_look_below=0.2)
    assert bench.look == LookConfig(extra_heights=(0.05,), second_look_below=0.2)
    with pytest.raises(ValueError, match="second_look_below"):
        PullTabBenchConfig(extra_heights=(0.05,), second_look_below=1.5)
    for tabs in (0, True, 2.5):
        with pytest.raises(ValueError, match="max_tabs_per_scene"):
            PullTabBenchConfig(max_tabs_per_scene=tabs)
    tab = PullTab(
        True,
        np.zeros((5, 3)),
        np.full(5, 0.5),
        np.ones(5, bool),
        np.zeros((5, 2)),
        np.zeros((2, 5, 2)),
        np.zeros((2, 5, 2)),
    )
    assert not is_unsure(tab, 0.4) and is_unsure(tab, 0.6)
    with pytest.raises(ValueError, match="below"):
        is_unsure(tab, None)
    errors, inliers = np.zeros((5, 4)), np.ones((5, 4), dtype=bool)
    with pytest.raises(ValueError, match="spread"):
        keypoint_confidence(errors, np.ones((5, 4)), inliers, np.ones(5, bool))  # spread (5, V)
    confidence = keypoint_confidence(errors, np.full((4, 5), 3.0), inliers, np.ones(5, bool))
    np.testing.assert_allclose(confidence, np.exp(-0.5))  # agreement 1, spread at its 3 px scale


def test_bad_inputs_raise(scene):
    hinge, pose = rig_pose(scene, 0)
    cameras = StereoRig().cameras(pose)
    images = np.zeros((2, 480, 640, 3), dtype=np.uint8)
    fixed = (RecordingSegmenter(), FixedKeypoints(np.zeros((5, 2))))
    with pytest.raises(ValueError, match="two or more"):
        detect_pulltab(images[:1], cameras[:1], hinge, *fixed)
    with pytest.raises(ValueError, match="uint8"):
        detect_pulltab(images.astype(float), cameras, hinge, *fixed)
    with pytest.raises(ValueError, match="hinge"):
        detect_pulltab(images, cameras, [0.0, np.nan, 0.0], *fixed)
    with pytest.raises(ValueError, match="max_reprojection_px"):
        DetectionConfig(max_reprojection_px=0.0)
    for angle in (-1.0, 90.0, float("nan")):
        with pytest.raises(ValueError, match="min_pair_angle_deg"):
            DetectionConfig(min_pair_angle_deg=angle)


@pytest.mark.slow
@pytest.mark.skipif(torchvision is None, reason="needs torch and torchvision")
def test_the_models_load_after_a_render():
    """Bug fixed: loading the networks after a render crashed the process (Triton's LLVM
    beside Mesa's); the library now keeps Triton out, so the load works and is the same."""
    code = (
        "import numpy as np, tabgrasp.perception as p, tabgrasp.sim as s\n"
        "from tabgrasp.models import SHIPPED_KEYPOINT_WEIGHTS\n"
        "scene = s.make_scene(1)\n"
        "scene.render(s.gantry_pose(scene.keypoints[0, 4], 0.2, (0.0, 0.03)))\n"
        "segmenter, keypoints = p.load_pulltab_models()\n"
        "print(p.load_pulltab_models() == (segmenter, keypoints))\n"
        "one = p.load_pulltab_models(keypoint_weights=SHIPPED_KEYPOINT_WEIGHTS)[1]\n"
        "print(one.header['payload_sha256'] == keypoints.members[0].header['payload_sha256'])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[:2] == ["True", "True"]


@pytest.mark.skipif(torchvision is None, reason="needs torch and torchvision")
def test_given_weights_files_replace_only_their_own_shipped_model(tmp_path):
    from tabgrasp.models import SHIPPED_KEYPOINT_WEIGHTS, KeypointDetector

    shipped_segmenter, shipped_keypoints = load_pulltab_models()
    assert load_pulltab_models() == (shipped_segmenter, shipped_keypoints)  # loaded once
    segmenter, keypoints = load_pulltab_models(keypoint_weights=SHIPPED_KEYPOINT_WEIGHTS)
    assert segmenter is shipped_segmenter
    assert isinstance(keypoints, KeypointDetector)  # one file: that network alone
    assert (
        keypoints.header["payload_sha256"] == shipped_keypoints.members[0].header["payload_sha256"]
    )
    with pytest.raises(ValueError, match="does not exist"):
        load_pulltab_models(segmenter_weights=tmp_path / "missing.pt")
    (tmp_path / "empty.pt").write_bytes(b"")
    with pytest.raises(ValueError, match="not a tabgrasp weights file"):
        load_pulltab_models(keypoint_weights=[tmp_path / "empty.pt", SHIPPED_KEYPOINT_WEIGHTS])


def test_perception_does_not_import_the_simulator():
    code = "import sys, tabgrasp.perception; print('tabgrasp.sim' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.skipif(torchvision is None, reason="needs torch and torchvision")
def test_detection_on_a_held_out_scene_finds_the_tip_within_a_few_mm(scene):
    hinge, pose = rig_pose(scene, scene.target_cable)
    views = scene.render(pose)
    tab = detect_pulltab(np.stack([v.rgb for v in views]), [v.camera for v in views], hinge)
    assert tab.found and tab.ok[4]
    error = np.linalg.norm(tab.keypoints - scene.keypoints[scene.target_cable], axis=1)
    assert error[4] < 3e-3 and np.median(error) < 3e-3
    assert tab.masks[0].shape == (480, 640) and tab.confidence[4] > 0
    vertices, faces = tab.proxy_mesh()
    assert vertices.shape == (5, 3) and faces.max() == 4


@pytest.mark.slow
@pytest.mark.skipif(torchvision is None, reason="needs torch and torchvision")
def test_benchmark_runs_and_summarises(tmp_path):
    from tabgrasp.bench.pulltabs import PullTabBenchConfig, run_pulltabs, summarize_pulltabs

    config = PullTabBenchConfig(max_tabs_per_scene=2)
    summary = run_pulltabs(1, BENCH_SEED + 1, tmp_path, config, progress=False)
    assert summary["tabs"] == 2
    assert set(summary["error_3d_mm"]) == {"k1", "k2", "k3", "k4", "k5", "all"}
    assert (tmp_path / "summary.json").is_file() and (tmp_path / "detections.png").is_file()
    # The per-axis split is of the same error vectors as the norms.
    rows = [r for r in json.loads((tmp_path / "tabs.json").read_text()) if r["found"]]
    xyz = np.array([r["error_3d_xyz_mm"] for r in rows])
    norms = np.array([r["error_3d_mm"] for r in rows])
    np.testing.assert_allclose(np.linalg.norm(xyz, axis=-1), norms, atol=2e-5)
    assert summary["error_3d_axes_mm"]["k5"]["median_abs"] == pytest.approx(
        np.median(np.abs(xyz[:, 4]), axis=0), abs=1e-4
    )
    # A tab that got a second look has four views beside the others' two (a fixed bug: the
    # summary stacked the per-view errors and failed on mixed view counts).
    second = dict(rows[0], poses=2)
    for key in ("error_2d_first_px", "error_2d_refined_px", "iou_first", "iou_refined"):
        second[key] = rows[0][key] * 2
    mixed = summarize_pulltabs(rows + [second])
    assert mixed["error_2d_refined_px"]["k5"]["n"] == 2 * len(rows) + 4
    assert mixed["iou_refined"]["n"] == 2 * len(rows) + 4
    assert mixed["tabs_seen_from_more_poses"] == 1
    # Every mask is in exactly one of the style groups.
    groups = summary["groups"]
    style_masks = groups["loop"]["iou_refined"]["n"] + groups["solid"]["iou_refined"]["n"]
    assert style_masks == summary["iou_refined"]["n"]
    # Ports 0-2 and 15-17 of the 18 are the edge ports; every tab is in one port group.
    placed = [dict(rows[0], port=p) for p in (0, 2, 3, 14, 15, 17)]
    by_place = summarize_pulltabs(placed)["groups"]
    assert (by_place["edge_ports"]["tabs"], by_place["middle_ports"]["tabs"]) == (4, 2)
    # A scene whose worker crashed is listed, and counted nowhere else.
    crashed = {"scene_index": 1, "scene_seed": 99, "reason": "crashed"}
    with_crash = summarize_pulltabs([*rows, {**crashed, "index": 1}])
    assert with_crash.pop("failed_scenes") == [crashed]
    without = summarize_pulltabs(rows)
    assert without.pop("failed_scenes") == [] and with_crash == without
    truth = run_pulltabs(
        1,
        BENCH_SEED + 1,
        None,
        PullTabBenchConfig(masks="truth", max_tabs_per_scene=1),
        progress=False,
    )
    assert truth["iou_first"]["median"] == pytest.approx(1.0)


@pytest.mark.slow
@pytest.mark.skipif(torchvision is None, reason="needs torch and torchvision")
def test_benchmark_repeats_itself_and_names_its_machine(tmp_path):
    """The same seed in one process gives the same tabs, bit for bit, second look included
    (every tab takes it here). Across machines the floats may differ (a rerun on another
    session's machine once moved one confidence across the threshold), so the summary names
    the CPU and the versions."""
    from tabgrasp.bench.pulltabs import PullTabBenchConfig, run_pulltabs

    config = PullTabBenchConfig(max_tabs_per_scene=1, extra_heights=(0.05,), second_look_below=1.0)
    runs = []
    for name in ("first", "again"):
        summary = run_pulltabs(1, BENCH_SEED + 3, tmp_path / name, config, progress=False)
        rows = json.loads((tmp_path / name / "tabs.json").read_text())
        for row in rows:  # the clock is the one thing allowed to differ
            del row["seconds"], row["cpu_seconds"]
        runs.append(rows)
    assert runs[0] == runs[1] and runs[0][0]["poses"] == 2
    environment = summary["run"]["environment"]
    assert environment["cpu"]["model"] and environment["threads"] >= 1
    assert environment["torch"] and environment["numpy"] == np.__version__


@pytest.mark.slow
@pytest.mark.skipif(torchvision is None, reason="needs torch and torchvision")
def test_bench_pulltabs_runs_the_weights_it_is_given(tmp_path, capsys):
    from tabgrasp.cli import main
    from tabgrasp.models.keypoints import SHIPPED_KEYPOINT_WEIGHTS, KeypointDetector
    from tabgrasp.models.pulltab_seg import PullTabSegmenter

    segmenter, keypoints = tmp_path / "seg.pt", tmp_path / "kp.pt"
    PullTabSegmenter.load().save(segmenter, metadata={"command": "a segmenter copy"})
    KeypointDetector.load().save(keypoints, metadata={"command": "a key point copy"})
    out = tmp_path / "bench"
    common = ["bench", "pulltabs", "--scenes", "1", "--seed", str(BENCH_SEED + 2), "--quiet"]
    common += ["--max-tabs-per-scene", "1"]
    weights = ["--segmenter-weights", str(segmenter), "--keypoint-weights", str(keypoints)]
    assert main([*common, *weights, "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["tabs"] == 1
    models = summary["run"]["models"]
    assert [m["command"] for m in models] == ["a segmenter copy", "a key point copy"]
    assert models[0]["payload_sha256"] == PullTabSegmenter.load(segmenter).header["payload_sha256"]
    assert [m["runtime"] for m in models] == ["onnxruntime", "onnxruntime"]  # what served them
    # repeated: an ensemble of the files given, each member described
    pair = [
        "--keypoint-weights",
        str(keypoints),
        "--keypoint-weights",
        str(SHIPPED_KEYPOINT_WEIGHTS),
    ]
    assert main([*common, *pair, "--out", str(out)]) == 0
    models = json.loads((out / "summary.json").read_text())["run"]["models"]
    assert models[1]["class"] == "KeypointEnsemble" and models[1]["mirrored"] == [True, True]
    assert [m["command"] for m in models[1]["members"]] == [
        "a key point copy",
        KeypointDetector.load().header["metadata"]["command"],
    ]
    assert main([*common, "--keypoint-weights", str(tmp_path / "missing.pt")]) == 2
    assert "missing.pt does not exist" in capsys.readouterr().err
    assert main([*common, "--masks", "truth", "--segmenter-weights", str(segmenter)]) == 2
    assert "no use with --masks truth" in capsys.readouterr().err
