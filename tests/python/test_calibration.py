"""Rig calibration in simulation against the simulator's truth (issue 28, item 1).

Two calibrated rigs are shared by the tests: the default lens (distortion, principal point
offsets, sensor noise) on 12 board poses, and a noiseless pinhole on 10. The tolerances are
a little above what seeds 0-4 measure (docs/calibration.md) and below what a planted error
gives (the last tests check that).
"""

import json

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")
pytest.importorskip("mujoco")

from tabgrasp import Camera  # noqa: E402
from tabgrasp.calibration import (  # noqa: E402
    ChArUcoBoard,
    calibrate_rig,
    detect_board,
    load_rig,
    save_rig,
)
from tabgrasp.rig import gantry_pose  # noqa: E402
from tabgrasp.sim.calibration_run import simulate_calibration  # noqa: E402
from tabgrasp.sim.calibration_scene import Lens  # noqa: E402


@pytest.fixture(scope="module")
def distorted():
    return simulate_calibration(seed=0, boards=12)


@pytest.fixture(scope="module")
def ideal():
    return simulate_calibration(seed=1, boards=10, lens=Lens.ideal())


def test_distorted_lens_recovers_intrinsics_and_baseline(distorted):
    rig, errors = distorted
    for camera in errors["cameras"]:
        assert camera["rms_px"] < 0.3  # the target
        for key in ("fx_error_px", "fy_error_px", "cx_error_px", "cy_error_px"):
            assert abs(camera[key]) < 1.0, (camera["name"], key, camera[key])
        # k1 is recovered to 10 % (it is -0.05 .. -0.06); the rest act through the field below.
        assert abs(camera["dist"][0] - camera["dist_true"][0]) < 0.1 * abs(camera["dist_true"][0])
        assert camera["distortion_error_rms_px"] < 0.3
    assert errors["stereo_rms_px"] < 0.3
    assert abs(errors["baseline_error_mm"]) < 0.3
    assert errors["relative_rotation_error_deg"] < 0.1
    assert rig.info["stereo_views"] >= 10


def test_distortion_correction_matches_where_the_boards_were(distorted):
    """The estimated model undistorts pixels where the true one does, inside the image area
    the boards covered (outside it the polynomial is extrapolated)."""
    rig, errors = distorted
    from tabgrasp.calibration import ideal_pixels

    u, v = np.meshgrid(np.linspace(120, 520, 21), np.linspace(90, 390, 16))
    grid = np.column_stack([u.ravel(), v.ravel()])
    for side, camera in enumerate(rig.cameras):
        true_K = Lens().K(_nominal_rig(), side)
        true = ideal_pixels(grid, true_K, Lens().dist[side]) - grid
        est = ideal_pixels(grid, camera.K, camera.dist) - grid
        assert np.abs(est - true).max() < 0.3, camera.name


def test_ideal_lens_recovers_K_and_baseline(ideal):
    rig, errors = ideal
    f = _nominal_rig().K[0, 0]
    for camera in errors["cameras"]:
        assert abs(camera["fx_error_px"]) < 0.005 * f and abs(camera["fy_error_px"]) < 0.005 * f
        assert abs(camera["cx_error_px"]) < 0.005 * 319.5
        assert abs(camera["cy_error_px"]) < 0.005 * 239.5
        assert np.abs(camera["dist"]).max() < 0.02  # nothing was applied
    assert abs(errors["baseline_error_mm"]) < 0.1


def test_switch_pose_from_markers_matches_truth(distorted):
    rig, errors = distorted
    assert rig.T_world_switch is not None
    assert errors["switch_position_error_mm"] < 0.5
    assert errors["switch_rotation_error_deg"] < 0.1
    assert errors["switch_rms_px"] < 0.5
    # The true pose is a few mm and tenths of a degree off nominal: the estimate found it.
    assert not np.allclose(rig.T_world_switch, np.eye(4), atol=1e-3)


def test_rig_file_round_trips_and_projects_like_the_truth(distorted, tmp_path):
    rig, errors = distorted
    path = save_rig(rig, tmp_path / "rig.json")
    loaded = load_rig(path)
    assert json.loads(path.read_text())["opencv_version"] == cv2.__version__
    np.testing.assert_allclose(loaded.T_world_switch, rig.T_world_switch)
    for a, b in zip(loaded.cameras, rig.cameras):
        np.testing.assert_allclose(a.K, b.K)
        np.testing.assert_allclose(a.dist, b.dist)
        np.testing.assert_allclose(a.T_rig_camera, b.T_rig_camera)
    T_world_rig = gantry_pose((0.05, 0.0, 0.0), distance=0.2)
    cameras = loaded.pinhole_cameras(T_world_rig)
    assert all(isinstance(c, Camera) for c in cameras)
    points = np.random.default_rng(3).uniform([0.01, -0.05, -0.02], [0.09, 0.0, 0.02], (200, 3))
    nominal = _nominal_rig()
    for side, (camera, T) in enumerate(zip(cameras, nominal.camera_poses(T_world_rig))):
        true = Camera(Lens().K(nominal, side), T, nominal.width, nominal.height)
        error = np.linalg.norm(camera.project(points) - true.project(points), axis=1)
        assert error.max() < _projection_bound(errors["cameras"][side]), (side, error.max())


def test_a_planted_rotation_breaks_the_projection_check(distorted):
    """The projection tolerance is tight enough to see a 0.5 degree camera mounting error."""
    rig, errors = distorted
    from dataclasses import replace

    from scipy.spatial.transform import Rotation

    tilted = rig.cameras[0].T_rig_camera.copy()
    tilted[:3, :3] = Rotation.from_euler("y", 0.5, degrees=True).as_matrix() @ tilted[:3, :3]
    bad = replace(rig, cameras=(replace(rig.cameras[0], T_rig_camera=tilted), rig.cameras[1]))
    T_world_rig = gantry_pose((0.0, 0.0, 0.0), distance=0.2)
    nominal = _nominal_rig()
    point = np.array([[0.0, -0.01, 0.0]])
    true = Camera(Lens().K(nominal, 0), nominal.camera_poses(T_world_rig)[0], 640, 480)
    error = np.linalg.norm(bad.pinhole_cameras(T_world_rig)[0].project(point) - true.project(point))
    assert error > _projection_bound(errors["cameras"][0])


def test_no_board_in_view_is_a_clear_error():
    board = ChArUcoBoard()
    blank = np.full((480, 640, 3), 128, np.uint8)
    with pytest.raises(ValueError, match="found 0 board corners"):
        detect_board(blank, board)
    with pytest.raises(ValueError, match="board was found in 0 of 4 left images"):
        calibrate_rig([(blank, blank)] * 4, board)
    with pytest.raises(ValueError, match="uint8"):
        detect_board(np.zeros((480, 640)), board)


def test_cli_writes_a_rig_file_that_loads(tmp_path):
    from tabgrasp.cli import main

    out = tmp_path / "rig.json"
    assert main(["calibrate", "--out", str(out), "--boards", "6", "--seed", "2"]) == 0
    assert len(load_rig(out).pinhole_cameras(np.eye(4))) == 2
    summary = json.loads((tmp_path / "rig.errors.json").read_text())
    assert {"baseline_error_mm", "switch_position_error_mm", "cameras"} <= summary.keys()


def _nominal_rig():
    from tabgrasp.rig import StereoRig

    return StereoRig()


def _projection_bound(camera: dict) -> float:
    """What the camera's measured errors allow a pixel to move by: principal point, focal
    length over the half-image, mounting rotation, plus 0.3 px for the rig frame's own
    orientation (the bisector of both cameras' axes) and the lens model."""
    f = _nominal_rig().K[0, 0]
    principal = np.hypot(camera["cx_error_px"], camera["cy_error_px"])
    focal = max(abs(camera["fx_error_px"]), abs(camera["fy_error_px"])) * 0.5
    return principal + focal + f * np.radians(camera["rotation_error_deg"]) + 0.3
