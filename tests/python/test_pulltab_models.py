"""Pull tab models: ROI geometry, soft-argmax, weights files, shipped key points and masks.

Truths are independent of the networks: closed forms for the ROI and the soft-argmax, and
the simulator's projected key points and tab masks of scenes the models never saw.
"""

from __future__ import annotations

import dataclasses
import functools
import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchvision")

from tabgrasp.datasets import PullTabDataConfig, generate_pulltab_dataset  # noqa: E402
from tabgrasp.models.keypoints import (  # noqa: E402
    SHIPPED_KEYPOINT_ENSEMBLE,
    SHIPPED_KEYPOINT_WEIGHTS,
    KeypointDetector,
    KeypointEnsemble,
)
from tabgrasp.models.pulltab_nets import (  # noqa: E402
    build_keypoint_network,
    build_segmenter_network,
    soft_argmax,
)
from tabgrasp.models.pulltab_seg import PullTabSegmenter, prompt_channels  # noqa: E402
from tabgrasp.models.roi import (  # noqa: E402
    crop_to_roi,
    roi_from_boxes,
    roi_to_crop,
    sample_from_roi,
    sample_to_roi,
)
from tabgrasp.perception.prompts import refined_prompt  # noqa: E402
from tabgrasp.training import (  # noqa: E402
    PullTabArrays,
    PullTabTrainConfig,
    ensure_dataset,
    evaluate_keypoints,
    fit_keypoints,
    fit_segmenter,
    mask_iou,
    train_keypoint_model,
)
from tabgrasp.training.pulltab_data import jitter_masks, segmenter_masks  # noqa: E402
from tabgrasp.training.pulltab_fit import DARK_EDGE_RADIUS_PX, dark_edge_weights  # noqa: E402
from tabgrasp.training.pulltab_runs import default_data_dirs  # noqa: E402

HELDOUT_SEED = 987654  # a data set seed no shipped model was trained or validated on


@pytest.fixture(scope="module", autouse=True)
def two_threads():
    previous = torch.get_num_threads()
    torch.set_num_threads(min(2, previous))
    yield
    torch.set_num_threads(previous)


# The tests that use heldout_dir / data_dir (or heldout) are marked slow: the two fixtures render
# 32 samples, over a minute on a shared 2-core machine, whatever the test does with them.
@pytest.fixture(scope="module")
def heldout_dir(tmp_path_factory):
    """24 samples of one scene (one rig pose, both cameras) never used in training."""
    out = tmp_path_factory.mktemp("heldout_pulltabs")
    generate_pulltab_dataset(24, HELDOUT_SEED, out, PullTabDataConfig(poses_per_scene=2), False)
    return out


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    """8 training samples of another scene, for runs of the training entry point."""
    out = tmp_path_factory.mktemp("train_pulltabs")
    generate_pulltab_dataset(8, HELDOUT_SEED - 1, out, PullTabDataConfig(poses_per_scene=2), False)
    return out


@pytest.fixture(scope="module")
def heldout(heldout_dir):
    return PullTabArrays.load(heldout_dir)


@pytest.fixture(scope="module")
def detector():
    return KeypointDetector.load()


@pytest.fixture(scope="module")
def segmenter():
    return PullTabSegmenter.load()


# ---------------------------------------------------------------------------- ROI geometry
def test_roi_is_the_margined_square_around_the_box():
    boxes = torch.tensor([[10.0, 20.0, 60.0, 40.0]])
    origin, scale = roi_from_boxes(boxes, size=128, margin=1.25)
    side = 1.25 * 50.0
    assert scale.item() == pytest.approx(128 / side)
    # ROI pixel (R-1)/2 is the box centre; pixel 0 and R-1 are side/2 around it.
    centre = roi_to_crop(torch.tensor([[[63.5, 63.5]]]), origin, scale)[0, 0]
    np.testing.assert_allclose(centre.numpy(), [35.0, 30.0], atol=1e-5)
    points = torch.tensor([[[12.3, 33.3], [55.5, 21.0]]])
    back = roi_to_crop(crop_to_roi(points, origin, scale), origin, scale)
    np.testing.assert_allclose(back.numpy(), points.numpy(), atol=1e-5)


def test_resampling_puts_a_pixel_where_the_mapping_says():
    crop = torch.zeros(1, 1, 80, 80)
    crop[0, 0, 30, 50] = 1.0  # (u, v) = (50, 30)
    origin, scale = torch.tensor([[20.0, 10.0]]), torch.tensor([1.0])
    roi = sample_to_roi(crop, origin, scale, size=64)
    v, u = np.unravel_index(int(roi[0, 0].argmax()), (64, 64))
    assert (u, v) == (30, 20) and roi[0, 0, 20, 30].item() == pytest.approx(1.0)
    back = sample_from_roi(roi, origin, scale, 80)
    assert back[0, 0, 30, 50].item() == pytest.approx(1.0)
    assert back[0, 0, :10].abs().max() == 0.0  # above the ROI: zero


# ---------------------------------------------------------------------------- soft-argmax
def test_soft_argmax_of_a_sharp_peak_is_the_cell_centre_with_no_spread():
    logits = torch.full((1, 2, 8, 8), -1e4)
    logits[0, 0, 2, 5] = 0.0
    logits[0, 1, 7, 0] = 0.0
    positions, spread = soft_argmax(logits, stride=4)
    np.testing.assert_allclose(positions[0].numpy(), [[5 * 4 + 1.5, 2 * 4 + 1.5], [1.5, 29.5]])
    np.testing.assert_allclose(spread[0].numpy(), 0.0, atol=1e-3)


def test_soft_argmax_of_two_equal_cells_is_their_midpoint():
    logits = torch.full((1, 1, 8, 8), -1e4)
    logits[0, 0, 3, 1] = logits[0, 0, 3, 3] = 0.0
    positions, spread = soft_argmax(logits, stride=4)
    np.testing.assert_allclose(positions[0, 0].numpy(), [2 * 4 + 1.5, 3 * 4 + 1.5])
    assert spread.item() == pytest.approx(4.0)  # +-4 px along u


def test_mask_jitter_grows_and_shrinks_by_whole_pixels():
    masks = torch.zeros(3, 20, 20, dtype=torch.bool)
    masks[:, 8:12, 5:15] = True
    out = jitter_masks(masks, torch.tensor([1, -1, 0]))
    assert out[0].sum() == 6 * 12 and out[1].sum() == 2 * 8 and torch.equal(out[2], masks[2])


def test_dark_edge_weights_cover_the_dark_pixels_near_the_outline():
    """Truth: SciPy's binary dilation and erosion by the same square."""
    ndimage = pytest.importorskip("scipy.ndimage")
    masks = np.zeros((1, 30, 40), dtype=bool)
    masks[0, 10:20, 8:30] = True
    images = np.full((1, 3, 30, 40), 0.8, dtype=np.float32)
    images[..., :, :20] = 10 / 255  # the left half is dark
    weights = dark_edge_weights(torch.from_numpy(images), torch.from_numpy(masks), 4.0)
    square = np.ones((2 * DARK_EDGE_RADIUS_PX + 1,) * 2, dtype=bool)
    band = ndimage.binary_dilation(masks[0], square) & ~ndimage.binary_erosion(masks[0], square)
    dark = np.zeros((30, 40), dtype=bool)
    dark[:, :20] = True
    np.testing.assert_array_equal(weights[0, 0].numpy(), np.where(band & dark, 5.0, 1.0))


@pytest.mark.slow
def test_dark_edge_weight_changes_the_segmenter_run_and_repeats(heldout):
    runs = []
    for weight in (0.0, 4.0, 4.0):
        config = PullTabTrainConfig(
            architecture="promptseg_mnv3s",
            steps=2,
            batch_size=4,
            warmup_steps=1,
            eval_every=0,
            dark_edge_weight=weight,
        )
        torch.manual_seed(0)
        network = build_segmenter_network("promptseg_mnv3s")
        fit_segmenter(network, heldout, config, 5)
        runs.append(torch.cat([p.detach().flatten() for p in network.parameters()]))
    assert torch.equal(runs[1], runs[2]) and not torch.equal(runs[0], runs[1])
    with pytest.raises(ValueError, match="dark_edge_weight"):
        PullTabTrainConfig(dark_edge_weight=-1.0)


# ---------------------------------------------------------------------------- weights files
@pytest.mark.slow
def test_weights_round_trip_and_bad_files_fail_clearly(tmp_path, heldout):
    torch.manual_seed(0)
    detector = KeypointDetector(build_keypoint_network("heatmap_mnv3s"), "heatmap_mnv3s")
    path = tmp_path / "kp.pt"
    detector.save(path, metadata={"note": "test"})
    loaded = KeypointDetector.load(path, flip_average=False)
    args = (heldout.image[:2], heldout.mask[:2], heldout.prompt_box[:2])
    # load() freezes the network (batch norms folded): the same up to float rounding.
    np.testing.assert_allclose(detector.predict(*args)[0], loaded.predict(*args)[0], atol=1e-3)
    blob = path.read_bytes()
    (tmp_path / "cut.pt").write_bytes(blob[: len(blob) // 2])
    with pytest.raises(ValueError, match="truncated"):
        KeypointDetector.load(tmp_path / "cut.pt")
    (tmp_path / "junk.pt").write_bytes(b"not weights at all")
    with pytest.raises(ValueError, match="not a tabgrasp weights file"):
        KeypointDetector.load(tmp_path / "junk.pt")
    PullTabSegmenter(build_segmenter_network("promptseg_mnv3s"), "promptseg_mnv3s").save(
        tmp_path / "seg.pt"
    )
    with pytest.raises(ValueError, match="not a 'pulltab_keypoints' one"):
        KeypointDetector.load(tmp_path / "seg.pt")
    with pytest.raises(ValueError, match="not a 'pulltab_seg' one"):
        PullTabSegmenter.load(path)


def test_a_corrupt_pull_tab_segmenter_file_fails_naming_the_file(tmp_path):
    """Truncated anywhere, a wrong magic line, a damaged header or payload: a ValueError
    that names the file, never a torch or JSON traceback or a silently wrong network."""
    import re

    from tabgrasp.models.pulltab_seg import SHIPPED_SEGMENTER_WEIGHTS

    blob = SHIPPED_SEGMENTER_WEIGHTS.read_bytes()
    magic = b"TABGRASP-WEIGHTS\n"
    assert blob.startswith(magic)
    header_length = int.from_bytes(blob[len(magic) : len(magic) + 8], "little")
    payload_start = len(magic) + 8 + header_length
    cases = {
        "empty": (b"", "not a tabgrasp weights file"),
        "in_the_magic": (blob[:5], "not a tabgrasp weights file"),
        "in_the_length": (blob[: len(magic) + 3], "truncated"),
        "in_the_header": (blob[: len(magic) + 8 + header_length // 2], "truncated"),
        "in_the_tensors": (blob[: payload_start + (len(blob) - payload_start) // 2], "truncated"),
        "last_byte": (blob[:-1], "truncated"),
        "wrong_magic": (b"TABGRASP-WEIGHTZ\n" + blob[len(magic) :], "not a tabgrasp weights file"),
        "torch_pickle": (b"PK\x03\x04" + blob[4:200], "not a tabgrasp weights file"),
        "header_not_json": (
            blob[: len(magic) + 8] + b"#" + blob[len(magic) + 9 :],
            "header is not valid JSON",
        ),
        "huge_header_length": (
            magic + (1 << 40).to_bytes(8, "little") + blob[len(magic) + 8 :],
            "implausible",
        ),
        "flipped_tensor_byte": (
            blob[:-100] + bytes([blob[-100] ^ 0xFF]) + blob[-99:],
            "checksum",
        ),
        "trailing_bytes": (blob + b"\0" * 16, "trailing bytes"),
    }
    for name, (content, message) in cases.items():
        path = tmp_path / f"{name}.pt"
        path.write_bytes(content)
        pattern = f"{re.escape(repr(str(path)))}.*{message}"
        with pytest.raises(ValueError, match=pattern):
            PullTabSegmenter.load(path)
    with pytest.raises(FileNotFoundError):
        PullTabSegmenter.load(tmp_path / "missing.pt")


@pytest.mark.slow
def test_bad_inputs_raise(detector, segmenter, heldout):
    with pytest.raises(ValueError, match="uint8"):
        detector.predict(heldout.image[:1].astype(float), heldout.mask[:1], heldout.prompt_box[:1])
    with pytest.raises(ValueError, match="masks"):
        detector.predict(heldout.image[:1], heldout.mask[:2], heldout.prompt_box[:1])
    with pytest.raises(ValueError, match="min < max"):
        detector.predict(heldout.image[:1], heldout.mask[:1], np.array([[50, 50, 40, 60.0]]))
    with pytest.raises(ValueError, match="box prompt"):
        segmenter.segment(heldout.image[0])
    with pytest.raises(ValueError, match="outside"):
        segmenter.segment(heldout.image[0], [500, 500, 600, 600])
    with pytest.raises(ValueError, match="labels"):
        segmenter.segment(heldout.image[0], heldout.prompt_box[0], [[1, 2]], [3])


# ---------------------------------------------------------------------------- prompt channels
def test_prompt_channels_hold_the_box_and_the_points():
    boxes = torch.tensor([[40.0, 50.0, 100.0, 90.0]])
    origin, scale = roi_from_boxes(boxes)
    points = [np.array([[60.0, 70.0], [80.0, 75.0]])]
    channels = prompt_channels(boxes, points, [np.array([1, 0])], origin, scale)
    corners = crop_to_roi(boxes.view(1, 2, 2), origin, scale)[0].numpy()
    inside = channels[0, 0] > 0.5
    rows, cols = np.nonzero(inside.numpy())
    assert cols.min() == int(np.ceil(corners[0, 0])) and cols.max() == int(np.floor(corners[1, 0]))
    assert rows.min() == int(np.ceil(corners[0, 1])) and rows.max() == int(np.floor(corners[1, 1]))
    for channel, point in ((1, points[0][0]), (2, points[0][1])):
        expected = crop_to_roi(torch.tensor(point[None, None]).float(), origin, scale)[0, 0]
        v, u = np.unravel_index(int(channels[0, channel].argmax()), channels.shape[-2:])
        assert abs(u - expected[0].item()) <= 0.5 and abs(v - expected[1].item()) <= 0.5


# ---------------------------------------------------------------------------- training (CI)
@pytest.mark.slow
def test_a_few_training_steps_run_and_repeat_exactly(heldout):
    config = PullTabTrainConfig(steps=3, batch_size=4, warmup_steps=1, eval_every=0, log_every=1)
    weights = []
    for _ in range(2):
        torch.manual_seed(0)
        network = build_keypoint_network("heatmap_mnv3s")
        history = fit_keypoints(network, heldout, config, seed=5)
        weights.append(torch.cat([p.detach().flatten() for p in network.parameters()]))
    assert len(history["curve"]) == 3 and all(np.isfinite(c["loss"]) for c in history["curve"])
    assert torch.equal(weights[0], weights[1])
    segmenter_config = PullTabTrainConfig(
        architecture="promptseg_mnv3s", steps=2, batch_size=4, warmup_steps=1, eval_every=0
    )
    history = fit_segmenter(
        build_segmenter_network("promptseg_mnv3s"), heldout, segmenter_config, 5
    )
    assert history["seconds"] > 0


def _resume_until_done(fit, tmp_path, **kwargs):
    """Stop after every step (stop_after_s 0) and resume until the run is done."""
    calls = 0
    while True:
        torch.manual_seed(0)
        network = build_keypoint_network("heatmap_mnv3s")
        history = fit(network, checkpoint=tmp_path / "run.ckpt", stop_after_s=0.0, **kwargs)
        calls += 1
        if not history["paused"]:
            return network, history, calls


@pytest.mark.slow
def test_a_stopped_training_run_resumes_to_the_same_weights(heldout, tmp_path):
    """Every batch is keyed by (seed, step): four calls of one step each, resumed from the
    checkpoint, end with exactly the weights and losses of one uninterrupted run."""
    config = PullTabTrainConfig(steps=4, batch_size=4, warmup_steps=1, eval_every=0, log_every=1)
    torch.manual_seed(0)
    straight = build_keypoint_network("heatmap_mnv3s")
    expected = fit_keypoints(straight, heldout, config, seed=5)
    fit = functools.partial(fit_keypoints, data=heldout, config=config, seed=5)
    resumed, history, calls = _resume_until_done(fit, tmp_path)
    assert calls == 4 and history["steps_done"] == 4
    for a, b in zip(straight.parameters(), resumed.parameters()):
        assert torch.equal(a, b)
    assert [(c["step"], c["loss"], c["lr"]) for c in history["curve"]] == [
        (c["step"], c["loss"], c["lr"]) for c in expected["curve"]
    ]
    # a finished checkpoint resumes to the end at once: the same weights again
    again, history, calls = _resume_until_done(fit, tmp_path)
    assert calls == 1 and all(
        torch.equal(a, b) for a, b in zip(again.parameters(), resumed.parameters())
    )


@pytest.mark.slow
def test_a_checkpoint_of_another_run_or_a_broken_one_fails_clearly(heldout, tmp_path):
    config = PullTabTrainConfig(steps=2, batch_size=4, warmup_steps=1, eval_every=0)
    checkpoint = tmp_path / "run.ckpt"
    network = build_keypoint_network("heatmap_mnv3s")
    fit_keypoints(network, heldout, config, seed=5, checkpoint=checkpoint, stop_after_s=0.0)
    longer = PullTabTrainConfig(steps=3, batch_size=4, warmup_steps=1, eval_every=0)
    with pytest.raises(ValueError, match="another run"):
        fit_keypoints(network, heldout, longer, seed=5, checkpoint=checkpoint)
    with pytest.raises(ValueError, match="another run"):
        fit_keypoints(network, heldout, config, seed=6, checkpoint=checkpoint)
    assert checkpoint.stat().st_size > 0  # the refused run left it alone
    checkpoint.write_bytes(checkpoint.read_bytes()[:1000])
    with pytest.raises(ValueError, match="cannot be read"):
        fit_keypoints(network, heldout, config, seed=5, checkpoint=checkpoint)
    with pytest.raises(ValueError, match="needs a checkpoint"):
        fit_keypoints(network, heldout, config, seed=5, stop_after_s=10.0)


@pytest.mark.slow
def test_a_stopped_training_command_writes_no_weights_and_the_rerun_finishes(
    heldout_dir, data_dir, tmp_path
):
    """The entry point: stopped after the first step, no weights; the rerun writes the weights
    of an uninterrupted run (truth: that run's parameters)."""
    config = PullTabTrainConfig(
        n_samples=8, n_heldout=24, steps=2, batch_size=4, warmup_steps=1, eval_every=0
    )
    run = functools.partial(
        train_keypoint_model,
        HELDOUT_SEED - 1,
        config,
        data_dir=data_dir,
        heldout_dir=heldout_dir,
        progress=False,
    )
    straight = tmp_path / "straight.pt"
    run(out=straight)
    resumed, checkpoint = tmp_path / "resumed.pt", tmp_path / "run.ckpt"
    record = run(out=resumed, checkpoint=checkpoint, stop_after_s=0.0)
    assert record == {"paused": True, "steps_done": 1, "checkpoint": str(checkpoint)}
    assert not resumed.exists()
    record = run(out=resumed, checkpoint=checkpoint, stop_after_s=0.0)
    assert "heldout" in record and resumed.exists()
    pairs = zip(
        KeypointDetector.load(straight).network.parameters(),
        KeypointDetector.load(resumed).network.parameters(),
    )
    assert all(torch.equal(a, b) for a, b in pairs)


def _parameters(network) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in network.parameters()])


def _entry_point_config(**fields) -> PullTabTrainConfig:
    """A run of the entry point on the ``data_dir`` / ``heldout_dir`` fixtures."""
    defaults = dict(n_samples=8, n_heldout=24, batch_size=4, warmup_steps=1, eval_every=0)
    return PullTabTrainConfig(**{**defaults, **fields})


@pytest.mark.slow
def test_fine_tuning_starts_from_the_given_weights(heldout_dir, data_dir, tmp_path):
    """``init_weights``: one step at a vanishing learning rate ends where the file began (the
    shipped network's parameters), while the same run from the seed's initialisation does not;
    the record names the file it started from."""
    config = _entry_point_config(steps=1, learning_rate=1e-12)
    run = functools.partial(
        train_keypoint_model,
        HELDOUT_SEED - 1,
        data_dir=data_dir,
        heldout_dir=heldout_dir,
        progress=False,
    )
    shipped = KeypointDetector.load()
    tuned_config = dataclasses.replace(config, init_weights=str(SHIPPED_KEYPOINT_WEIGHTS))
    record = run(tuned_config, out=tmp_path / "tuned.pt")
    tuned = _parameters(KeypointDetector.load(tmp_path / "tuned.pt").network)
    assert torch.allclose(tuned, _parameters(shipped.network), atol=1e-7)
    assert record["init_weights"]["payload_sha256"] == shipped.header["payload_sha256"]
    assert f"--init-weights {SHIPPED_KEYPOINT_WEIGHTS}" in record["command"]
    assert record["environment"]["torch"] == torch.__version__ and record["environment"]["cpu"]
    fresh_record = run(config, out=tmp_path / "fresh.pt")
    fresh = _parameters(KeypointDetector.load(tmp_path / "fresh.pt").network)
    assert (fresh - _parameters(shipped.network)).abs().max() > 1e-2
    assert "init_weights" not in fresh_record


@pytest.mark.slow
def test_a_fine_tune_does_not_resume_from_other_initial_weights(heldout_dir, data_dir, tmp_path):
    """The checkpoint knows the initial weights by their hash: another file at the same path
    after a stop is refused; the same file resumes."""
    import shutil

    base = tmp_path / "base.pt"
    shutil.copyfile(SHIPPED_KEYPOINT_WEIGHTS, base)
    config = _entry_point_config(steps=2, init_weights=str(base))
    run = functools.partial(
        train_keypoint_model,
        HELDOUT_SEED - 1,
        config,
        out=tmp_path / "tuned.pt",
        data_dir=data_dir,
        heldout_dir=heldout_dir,
        progress=False,
        checkpoint=tmp_path / "run.ckpt",
    )
    assert run(stop_after_s=0.0)["paused"]
    shutil.copyfile(SHIPPED_KEYPOINT_ENSEMBLE[1], base)  # another network, the same path
    with pytest.raises(ValueError, match="initial weights"):
        run()
    shutil.copyfile(SHIPPED_KEYPOINT_WEIGHTS, base)
    assert "heldout" in run()


def test_fine_tuning_refuses_weights_of_another_model_before_any_work(tmp_path, capsys):
    from tabgrasp.cli import main
    from tabgrasp.models.pulltab_seg import SHIPPED_SEGMENTER_WEIGHTS

    out, data = tmp_path / "kp.pt", tmp_path / "never_generated"
    argv = ["train", "keypoints", "--out", str(out), "--data", str(data), "--init-weights"]
    assert main([*argv, str(SHIPPED_SEGMENTER_WEIGHTS)]) == 2
    assert "'pulltab_seg' network" in capsys.readouterr().err
    assert main([*argv, str(tmp_path / "missing.pt")]) == 2
    assert "missing.pt" in capsys.readouterr().err
    regression = tmp_path / "regression.pt"
    KeypointDetector(build_keypoint_network("regress_mnv3s"), "regress_mnv3s").save(regression)
    assert main([*argv, str(regression)]) == 2
    assert "--architecture regress_mnv3s" in capsys.readouterr().err
    for rate in ("inf", "0", "nan"):
        assert main([*argv[:-1], "--learning-rate", rate]) == 2
        assert "--learning-rate" in capsys.readouterr().err
    assert not out.exists() and not data.exists()


def test_train_command_checks_the_stop_options_before_any_work(tmp_path, capsys):
    from tabgrasp.cli import main

    out = tmp_path / "kp.pt"
    for extra, message in (
        (["--stop-after-minutes", "5"], "needs --checkpoint"),
        (["--stop-after-minutes", "-1", "--checkpoint", str(tmp_path / "c")], "positive"),
    ):
        assert main(["train", "keypoints", "--out", str(out), *extra]) == 2
        assert message in capsys.readouterr().err and not out.exists()


@pytest.mark.slow
def test_key_point_training_reads_the_segmenters_masks_when_asked(heldout, segmenter):
    """Fraction 1: every input mask is the segmenter's, so the run differs from fraction 0
    (true masks) and still repeats exactly."""
    runs = {}
    for fraction in (0.0, 1.0, 1.0):
        config = PullTabTrainConfig(
            steps=2, batch_size=4, warmup_steps=1, eval_every=0, segmenter_mask_fraction=fraction
        )
        torch.manual_seed(0)
        network = build_keypoint_network("heatmap_mnv3s")
        fit_keypoints(network, heldout, config, seed=5, segmenter=segmenter)
        runs.setdefault(fraction, []).append(
            torch.cat([p.detach().flatten() for p in network.parameters()])
        )
    assert torch.equal(runs[1.0][0], runs[1.0][1])
    assert not torch.equal(runs[0.0][0], runs[1.0][0])
    with pytest.raises(ValueError, match="segmenter_mask_fraction"):
        PullTabTrainConfig(segmenter_mask_fraction=1.5)


@pytest.mark.slow
def test_segmenter_masks_answer_the_training_prompts(heldout, segmenter):
    samples = [heldout.sample(i) for i in range(4)]
    masks = segmenter_masks(segmenter, samples, seed=3, step=7)
    assert masks.shape == (4, *heldout.mask.shape[1:]) and masks.dtype == torch.bool
    # The segmenter's masks of the tab overlap the true tab (truth: the simulator's mask).
    # Measured median IoU 0.970 on this seed; bound 0.93 (margin 0.04).
    assert np.median(mask_iou(masks.numpy(), heldout.mask[:4])) > 0.93


# ---------------------------------------------------------------------------- shipped models
@pytest.mark.slow
def test_shipped_key_points_land_on_the_projected_key_points(detector, heldout):
    """True masks in: the error is the key point network's alone (truth: projection)."""
    scores = evaluate_keypoints(detector, heldout)
    assert detector.architecture == "heatmap_mnv3s"
    # Measured on HELDOUT_SEED: median 0.44 px, centred 0.28 px; bounds 0.6 / 0.4 px
    # (margins 0.16 / 0.12 px: a network that lost a third of its accuracy fails).
    assert scores["all"]["median_px"] < 0.6
    assert scores["centred"]["median_px"] < 0.4


@pytest.mark.slow
def test_shipped_ensemble_is_the_mean_of_its_network_evaluations(heldout):
    """Both networks and their mirror images: each evaluation counts once in the mean (and
    the first with its mirror, the second once, when asked); every network alone and the
    ensemble land on the projected key points."""
    ensemble = KeypointEnsemble.load()
    assert [m.header["payload_sha256"] for m in ensemble.members] == [
        KeypointDetector.load(path).header["payload_sha256"] for path in SHIPPED_KEYPOINT_ENSEMBLE
    ]
    args = (heldout.image[:6], heldout.mask[:6], heldout.prompt_box[:6])
    first_mirrored = KeypointDetector.load(SHIPPED_KEYPOINT_ENSEMBLE[0]).predict(*args)
    second_mirrored = KeypointDetector.load(SHIPPED_KEYPOINT_ENSEMBLE[1]).predict(*args)
    second_alone = KeypointDetector.load(SHIPPED_KEYPOINT_ENSEMBLE[1], False).predict(*args)
    keypoints, spread = ensemble.predict(*args)
    np.testing.assert_allclose(
        keypoints, 0.5 * (first_mirrored[0] + second_mirrored[0]), atol=1e-12
    )
    np.testing.assert_allclose(spread, 0.5 * (first_mirrored[1] + second_mirrored[1]), atol=1e-12)
    assert not np.allclose(first_mirrored[0], second_mirrored[0], atol=1e-3)  # two networks
    three = KeypointEnsemble.load(mirrored=[True, False]).predict(*args)
    expected = (2.0 * first_mirrored[0] + second_alone[0]) / 3.0
    np.testing.assert_allclose(three[0], expected, atol=1e-12)
    np.testing.assert_allclose(three[1], (2.0 * first_mirrored[1] + second_alone[1]) / 3.0)
    quick = ensemble.predict_quick(*args)[0]
    np.testing.assert_allclose(quick, KeypointDetector.load(None, False).predict(*args)[0])
    # neither call changes a member's own setting, so the answers repeat in any order
    assert all(m.flip_average for m in ensemble.members)
    np.testing.assert_array_equal(ensemble.predict(*args)[0], keypoints)
    for member in ensemble.members:
        # Measured: members 0.44 and 0.46 px, the ensemble 0.39 px (margins 0.14-0.16 px).
        assert evaluate_keypoints(member, heldout)["all"]["median_px"] < 0.6
    assert evaluate_keypoints(ensemble, heldout)["all"]["median_px"] < 0.53


@pytest.mark.slow
def test_ensemble_settings_and_bad_members(tmp_path, heldout):
    args = (heldout.image[:2], heldout.mask[:2], heldout.prompt_box[:2])
    plain = KeypointEnsemble.load(flip_average=False)
    alone = [KeypointDetector.load(p, False).predict(*args)[0] for p in SHIPPED_KEYPOINT_ENSEMBLE]
    np.testing.assert_allclose(plain.predict(*args)[0], 0.5 * (alone[0] + alone[1]), atol=1e-12)
    assert KeypointEnsemble.load(SHIPPED_KEYPOINT_ENSEMBLE).mirrored == (True, True)
    assert plain.mirrored == (True, True) and not plain.flip_average
    with pytest.raises(ValueError, match="at least one"):
        KeypointEnsemble.load([])
    with pytest.raises(ValueError, match="KeypointDetector"):
        KeypointEnsemble(["not a detector"])
    with pytest.raises(ValueError, match="one bool per member"):
        KeypointEnsemble.load(SHIPPED_KEYPOINT_ENSEMBLE, mirrored=[True])
    with pytest.raises(ValueError, match="sequence of bools"):
        KeypointEnsemble.load(SHIPPED_KEYPOINT_ENSEMBLE, mirrored=True)
    with pytest.raises(FileNotFoundError):
        KeypointEnsemble.load([SHIPPED_KEYPOINT_ENSEMBLE[0], tmp_path / "missing.pt"])


@pytest.mark.slow
def test_shipped_key_points_on_the_segmenters_masks(detector, segmenter, heldout):
    """What detection feeds them: the segmenter's masks of the first prompt."""
    scores = evaluate_keypoints(detector, heldout, segmenter=segmenter)
    # Measured 0.53 px on this seed; bound 0.7 px (margin 0.17 px).
    assert scores["segmenter_masks"]["all"]["median_px"] < 0.7


@pytest.mark.slow
def test_shipped_segmenter_finds_the_tab_with_both_prompts(segmenter, heldout):
    first, refined = [], []
    for i in range(len(heldout)):
        box = heldout.prompt_box[i].astype(float)
        first.append(segmenter.segment(heldout.image[i], box, heldout.prompt_points[i], [0]))
        prompt = refined_prompt(box, heldout.keypoints[i])
        refined.append(segmenter.segment(heldout.image[i], box, prompt.points, prompt.labels))
    # Measured median IoU 0.939 (first prompt) and 0.941 (refined); bound 0.9 (margin 0.04).
    assert np.median(mask_iou(np.array(first), heldout.mask)) > 0.9
    assert np.median(mask_iou(np.array(refined), heldout.mask)) > 0.9


@pytest.mark.slow
def test_segmenter_works_on_the_whole_image_like_on_the_crop(segmenter, heldout):
    """The box fixes the ROI: pasting the crop into a bigger image changes nothing."""
    crop, box = heldout.image[0], heldout.prompt_box[0].astype(float)
    points, labels = heldout.prompt_points[0], [0]
    image = np.zeros((300, 400, 3), dtype=np.uint8)
    image[70:230, 120:280] = crop
    shift = np.array([120.0, 70.0])
    whole = segmenter.segment(image, box + np.tile(shift, 2), points + shift, labels)
    in_crop = segmenter.segment(crop, box, points, labels)
    assert whole[70:230, 120:280].sum() > 0
    assert mask_iou(whole[None, 70:230, 120:280], in_crop[None])[0] > 0.97
    assert whole.sum() == whole[70:230, 120:280].sum()


def test_the_default_data_sets_of_an_older_format_are_not_reused(tmp_path, monkeypatch):
    # A cache of format version 1 (solid tabs' k3, k4 elsewhere) at the old default name must
    # neither be read nor block training: the default names carry the version.
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    old = tmp_path / "tabgrasp" / "pulltabs" / "train_n10000_s0"
    old.mkdir(parents=True)
    (old / "manifest.json").write_text(
        json.dumps({"format": "tabgrasp-pulltabs", "version": 1, "shards": []})
    )
    train, heldout = default_data_dirs(10000, 2000, 0)
    assert train.parent == old.parent and train != old
    assert train.name.endswith("_v2") and heldout.name == "heldout_n2000_s1_v2"
    with pytest.raises(ValueError, match="version 1"):
        ensure_dataset(old, 10000, 0, progress=False)


def test_train_keypoints_names_a_missing_segmenter_before_any_work(tmp_path, capsys):
    from tabgrasp.cli import main

    out = tmp_path / "kp.pt"
    missing = tmp_path / "missing_seg.pt"
    argv = ["train", "keypoints", "--segmenter-weights", str(missing), "--out", str(out)]
    assert main(argv) == 2
    assert str(missing) in capsys.readouterr().err and not out.exists()
