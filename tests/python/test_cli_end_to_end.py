"""The ``tabgrasp`` commands end to end at tiny size, through ``tabgrasp.cli.main``: each
exits 0, prints its summary line and writes files that load back (issue 29 item 7).

``bench planning`` and ``show`` run in test_bench.py, ``bench pulltabs`` in
test_pulltab_perception.py, ``data pulltabs`` in test_pulltab_data.py. ``train cable-seg``
is left out: one training scene, one held-out scene and 2 steps took 835 s here.
"""

from __future__ import annotations

import functools
import json
import re

import numpy as np
import pytest

from tabgrasp.cli import main

try:  # before any render (see tabgrasp._runtime); the training commands need torch
    import torchvision  # noqa: F401
except ImportError:
    torchvision = None

needs_torch = pytest.mark.skipif(torchvision is None, reason="needs torch + torchvision")


def test_demo_prints_its_triangulation_errors(capsys):
    assert main(["demo", "--points", "200", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    found = re.search(
        r"3D error median ([\d.]+) mm, p95 ([\d.]+) mm; reprojection error "
        r"median ([\d.]+) px",
        out,
    )
    assert found, out
    median_mm, p95_mm, reprojection_px = map(float, found.groups())
    # 0.5 px of noise on two views: errors of a millimetre, not zero and not centimetres.
    assert 0.1 < median_mm < 3.0 and median_mm < p95_mm < 10.0
    assert 0.05 < reprojection_px < 0.5


@pytest.mark.slow
def test_bench_perception_on_one_scene(tmp_path, capsys):
    out = tmp_path / "perception"
    argv = ["bench", "perception", "--scenes", "1", "--seed", "4", "--scan", "local"]
    assert main([*argv, "--masks", "truth", "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "Chamfer" in printed and f"results in {out}" in printed
    rows = [json.loads(line) for line in (out / "scenes.jsonl").read_text().splitlines()]
    assert len(rows) == 1
    (row,) = rows
    # Measured on the first scene of seed 4: Chamfer 1.46 mm, completeness near the target
    # 0.862; bounds 1.8 mm and 0.82 (margins 0.34 mm, 0.04).
    assert row["chamfer_mm"] < 1.8 and row["completeness_near"] > 0.82
    assert row["mask_iou"] == 1.0
    summary = json.loads((out / "summary.json").read_text())
    (pipeline,) = summary["pipelines"].values()
    assert pipeline["median_chamfer_mm"] == pytest.approx(row["chamfer_mm"])


@pytest.fixture(scope="module")
def tiny_pulltab_data(tmp_path_factory):
    """4 training and 4 held-out samples made by ``tabgrasp data pulltabs``."""
    root = tmp_path_factory.mktemp("cli_pulltabs")
    for name, seed in (("train", 0), ("heldout", 1)):
        argv = ["data", "pulltabs", "--n", "4", "--seed", str(seed), "--out", str(root / name)]
        assert main([*argv, "--poses-per-scene", "2", "--quiet"]) == 0
    return root / "train", root / "heldout"


@pytest.fixture
def tiny_training(monkeypatch):
    """The CLI has no --n-heldout / --batch-size: a tiny run shrinks the defaults it reads."""
    import tabgrasp.training as training

    tiny = functools.partial(
        training.PullTabTrainConfig, n_heldout=4, batch_size=2, warmup_steps=1, eval_every=0
    )
    monkeypatch.setattr(training, "PullTabTrainConfig", tiny)
    monkeypatch.setitem(training.SEGMENTER_DEFAULTS, "batch_size", 2)


@needs_torch
@pytest.mark.slow
def test_train_pulltab_seg_and_keypoints_at_tiny_size(
    tiny_pulltab_data, tiny_training, tmp_path, capsys
):
    from tabgrasp.models import KeypointDetector, PullTabSegmenter

    train, heldout = tiny_pulltab_data
    common = ["--seed", "0", "--n", "4", "--steps", "2", "--threads", "1", "--quiet"]
    data = ["--data", str(train), "--heldout-data", str(heldout)]
    segmenter_out = tmp_path / "seg.pt"
    assert main(["train", "pulltab-seg", *common, *data, "--out", str(segmenter_out)]) == 0
    assert re.search(
        r"held-out IoU: first prompt [\d.]+, refined prompt [\d.]+", capsys.readouterr().out
    )
    segmenter = PullTabSegmenter.load(segmenter_out)
    assert segmenter.architecture == "promptseg_mnv3s"
    keypoints_out = tmp_path / "kp.pt"
    argv = ["train", "keypoints", *common, *data, "--out", str(keypoints_out)]
    assert main([*argv, "--segmenter-weights", str(segmenter_out)]) == 0
    printed = capsys.readouterr().out
    assert re.search(r"held-out key point error \(true masks\): median [\d.]+ px", printed)
    detector = KeypointDetector.load(keypoints_out)
    crops = np.zeros((1, 160, 160, 3), dtype=np.uint8)
    mask = np.zeros((1, 160, 160), dtype=bool)
    mask[0, 60:100, 50:110] = True
    keypoints, spread = detector.predict(crops, mask, np.array([[50.0, 60.0, 110.0, 100.0]]))
    assert keypoints.shape == (1, 5, 2) and np.isfinite(keypoints).all()
    assert spread.shape == (1, 5)
