"""The inference runtimes of the pull tab networks against eager PyTorch (the reference)."""

from __future__ import annotations

import multiprocessing
import warnings

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from tabgrasp.models import inference  # noqa: E402
from tabgrasp.models.inference import CompiledForward  # noqa: E402
from tabgrasp.models.keypoints import KeypointDetector  # noqa: E402
from tabgrasp.models.pulltab_nets import (  # noqa: E402
    build_keypoint_network,
    build_segmenter_network,
)
from tabgrasp.models.pulltab_seg import PullTabSegmenter  # noqa: E402

ROI = 128


def _network(name: str):
    torch.manual_seed(0)
    if name == "promptseg_mnv3s":
        return build_segmenter_network(name).eval(), 6
    return build_keypoint_network(name).eval(), 4


def _eager(network, x):
    with torch.inference_mode():
        return network(x)


@pytest.mark.parametrize("runtime", ["onnxruntime", "torchscript"])
@pytest.mark.parametrize("name", ["heatmap_mnv3s", "regress_mnv3s", "promptseg_mnv3s"])
def test_each_runtime_gives_eager_modes_numbers_for_any_batch(name, runtime):
    network, channels = _network(name)
    forward = CompiledForward(network, runtime)
    generator = torch.Generator().manual_seed(1)
    for batch in (2, 5, 1):  # compiled on the first, then other batch sizes
        x = torch.rand(batch, channels, ROI, ROI, generator=generator)
        with torch.inference_mode():
            got = forward(x)
        want = _eager(network, x)
        assert forward.runtime_used == runtime
        assert got.shape == want.shape
        scale = float(want.abs().max())
        assert float((got - want).abs().max()) <= 1e-4 * scale


def _raising(net, example):
    def forward(x):
        raise RuntimeError("a kernel this CPU lacks")

    return forward


def _unavailable(net, example):
    raise inference.RuntimeUnavailable("No module named 'onnxruntime'")


def test_a_runtime_that_fails_or_disagrees_falls_through_with_a_warning(monkeypatch):
    network, channels = _network("heatmap_mnv3s")
    x = torch.rand(2, channels, ROI, ROI)
    off_by_one = {"onnxruntime": lambda net, example: lambda y: net(y) + 1.0}
    monkeypatch.setattr(inference, "_COMPILERS", {**inference._COMPILERS, **off_by_one})
    disagreeing = CompiledForward(network)
    with pytest.warns(UserWarning, match="onnxruntime not used.*off eager mode"):
        disagreeing(x)
    assert disagreeing.runtime_used == "torchscript"

    raising = {"onnxruntime": _raising, "torchscript": _raising}
    monkeypatch.setattr(inference, "_COMPILERS", raising)
    fallback = CompiledForward(network, "onnxruntime")
    with pytest.warns(UserWarning, match="RuntimeError: a kernel this CPU lacks"):
        got = fallback(x)
    np.testing.assert_array_equal(got.detach().numpy(), _eager(network, x).numpy())
    assert fallback.runtime_used == "eager"


def test_a_runtime_not_installed_is_skipped_quietly_only_under_auto(monkeypatch, recwarn):
    network, _ = _network("heatmap_mnv3s")
    missing = {**inference._COMPILERS, "onnxruntime": _unavailable}
    monkeypatch.setattr(inference, "_COMPILERS", missing)
    assert CompiledForward(network).prepare(ROI) == "torchscript"
    assert not [w for w in recwarn if "onnxruntime" in str(w.message)]
    with pytest.warns(UserWarning, match="onnxruntime is not available"):
        assert CompiledForward(network, "onnxruntime").prepare(ROI) == "torchscript"


def test_eager_runtime_is_the_network_itself_and_unknown_runtimes_raise():
    network, channels = _network("heatmap_mnv3s")
    x = torch.rand(2, channels, ROI, ROI)
    eager = CompiledForward(network, "eager")
    with torch.inference_mode():
        np.testing.assert_array_equal(eager(x).numpy(), network(x).numpy())
    assert eager.runtime_used == "eager"
    with pytest.raises(ValueError, match="runtime must be one of"):
        CompiledForward(network, "tensorrt")
    with pytest.raises(ValueError, match="runtime must be one of"):
        KeypointDetector.load(runtime="tensorrt")
    with pytest.raises(ValueError, match="runtime must be one of"):
        KeypointDetector(network, "heatmap_mnv3s", runtime="tensorrt")  # even uncompiled
    # a network still being trained is never compiled
    training = KeypointDetector(network, "heatmap_mnv3s")
    assert training.runtime == "eager" and training.runtime_used is None
    assert training.compile_for_inference() == "eager"


def _crops_masks_boxes(count: int = 4):
    generator = np.random.default_rng(2)
    crops = generator.integers(0, 256, (count, 160, 160, 3), dtype=np.uint8)
    masks = np.zeros((count, 160, 160), bool)
    masks[:, 50:110, 60:100] = True
    boxes = np.tile([40.0, 30.0, 120.0, 130.0], (count, 1))
    return crops, masks, boxes


def test_shipped_models_answer_alike_on_onnxruntime_and_torchscript():
    crops, masks, boxes = _crops_masks_boxes()
    answers = {}
    for runtime in ("onnxruntime", "torchscript"):
        detector = KeypointDetector.load(runtime=runtime)
        segmenter = PullTabSegmenter.load(runtime=runtime)
        keypoints, spread = detector.predict(crops, masks, boxes)
        mask = segmenter.segment_batch(crops, list(boxes), [None] * 4, [None] * 4)
        assert detector.runtime_used == segmenter.runtime_used == runtime
        assert detector.compile_for_inference() == segmenter.compile_for_inference() == runtime
        answers[runtime] = keypoints, spread, mask
    (k_ort, s_ort, m_ort), (k_ts, s_ts, m_ts) = answers["onnxruntime"], answers["torchscript"]
    np.testing.assert_allclose(k_ort, k_ts, atol=1e-3)  # crop pixels
    np.testing.assert_allclose(s_ort, s_ts, atol=1e-3)
    assert np.mean(m_ort != m_ts) < 1e-3  # a few pixels at the threshold at most


def _predict_in_child(detector, crops, masks, boxes, queue):
    queue.put(detector.predict(crops, masks, boxes)[0])


@pytest.fixture
def two_threads():
    previous = torch.get_num_threads()
    torch.set_num_threads(2)
    yield
    torch.set_num_threads(previous)


def _threads_in_child(queue):
    queue.put(torch.get_num_threads())


def _run_in_fork(target, *args):
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=target, args=(*args, queue))
    child.start()
    try:
        return queue.get(timeout=60)
    finally:
        child.join(timeout=10)
        if child.exitcode is None:
            child.kill()


@pytest.mark.slow
@pytest.mark.parametrize("runtime", ["onnxruntime", "torchscript"])
def test_a_forked_child_runs_the_networks_its_parent_ran_on_two_threads(two_threads, runtime):
    """A bug fixed: with two torch threads in the parent, a forked child hung at its first
    call in either runtime. tabgrasp.models now gives forked children one torch thread."""
    crops, masks, boxes = _crops_masks_boxes(2)
    detector = KeypointDetector.load(runtime=runtime)
    parent = detector.predict(crops, masks, boxes)[0]
    child = _run_in_fork(_predict_in_child, detector, crops, masks, boxes)
    np.testing.assert_array_equal(child, parent)
    assert _run_in_fork(_threads_in_child) == 1
    assert torch.get_num_threads() == 2  # the parent keeps its own


def test_each_input_size_is_compiled_up_to_max_shapes_then_eager(monkeypatch):
    network, channels = _network("heatmap_mnv3s")
    compiled_sizes = []

    def counting(net, example):
        compiled_sizes.append(example.shape[-1])
        return inference.frozen_for_inference(net, example)

    monkeypatch.setattr(inference, "_COMPILERS", {"torchscript": counting})
    forward = CompiledForward(network, "torchscript", max_shapes=2)
    for size in (128, 96, 128, 64):  # 64 is beyond max_shapes: eager mode, one warning
        x = torch.rand(2, channels, size, size)
        with torch.inference_mode(), warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            got = forward(x)
        want = _eager(network, x)
        assert float((got - want).abs().max()) <= 1e-4 * float(want.abs().max())
    assert compiled_sizes == [128, 96]
    assert [str(w.message) for w in caught] == [
        "more than 2 input sizes: the others run in eager mode"
    ]
    assert forward.compiled_shapes == [(channels, 128, 128), (channels, 96, 96)]
    assert forward.prepare(96) == "torchscript" and compiled_sizes == [128, 96]
    with pytest.raises(ValueError, match="max_shapes"):
        CompiledForward(network, max_shapes=0)


def test_new_weights_after_compilation_are_used_at_the_next_call():
    """A compiled graph holds a copy of the weights: an edit of the network's own must
    not leave it stale (zeroed weights: the heatmap logits become the same everywhere)."""
    network, channels = _network("heatmap_mnv3s")
    forward = CompiledForward(network, "onnxruntime")
    x = torch.rand(2, channels, ROI, ROI)
    with torch.inference_mode():
        before = forward(x)
    with torch.no_grad():
        for parameter in network.parameters():
            parameter.zero_()
    with torch.inference_mode():
        after = forward(x)
    want = _eager(network, x)
    assert not torch.allclose(before, want)
    assert float((after - want).abs().max()) <= 1e-6
    assert forward.runtime_used == "onnxruntime"
