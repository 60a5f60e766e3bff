"""The rig file's schema check (``load_rig``): every wrong file is a ValueError naming the file
and the field. A hand-made rig, so no simulation is needed (the calibrated rigs' round trip is
in test_calibration.py)."""

import json

import numpy as np
import pytest

pytest.importorskip("cv2")

from tabgrasp.calibration import load_rig, save_rig  # noqa: E402
from tabgrasp.calibration.rigfile import SCHEMA, CalibratedCamera, RigCalibration  # noqa: E402

K = np.array([[600.0, 0.0, 319.5], [0.0, 610.0, 239.5], [0.0, 0.0, 1.0]])


def _camera(name, x):
    T = np.eye(4)
    T[0, 3] = x
    dist = np.array([0.1, -0.05, 0.001, 0.002, 0.01])
    return CalibratedCamera(name, K, dist, 640, 480, T, 0.21)


def _rig():
    T_world_switch = np.eye(4)
    T_world_switch[:3, 3] = [0.01, 0.3, -0.02]
    return RigCalibration(
        cameras=(_camera("left", -0.03), _camera("right", 0.03)),
        stereo_rms_px=0.35,
        T_world_switch=T_world_switch,
        switch_rms_px=0.4,
        info={"seed": 7},
    )


def test_a_hand_made_rig_round_trips(tmp_path):
    loaded = load_rig(save_rig(_rig(), tmp_path / "rig.json"))
    assert [c.name for c in loaded.cameras] == ["left", "right"]
    for camera, x in zip(loaded.cameras, (-0.03, 0.03)):
        np.testing.assert_array_equal(camera.K, K)
        assert (camera.width, camera.height, camera.rms_px) == (640, 480, 0.21)
        assert camera.T_rig_camera[0, 3] == x
    assert loaded.baseline == pytest.approx(0.06, abs=1e-15)
    assert (loaded.stereo_rms_px, loaded.switch_rms_px, loaded.info) == (0.35, 0.4, {"seed": 7})
    np.testing.assert_array_equal(loaded.T_world_switch[:3, 3], [0.01, 0.3, -0.02])


def test_a_missing_or_unreadable_file_names_itself(tmp_path):
    missing = tmp_path / "none.json"
    with pytest.raises(ValueError, match=f"{missing}: not found"):
        load_rig(missing)
    for name, content in (("bad.json", b"{ not json"), ("latin.json", b"\xff\xfe{}")):
        (tmp_path / name).write_bytes(content)
        with pytest.raises(ValueError, match=f"{tmp_path / name}: not readable JSON"):
            load_rig(tmp_path / name)


def _set(*path_and_value):
    *path, value = path_and_value

    def mutate(d):
        for key in path[:-1]:
            d = d[key]
        d[path[-1]] = value

    return mutate


def _drop(*path):
    def mutate(d):
        for key in path[:-1]:
            d = d[key]
        del d[path[-1]]

    return mutate


NAN, INF = float("nan"), float("inf")
BROKEN = [
    (_set("schema", "other/1"), f"schema must be '{SCHEMA}', got 'other/1'"),
    (_set("schema", "tabgrasp.rig/2"), "got 'tabgrasp.rig/2'"),
    (_drop("schema"), "got None"),
    (_drop("cameras"), "missing field cameras$"),
    (_drop("stereo_rms_px"), "missing field stereo_rms_px"),
    (_drop("T_world_switch"), "missing field T_world_switch"),
    (_drop("opencv_version"), "missing field opencv_version"),
    (_drop("cameras", 0, "K"), r"missing field cameras\[0\]\.K"),
    (_drop("cameras", 1, "T_rig_camera"), r"missing field cameras\[1\]\.T_rig_camera"),
    (_set("cameras", 0, 3), r"cameras\[0\] must be a JSON object"),
    (_set("cameras", [None]), "two cameras"),
    (_set("cameras", {"left": 1}), "two cameras"),
    (_set("cameras", 1, "dist", [0.1, 0.0]), r"cameras\[1\]\.dist must have shape \(5\)"),
    (_set("cameras", 0, "K", [[1, 0, 0], [0, 1, 0]]), r"cameras\[0\]\.K must have shape \(3, 3\)"),
    (_set("cameras", 0, "T_rig_camera", np.eye(4)[:3].tolist()), r"must have shape \(4, 4\)"),
    (_set("cameras", 0, "image_size", [640.5, 480]), "positive integers"),
    (_set("cameras", 0, "image_size", [640]), "positive integers"),
    (_set("cameras", 1, "image_size", [0, 480]), "positive integers"),
    (_set("cameras", 1, "image_size", [INF, 480]), "positive integers"),
    (_set("cameras", 1, "image_size", [True, 480]), "positive integers"),
    (_set("cameras", 0, "K", 0, 0, NAN), r"cameras\[0\]\.K contains NaN"),
    (_set("cameras", 0, "K", 0, 0, -600.0), "positive focal"),
    (_set("cameras", 0, "K", 2, 0, 0.5), r"last row \(0, 0, 1\)"),
    (_set("cameras", 1, "dist", 0, INF), r"cameras\[1\]\.dist contains NaN or infinite"),
    (_set("cameras", 0, "T_rig_camera", 0, 0, 2.0), "not a rigid transform"),
    (_set("cameras", 0, "T_rig_camera", 3, 0, 1.0), r"last row \(0, 0, 0, 1\)"),
    (_set("T_world_switch", [[NAN] * 4] * 4), "T_world_switch contains NaN"),
    (_set("stereo_rms_px", INF), "stereo_rms_px must be a finite number"),
    (_set("switch_rms_px", -0.1), "switch_rms_px must be a finite number >= 0"),
    (_set("cameras", 1, "rms_px", "0.2"), r"cameras\[1\]\.rms_px must be a finite number"),
    (_set("cameras", 0, "name", 5), r"cameras\[0\]\.name must be a string"),
    (_set("opencv_version", None), "opencv_version must be a string"),
    (_set("info", [1, 2]), "info must be a JSON object"),
]


@pytest.mark.parametrize("mutate, message", BROKEN)
def test_each_broken_field_is_named_with_the_file(tmp_path, mutate, message):
    broken = _rig().to_dict()
    mutate(broken)
    path = tmp_path / "rig.json"
    path.write_text(json.dumps(broken))  # json writes NaN / Infinity, which json.loads reads
    with pytest.raises(ValueError, match=message) as raised:
        load_rig(path)
    assert str(raised.value).startswith(f"rig file {path}: ")


def test_the_top_level_must_be_an_object(tmp_path):
    path = tmp_path / "rig.json"
    path.write_text("[1, 2]")
    with pytest.raises(ValueError, match="top level must be a JSON object, got list"):
        load_rig(path)
