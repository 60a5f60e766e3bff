"""The synthetic pull tab data set (tabgrasp.datasets): what is written and read, augmentation."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from tabgrasp.cli import main  # noqa: E402
from tabgrasp.datasets import (  # noqa: E402
    Augmentation,
    PullTabDataConfig,
    PullTabDataset,
    generate_pulltab_dataset,
    read_manifest,
    read_shard,
)
from tabgrasp.datasets.pulltab_dataset import flip_sample, shift_sample  # noqa: E402
from tabgrasp.datasets.pulltab_format import FIELDS, MANIFEST_NAME  # noqa: E402
from tabgrasp.perception.prompts import refined_prompt  # noqa: E402

N = 12
SEED = 3
# One pose per scene (18 candidate tabs) and 5-sample shards: one scene, three shards.
CONFIG = PullTabDataConfig(poses_per_scene=1, shard_size=5)


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("pulltabs")
    generate_pulltab_dataset(N, SEED, out, CONFIG, progress=False)
    return out


def all_arrays(root):
    manifest = read_manifest(root)
    shards = [read_shard(root, s["file"]) for s in manifest["shards"]]
    return {name: np.concatenate([s[name] for s in shards]) for name in FIELDS}


def test_manifest_describes_the_files(dataset_dir):
    manifest = read_manifest(dataset_dir)
    assert manifest["n_samples"] == N and manifest["seed"] == SEED
    assert [s["n_samples"] for s in manifest["shards"]] == [5, 5, 2]
    assert manifest["image_size"] == [640, 480] and manifest["crop_size"] == 160
    counts = manifest["counts"]
    assert counts["loop"] + counts["solid"] == N and counts["scenes"] == 1
    assert len(manifest["scene_seeds"]) == 1
    arrays = all_arrays(dataset_dir)
    for name, (shape, dtype, _) in FIELDS.items():
        shape = tuple(160 if s == "S" else s for s in shape)
        assert arrays[name].shape == (N, *shape) and arrays[name].dtype == np.dtype(dtype)


def test_written_samples_agree_with_their_cameras(dataset_dir):
    """Key points are the projections of the world key points; masks hold the tab."""
    arrays = all_arrays(dataset_dir)
    for i in range(N):
        K, T = arrays["K"][i], arrays["T_world_camera"][i]
        camera_points = (arrays["keypoints_world"][i] - T[:3, 3]) @ T[:3, :3]
        pixels = camera_points[:, :2] / camera_points[:, 2:] * [K[0, 0], K[1, 1]] + K[:2, 2]
        crop = pixels - arrays["crop_offset"][i]
        np.testing.assert_allclose(arrays["keypoints"][i], crop, atol=1e-3)
        box = arrays["prompt_box"][i]
        assert (box[:2] >= 0).all() and (box[2:] <= 159).all()
        # Every tab lies inside the region the first prompt expects.
        assert (crop >= box[:2] - 1).all() and (crop <= box[2:] + 1).all()
        mask = arrays["mask"][i]
        assert mask.sum() >= CONFIG.min_mask_pixels
        rows, cols = np.nonzero(mask)
        for (u, v), seen in zip(arrays["keypoints"][i], arrays["visible"][i]):
            if seen:  # a visible key point is on (or at the edge of) its tab's mask
                assert np.min(np.hypot(cols - u, rows - v)) <= 2.0
    assert arrays["visible"].mean() > 0.5
    assert arrays["centred"].sum() >= 2  # both cameras saw the tab the pose was taken for


def test_loader_yields_what_was_written(dataset_dir):
    written = all_arrays(dataset_dir)
    dataset = PullTabDataset(dataset_dir, cache_shards=1)
    assert len(dataset) == N
    for i in range(N):
        raw = dataset.raw(i)
        for name in FIELDS:
            assert np.array_equal(raw[name], written[name][i]), name
            assert raw[name].dtype == written[name].dtype
        item = dataset[i]
        image = (item["image"].numpy().transpose(1, 2, 0) * 255.0).round().astype(np.uint8)
        assert np.array_equal(image, written["image"][i])
        assert np.array_equal(item["mask"].numpy(), written["mask"][i])
        assert np.array_equal(item["keypoints"].numpy(), written["keypoints"][i])
        assert np.array_equal(item["visible"].numpy(), written["visible"][i])
        assert np.array_equal(item["prompt_box"].numpy(), written["prompt_box"][i])
        assert np.array_equal(item["prompt_points"].numpy(), written["prompt_points"][i])
        assert item["index"].item() == i
    batch = next(iter(torch.utils.data.DataLoader(dataset, batch_size=4)))
    assert batch["image"].shape == (4, 3, 160, 160) and batch["keypoints"].shape == (4, 5, 2)


def test_same_seed_same_data_set_also_from_the_command_line(dataset_dir, tmp_path):
    again = tmp_path / "again"
    code = main(
        ["data", "pulltabs", "--n", str(N), "--seed", str(SEED), "--out", str(again)]
        + ["--poses-per-scene", "1", "--quiet"]
    )
    assert code == 0
    # The CLI writes the default 500-sample shards: compare the samples, not the files.
    first, second = all_arrays(dataset_dir), all_arrays(again)
    for name in FIELDS:
        assert np.array_equal(first[name], second[name]), name
    manifests = [json.loads((d / MANIFEST_NAME).read_text()) for d in (dataset_dir, again)]
    assert manifests[0]["scene_seeds"] == manifests[1]["scene_seeds"]
    other = tmp_path / "other"
    generate_pulltab_dataset(2, SEED + 1, other, CONFIG, progress=False)
    assert read_manifest(other)["scene_seeds"] != manifests[0]["scene_seeds"]


def float_sample(dataset, index):
    raw = dataset.raw(index)
    return {
        "image": raw["image"].astype(np.float32) / 255.0,
        "mask": raw["mask"],
        "keypoints": raw["keypoints"],
        "visible": raw["visible"],
        "prompt_box": raw["prompt_box"],
        "prompt_points": raw["prompt_points"],
    }


def test_a_shift_moves_key_points_with_the_image_content(dataset_dir):
    sample = float_sample(PullTabDataset(dataset_dir), 0)
    du, dv = 7, -5
    moved = shift_sample(sample, du, dv)
    np.testing.assert_array_equal(moved["keypoints"], sample["keypoints"] + [du, dv])
    np.testing.assert_array_equal(moved["prompt_box"], sample["prompt_box"] + [du, dv, du, dv])
    np.testing.assert_array_equal(moved["prompt_points"], sample["prompt_points"] + [du, dv])
    # The content itself moved by exactly (du, dv) ...
    np.testing.assert_array_equal(moved["image"][0:150, 7:160], sample["image"][5:155, 0:153])
    np.testing.assert_array_equal(moved["mask"][0:150, 7:160], sample["mask"][5:155, 0:153])
    # ... and what came in from outside is empty.
    assert not moved["image"][:, :7].any() and not moved["mask"][155:].any()


def test_a_flip_mirrors_and_renames_the_key_points(dataset_dir):
    sample = float_sample(PullTabDataset(dataset_dir), 1)
    flipped = flip_sample(sample)
    np.testing.assert_array_equal(flipped["image"], sample["image"][:, ::-1])
    mirrored = sample["keypoints"].astype(np.float64)
    mirrored[:, 0] = 159 - mirrored[:, 0]
    np.testing.assert_array_equal(flipped["keypoints"], mirrored[[1, 0, 3, 2, 4]])
    assert np.array_equal(flip_sample(flipped)["keypoints"], sample["keypoints"])


def test_augmented_key_points_stay_on_the_same_content(dataset_dir):
    """Photometric changes aside, the mask around each key point moves with it."""
    geometric = Augmentation(occlusion_probability=0.0)
    plain = PullTabDataset(dataset_dir)
    augmented = PullTabDataset(dataset_dir, augment=geometric, seed=1)
    for i in range(N):
        before, after = plain[i], augmented[i]
        assert after["image"].shape == before["image"].shape
        assert 0.0 <= after["image"].min() and after["image"].max() <= 1.0
        shift = None
        for flipped in (False, True):
            k = before["keypoints"].numpy().copy()
            if flipped:
                k[:, 0] = 159 - k[:, 0]
                k = k[[1, 0, 3, 2, 4]]
            delta = after["keypoints"].numpy() - k
            if np.allclose(delta, np.round(delta[0]), atol=0):
                shift, was_flipped = np.round(delta[0]).astype(int), flipped
        assert shift is not None and (np.abs(shift) <= geometric.max_shift).all()
        mask = before["mask"].numpy()
        mask = mask[:, ::-1] if was_flipped else mask
        expected = shift_sample(
            {**float_sample(plain, i), "mask": mask, "image": np.zeros((160, 160, 3))}, *shift
        )["mask"]
        assert np.array_equal(after["mask"].numpy(), expected)
    # Seeded: the same seed, epoch and index give the same draw; a new epoch another.
    again = PullTabDataset(dataset_dir, augment=geometric, seed=1)
    assert torch.equal(again[3]["image"], augmented[3]["image"])
    again.set_epoch(1)
    assert not torch.equal(again[3]["image"], augmented[3]["image"])


def test_occlusion_clears_the_mask_and_hides_covered_key_points(dataset_dir):
    occluding = Augmentation(max_shift=0, flip_probability=0.0, occlusion_probability=1.0)
    plain = PullTabDataset(dataset_dir)
    augmented = PullTabDataset(dataset_dir, augment=occluding, seed=2)
    for i in range(N):
        before, after = plain[i], augmented[i]
        assert torch.equal(after["keypoints"], before["keypoints"])
        assert not (after["mask"] & ~before["mask"]).any()  # only ever removed
        assert not (after["visible"] & ~before["visible"]).any()


def _rig_heights(root):
    """Height of the rig above the centred tab's tip, per centred sample (m)."""
    arrays = all_arrays(root)
    centred = arrays["centred"]
    return (arrays["T_world_camera"][:, 2, 3] - arrays["keypoints_world"][:, 4, 2])[centred]


def test_heights_option_puts_the_rig_that_high_above_the_tip(dataset_dir, tmp_path, capsys):
    """``--heights LOW HIGH``: every centred pose's cameras sit that high above its tab's tip
    (the cameras only translate, so their height is the rig's); the default range is lower."""
    out = tmp_path / "high"
    argv = ["data", "pulltabs", "--n", "6", "--seed", str(SEED), "--out", str(out)]
    assert main([*argv, "--poses-per-scene", "2", "--heights", "0.06", "0.08", "--quiet"]) == 0
    assert read_manifest(out)["generator"]["offset_z_range"] == [0.06, 0.08]
    high = _rig_heights(out)
    assert high.size and np.all((high >= 0.06 - 1e-9) & (high <= 0.08 + 1e-9))
    default = _rig_heights(dataset_dir)
    assert default.size and np.all((default >= -0.01 - 1e-9) & (default <= 0.05 + 1e-9))
    capsys.readouterr()
    assert main([*argv[:-1], str(tmp_path / "bad"), "--heights", "0.05", "0.01"]) == 2
    assert "--heights" in capsys.readouterr().err and not (tmp_path / "bad").exists()


def test_edge_ports_are_the_three_at_either_end_of_the_row():
    from tabgrasp.sim import SceneConfig
    from tabgrasp.switch import ROW_PORTS, is_edge_port

    assert ROW_PORTS == SceneConfig().n_columns
    edge = is_edge_port(np.arange(ROW_PORTS))
    np.testing.assert_array_equal(np.flatnonzero(edge), [0, 1, 2, 15, 16, 17])
    assert is_edge_port(2) is True and is_edge_port(3) is False


def test_refined_prompt_is_the_papers_rule():
    keypoints = np.array([[10.0, 20], [30, 20], [12, 60], [28, 60], [20, 70]])
    prompt = refined_prompt(np.array([0.0, 0, 50, 80]), keypoints)
    np.testing.assert_array_equal(prompt.points, [[20, 40], [16, 65], [24, 65]])
    np.testing.assert_array_equal(prompt.labels, [0, 1, 1])


def test_bad_arguments_raise(dataset_dir, tmp_path):
    for n, seed in ((0, 0), (2.5, 0), (2, -1), (True, 0)):
        with pytest.raises(ValueError):
            generate_pulltab_dataset(n, seed, tmp_path / "x", CONFIG, progress=False)
    with pytest.raises(ValueError):  # already holds a data set
        generate_pulltab_dataset(1, 0, dataset_dir, CONFIG, progress=False)
    a_file = tmp_path / "file"
    a_file.write_text("")
    with pytest.raises(ValueError):
        generate_pulltab_dataset(1, 0, a_file, CONFIG, progress=False)
    for changes in (
        {"crop_size": 1000},
        {"poses_per_scene": 0},
        {"distance_range": (0.3, 0.1)},
        {"offset_z_range": (0.0, float("inf"))},
    ):
        with pytest.raises(ValueError):
            dataclasses.replace(CONFIG, **changes)
    with pytest.raises(ValueError):
        PullTabDataset(tmp_path)  # no manifest
    with pytest.raises(ValueError):
        PullTabDataset(dataset_dir, augment="yes")
    with pytest.raises(ValueError):
        Augmentation(max_shift=-1)
    with pytest.raises(IndexError):
        PullTabDataset(dataset_dir)[N]
    with pytest.raises(ValueError):
        refined_prompt(np.zeros(4), np.zeros((4, 2)))
    broken = tmp_path / "broken"
    broken.mkdir()
    manifest = json.loads((dataset_dir / MANIFEST_NAME).read_text())
    (broken / MANIFEST_NAME).write_text(json.dumps({**manifest, "version": 99}))
    with pytest.raises(ValueError):
        read_manifest(broken)
    (broken / MANIFEST_NAME).write_text(json.dumps(manifest))  # shards missing
    with pytest.raises(ValueError):
        read_manifest(broken)


@pytest.mark.slow
def test_a_killed_generation_resumes_to_the_data_of_a_whole_one(tmp_path):
    """SIGKILL a generation once a shard is written, resume it: every array as in one run."""
    import os
    import signal
    import subprocess
    import sys
    import time

    config = "PullTabDataConfig(poses_per_scene=1, shard_size=4)"
    code = (
        "import sys\nfrom tabgrasp.datasets import PullTabDataConfig, generate_pulltab_dataset\n"
        f"generate_pulltab_dataset(24, 3, sys.argv[1], {config}, progress=False,"
        " resume=sys.argv[2] == 'resume')\n"
    )
    killed = tmp_path / "killed"
    run = subprocess.Popen([sys.executable, "-c", code, str(killed), "fresh"])
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and run.poll() is None:
        if (killed / "progress.json").exists():
            os.kill(run.pid, signal.SIGKILL)
            break
        time.sleep(0.05)
    run.wait()
    assert run.returncode == -signal.SIGKILL, "the generation finished before it was killed"
    with pytest.raises(ValueError, match="already holds"):
        generate_pulltab_dataset(24, 3, killed, CONFIG, progress=False)
    subprocess.run([sys.executable, "-c", code, str(killed), "resume"], check=True)
    whole = tmp_path / "whole"
    subprocess.run([sys.executable, "-c", code, str(whole), "fresh"], check=True)
    assert not (killed / "progress.json").exists()
    a, b = all_arrays(killed), all_arrays(whole)
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    manifests = [json.loads((f / "manifest.json").read_text()) for f in (killed, whole)]
    assert manifests[0]["counts"] == manifests[1]["counts"]
    assert manifests[0]["scene_seeds"] == manifests[1]["scene_seeds"]


def _oldest_worker(pid: int, timeout_s: float) -> int | None:
    """The first worker process the run ``pid`` started (the one given scene 0), once there."""
    import time
    from pathlib import Path

    deadline = time.monotonic() + timeout_s
    children = Path(f"/proc/{pid}/task/{pid}/children")
    while time.monotonic() < deadline and children.exists():
        pids = [int(p) for p in children.read_text().split()]
        workers = [p for p in pids if "resource_tracker" not in _cmdline(p)]
        if workers:  # field 22 of stat: the start time, in clock ticks since boot
            return min(workers, key=lambda p: int(_stat(p).rsplit(")", 1)[1].split()[19]))
        time.sleep(0.02)
    return None


def _cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as handle:
            return handle.read().decode(errors="replace")
    except OSError:
        return ""


def _stat(pid: int) -> str:
    with open(f"/proc/{pid}/stat") as handle:
        return handle.read()


@pytest.mark.slow
def test_a_worker_killed_mid_scene_is_recorded_and_the_generation_goes_on(tmp_path):
    """SIGKILL the worker rendering scene 0 of ``tabgrasp data pulltabs --workers 2``: the run
    ends normally, the manifest names scene 0 as crashed, and the data set holds exactly the
    samples of an uninterrupted run without scene 0's (its place filled by the next scenes)."""
    import os
    import signal
    import subprocess
    import sys

    from tabgrasp.datasets import training_scene_seed

    out = tmp_path / "killed"
    command = [sys.executable, "-c", "import sys; from tabgrasp.cli import main; sys.exit(main())"]
    command += ["data", "pulltabs", "--n", str(N), "--seed", str(SEED), "--out", str(out)]
    run = subprocess.Popen([*command, "--poses-per-scene", "1", "--workers", "2", "--quiet"])
    try:
        worker = _oldest_worker(run.pid, timeout_s=120)
        assert worker is not None, "the run started no worker"
        os.kill(worker, signal.SIGKILL)
        assert run.wait(timeout=600) == 0
    finally:
        if run.poll() is None:
            run.kill()
    manifest = read_manifest(out)
    crashed_seed = training_scene_seed(SEED, 0)
    assert manifest["failed_scenes"] == [
        {"scene_index": 0, "seed": crashed_seed, "reason": "crashed"}
    ]
    assert crashed_seed not in manifest["scene_seeds"]
    # The truth: a whole run long enough to hold scene 0's samples (at most 18) and N more.
    config = PullTabDataConfig(**{**manifest["generator"], "shard_size": 500})
    whole = tmp_path / "whole"
    generate_pulltab_dataset(N + 18, SEED, whole, config, progress=False)
    killed, reference = all_arrays(out), all_arrays(whole)
    keep = np.flatnonzero(reference["scene_seed"] != crashed_seed)[:N]
    assert len(keep) == N
    for name in FIELDS:
        np.testing.assert_array_equal(killed[name], reference[name][keep], err_msg=name)
