"""The learned cable segmenter: training loop, shipped weights, weights files, input checks.

The shipped weights are scored against the simulator's own segmentation of a scene that
was never rendered for training (an independent ground truth).
"""

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchvision")

from tabgrasp.datasets.cables import (  # noqa: E402
    SegmentationData,
    heldout_scene_seed,
    render_scene_samples,
    scene_seeds,
    training_scene_seed,
)
from tabgrasp.models import CableSegmenter, build_network  # noqa: E402
from tabgrasp.models.cable_seg import normalize  # noqa: E402
from tabgrasp.models.weights import save_weights  # noqa: E402
from tabgrasp.sim import gantry_pose, make_scene, random_appearance  # noqa: E402
from tabgrasp.training import DARK_LEVEL, TrainConfig, mask_iou  # noqa: E402
from tabgrasp.training.cable_crops import CropSampler  # noqa: E402
from tabgrasp.training.cable_segmenter import (  # noqa: E402
    THRESHOLDS,
    bce_dice_loss,
    choose_threshold,
    fit,
    pixel_weights,
)

# Unweighted BCE: fixed_batch_loss below measures the plain loss, which 20 steps on the
# dark-pixel-weighted one need not lower by the same margin.
TINY = TrainConfig(
    steps=20,
    batch_size=4,
    crop_size=64,
    warmup_steps=1,
    learning_rate=1e-2,
    eval_every=0,
    dark_cable_weight=0.0,
)


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """One torch thread: on a busy 2-core machine two OpenMP threads spin-wait for each
    other and run these tiny batches tens of times slower."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


@pytest.fixture(scope="module")
def tiny_data():
    """Two renders (one rig pose, both cameras) of one training scene."""
    return render_scene_samples(training_scene_seed(0, 0), poses_per_scene=1)


@pytest.fixture(scope="module")
def heldout_view():
    """A held-out scene (index 500: beyond the 10 the shipped record reports), benchmark pose."""
    scene = make_scene(heldout_scene_seed(500))
    k5 = scene.keypoints[scene.target_cable][4]
    appearance = random_appearance(7, scene.n_cables)
    return scene.render(gantry_pose(k5, distance=0.2, offset=(0.0, 0.05)), appearance=appearance)[0]


@pytest.fixture(scope="module")
def shipped():
    return CableSegmenter.load()


def train_tiny(data: SegmentationData, seed: int, steps: int, network=None) -> list[float]:
    torch.manual_seed(seed)
    network = build_network("unet_mnv3s") if network is None else network
    return fit(network, data, replace(TINY, steps=steps), seed)["losses"]


def fixed_batch_loss(network, data: SegmentationData) -> float:
    """Loss on the same 8 augmented crops every time (per-step losses are too noisy)."""
    images, masks = CropSampler(data, 64).sample(np.random.default_rng(99), 8)
    network.train()  # batch statistics, as in training
    with torch.no_grad():
        x = normalize(torch.from_numpy(images))
        return float(bce_dice_loss(network(x), torch.from_numpy(masks).float()[:, None]))


def test_a_few_training_steps_reduce_the_loss(tiny_data):
    torch.manual_seed(0)
    network = build_network("unet_mnv3s")
    before = fixed_batch_loss(network, tiny_data)
    train_tiny(tiny_data, seed=0, steps=TINY.steps, network=network)
    assert fixed_batch_loss(network, tiny_data) < 0.8 * before


def test_the_same_seed_gives_the_same_first_steps(tiny_data):
    first, again = train_tiny(tiny_data, 3, 3), train_tiny(tiny_data, 3, 3)
    np.testing.assert_allclose(first, again, rtol=1e-6)
    assert not np.allclose(first, train_tiny(tiny_data, 4, 3))


@pytest.mark.slow
def test_shipped_weights_segment_a_heldout_render(shipped, heldout_view):
    mask = shipped.predict(heldout_view.rgb)
    assert mask.shape == heldout_view.cable_mask.shape and mask.dtype == bool
    iou = mask_iou(mask[None], heldout_view.cable_mask[None])[0]
    assert iou > 0.85  # measured 0.884 on this held-out render; margin 0.035
    batch = shipped.predict_batch(np.stack([heldout_view.rgb, heldout_view.rgb[:, ::-1]]))
    np.testing.assert_array_equal(batch[0], mask)
    assert shipped.header["architecture"] == "unet_mnv3s"


def test_odd_image_sizes_are_padded_and_cropped_back(shipped, heldout_view):
    crop = np.ascontiguousarray(heldout_view.rgb[13:213, 7:307])
    assert shipped.predict(crop).shape == (200, 300)
    assert shipped.predict(crop, flip=True).shape == (200, 300)


@pytest.mark.slow
def test_flip_averages_the_image_and_its_mirror_image(shipped, heldout_view):
    rgb = np.ascontiguousarray(heldout_view.rgb[:, :-8])  # width 632: padded on the right
    plain = shipped.probabilities(rgb)
    mirrored = shipped.probabilities(np.ascontiguousarray(rgb[:, ::-1]))[:, ::-1]
    np.testing.assert_allclose(
        shipped.probabilities(rgb, flip=True), 0.5 * (plain + mirrored), atol=1e-6
    )
    # Averaging is symmetric: the mirror image's averaged map is this one's, mirrored.
    np.testing.assert_allclose(
        shipped.probabilities(np.ascontiguousarray(rgb[:, ::-1]), flip=True)[:, ::-1],
        shipped.probabilities(rgb, flip=True),
        atol=1e-6,
    )
    flipping = CableSegmenter(
        shipped.network, shipped.architecture, shipped.threshold, flip=True, optimize=True
    )
    np.testing.assert_array_equal(flipping.predict(rgb), shipped.predict(rgb, flip=True))
    np.testing.assert_array_equal(flipping.predict(rgb, flip=False), shipped.predict(rgb))


def test_the_shipped_segmenter_runs_on_onnxruntime_as_eager_mode_does(shipped, heldout_view):
    """Loaded weights are compiled per image size (tabgrasp.models.inference); a segmenter
    built around a network (as training does) stays in eager mode, the reference here."""
    pytest.importorskip("onnxruntime")
    eager = CableSegmenter(shipped.network, shipped.architecture, shipped.threshold)
    for rgb in (heldout_view.rgb, np.ascontiguousarray(heldout_view.rgb[13:213, 7:307])):
        compiled = shipped.probabilities(rgb)
        assert shipped.runtime_used == "onnxruntime"
        np.testing.assert_allclose(compiled, eager.probabilities(rgb), atol=1e-4)
        assert np.mean(shipped.predict(rgb) != eager.predict(rgb)) < 1e-4
    assert eager.runtime == "eager" and eager.runtime_used == "eager"
    with pytest.raises(ValueError, match="runtime must be one of"):
        CableSegmenter.load(runtime="tensorrt")


@pytest.mark.slow
def test_compiling_ahead_builds_the_padded_size_the_images_then_use(heldout_view):
    """A 200 x 300 image runs padded to 224 x 320: compiling for (200, 300) ahead must build
    that graph, so the first image compiles nothing more."""
    segmenter = CableSegmenter.load()
    assert segmenter.runtime_used is None
    runtime = segmenter.compile_for_inference((200, 300))
    assert segmenter.runtime_used == runtime != "auto"
    assert segmenter._forward.compiled_shapes == [(3, 224, 320)]
    segmenter.predict(np.ascontiguousarray(heldout_view.rgb[:200, :300]))
    assert segmenter._forward.compiled_shapes == [(3, 224, 320)]
    assert segmenter.compile_for_inference(480) == runtime  # square: H = W
    assert (3, 480, 480) in segmenter._forward.compiled_shapes
    with pytest.raises(ValueError, match="pass the size"):
        segmenter.compile_for_inference()


def test_training_validation_and_heldout_scene_seeds_are_disjoint():
    train = set(scene_seeds("train", 0, 200)) | set(scene_seeds("train", 1, 200))
    validation = set(scene_seeds("validation", 0, 100))
    heldout = set(scene_seeds("heldout", 0, 1000))
    assert not train & heldout and not train & validation and not validation & heldout
    assert scene_seeds("train", 0, 3) == scene_seeds("train", 0, 3)
    assert scene_seeds("validation", 0, 3) == scene_seeds("validation", 5, 3)


def test_dark_cable_pixels_get_the_extra_weight():
    images = np.full((1, 2, 3, 3), 200, dtype=np.uint8)
    images[0, 0, :2] = DARK_LEVEL - 1  # two dark pixels, one of them a cable
    masks = np.zeros((1, 2, 3), dtype=bool)
    masks[0, 0, 1:] = True
    weight = pixel_weights(images, masks, 4.0)
    expected = np.ones((1, 1, 2, 3), dtype=np.float32)
    expected[0, 0, 0, 1] = 5.0
    np.testing.assert_array_equal(weight.numpy(), expected)
    # Every pixel of this tiny crop touches the cable's edge.
    np.testing.assert_array_equal(pixel_weights(images, masks, 4.0, 2.0).numpy(), expected + 2)
    logits = torch.zeros(1, 1, 2, 3)
    target = torch.from_numpy(masks).float()[:, None]
    assert bce_dice_loss(logits, target, weight) > bce_dice_loss(logits, target)


@pytest.fixture(scope="module")
def weights_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("weights") / "net.pt"
    torch.manual_seed(0)
    CableSegmenter(build_network("unet_mnv3s"), "unet_mnv3s").save(path)
    return path


def test_a_saved_file_loads_back_identically(weights_file):
    loaded = CableSegmenter.load(weights_file, threshold=0.3)
    torch.manual_seed(0)
    reference = build_network("unet_mnv3s").state_dict()
    for name, tensor in loaded.network.state_dict().items():
        assert torch.equal(tensor, reference[name]), name
    assert loaded.threshold == 0.3


def test_the_threshold_stored_with_the_weights_is_the_default(tmp_path, shipped):
    path = tmp_path / "with_threshold.pt"
    shipped.save(path, metadata={"threshold": 0.65})
    assert CableSegmenter.load(path).threshold == 0.65
    assert CableSegmenter.load(path, threshold=0.4).threshold == 0.4
    assert shipped.threshold == shipped.header["metadata"].get("threshold", 0.5)


def test_the_threshold_is_chosen_on_the_validation_images(shipped, tiny_data):
    choice = choose_threshold(shipped, tiny_data)
    assert choice["threshold"] in THRESHOLDS
    means = choice["mean_iou"]
    assert means[str(choice["threshold"])] == max(means.values())


def test_a_truncated_file_is_refused(weights_file, tmp_path):
    blob = weights_file.read_bytes()
    for cut in (10, 40, len(blob) // 2, len(blob) - 1):
        path = tmp_path / f"cut{cut}.pt"
        path.write_bytes(blob[:cut])
        with pytest.raises(ValueError, match="truncated"):
            CableSegmenter.load(path)


def test_a_corrupted_or_foreign_file_is_refused(weights_file, tmp_path):
    blob = bytearray(weights_file.read_bytes())
    blob[-100] ^= 0xFF
    (tmp_path / "flip.pt").write_bytes(bytes(blob))
    with pytest.raises(ValueError, match="checksum"):
        CableSegmenter.load(tmp_path / "flip.pt")
    torch.save(build_network("unet_mnv3s").state_dict(), tmp_path / "plain.pt")
    with pytest.raises(ValueError, match="not a tabgrasp weights file"):
        CableSegmenter.load(tmp_path / "plain.pt")


def test_weights_of_another_architecture_or_task_are_refused(tmp_path):
    lraspp = build_network("lraspp_mnv3l").state_dict()
    spec = {"size_multiple": 32}
    save_weights(
        tmp_path / "a.pt", lraspp, task="cable_seg", architecture="unet_mnv3s", input_spec=spec
    )
    with pytest.raises(ValueError, match="do not fit architecture 'unet_mnv3s'"):
        CableSegmenter.load(tmp_path / "a.pt")
    save_weights(
        tmp_path / "b.pt", lraspp, task="cable_seg", architecture="segformer", input_spec=spec
    )
    with pytest.raises(ValueError, match="architecture 'segformer'"):
        CableSegmenter.load(tmp_path / "b.pt")
    save_weights(tmp_path / "c.pt", lraspp, task="tab_keypoints", architecture="x", input_spec=spec)
    with pytest.raises(ValueError, match="'tab_keypoints' network, not a 'cable_seg'"):
        CableSegmenter.load(tmp_path / "c.pt")


@pytest.mark.parametrize(
    "image, message",
    [
        (np.zeros((480, 640, 3), np.float32), "uint8"),
        (np.zeros((480, 640), np.uint8), "shape"),
        (np.zeros((480, 640, 4), np.uint8), "shape"),
        (np.zeros((16, 640, 3), np.uint8), "height and width"),
        ([[[0, 0, 0]]], "numpy array"),
    ],
)
def test_predict_validates_its_input(shipped, image, message):
    with pytest.raises(ValueError, match=message):
        shipped.predict(image)


def test_predict_batch_and_threshold_validate_their_input(shipped):
    with pytest.raises(ValueError, match=r"\(B, H, W, 3\)"):
        shipped.predict_batch(np.zeros((64, 64, 3), np.uint8))
    with pytest.raises(ValueError, match="empty"):
        shipped.predict_batch(np.zeros((0, 64, 64, 3), np.uint8))
    with pytest.raises(ValueError, match="threshold"):
        shipped.predict(np.zeros((64, 64, 3), np.uint8), threshold=1.5)


def test_tabgrasp_imports_without_torch_and_models_says_how_to_get_it():
    code = (
        "import sys; sys.modules['torch'] = None; import tabgrasp, tabgrasp.sim\n"
        "try:\n    import tabgrasp.models\nexcept ImportError as e:\n    print(e)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "pip install 'tabgrasp[ml]'" in result.stdout


def test_the_rgb_skip_network_keeps_the_input_size():
    torch.manual_seed(0)
    network = build_network("unet_mnv3s_rgb").eval()
    with torch.no_grad():
        assert network(torch.zeros(1, 3, 64, 96)).shape == (1, 1, 64, 96)


@pytest.mark.slow
def test_a_learned_mask_run_names_its_segmenter_runtime_and_threads():
    """The summary says which weights made the masks (their payload hash), on which runtime
    and how many torch threads; a run on the simulator's masks names no segmenter."""
    from tabgrasp.bench.observers import describe_cable_segmenter
    from tabgrasp.bench.perception import run_perception
    from tabgrasp.perception.cables import PerceptionConfig

    run = run_perception(1, 0, [PerceptionConfig(masks="learned")], progress=False)["run"]
    shipped = CableSegmenter.load()
    assert run["cable_segmenter"]["payload_sha256"] == shipped.header["payload_sha256"]
    assert run["cable_segmenter"]["runtime"] in ("onnxruntime", "torchscript", "eager")
    assert run["environment"]["threads"] == torch.get_num_threads()
    # before any image: compiled for the rig's size so that the runtime is named
    described = describe_cable_segmenter(shipped, (480, 640))
    assert described["runtime"] == run["cable_segmenter"]["runtime"]
    assert describe_cable_segmenter(None) is None
    truth = run_perception(1, 0, [PerceptionConfig(masks="truth")], progress=False)["run"]
    assert truth["cable_segmenter"] is None


@pytest.mark.slow
def test_a_planning_run_on_learned_masks_names_the_segmenter_and_its_threads():
    """Two workers: the record comes from a worker, where perception runs on one torch
    thread, forked or spawned (where this process has rendered: in the full run, this
    module's earlier tests have)."""
    from tabgrasp.bench.planning import run_planning

    run = run_planning(2, 4, ["tabgrasp"], workers=2, perception="local-learned", progress=False)
    described = run["run"]["cable_segmenter"]
    assert described["payload_sha256"] == CableSegmenter.load().header["payload_sha256"]
    assert described["runtime"] in ("onnxruntime", "torchscript", "eager")
    assert run["run"]["environment"]["threads"] == 1
    truth = run_planning(1, 4, ["tabgrasp"], progress=False)["run"]
    assert truth["cable_segmenter"] is None
