"""The SAM adapter with a tiny, randomly initialised SAM: the prompt plumbing is real."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("segment_anything")

from segment_anything.modeling import (  # noqa: E402
    ImageEncoderViT,
    MaskDecoder,
    PromptEncoder,
    Sam,
    TwoWayTransformer,
)

from tabgrasp.models.sam import SamSegmenter  # noqa: E402

SIDE = 64  # the tiny model's input side (SAM's is 1024)


def tiny_sam() -> Sam:
    torch.manual_seed(0)
    dim = 32
    return Sam(
        image_encoder=ImageEncoderViT(
            img_size=SIDE, patch_size=16, embed_dim=dim, depth=1, num_heads=2, out_chans=dim
        ),
        prompt_encoder=PromptEncoder(
            embed_dim=dim,
            image_embedding_size=(SIDE // 16, SIDE // 16),
            input_image_size=(SIDE, SIDE),
            mask_in_chans=4,
        ),
        mask_decoder=MaskDecoder(
            transformer_dim=dim,
            transformer=TwoWayTransformer(depth=1, embedding_dim=dim, num_heads=2, mlp_dim=64),
            iou_head_hidden_dim=16,
        ),
    )


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    path = tmp_path_factory.mktemp("sam") / "tiny.pth"
    torch.save(tiny_sam().state_dict(), path)
    return path


@pytest.fixture
def image():
    rng = np.random.default_rng(0)
    return rng.integers(0, 255, size=(96, 128, 3), dtype=np.uint8)


def test_prompts_reach_the_prompt_encoder_in_model_coordinates(checkpoint, image):
    segmenter = SamSegmenter.from_checkpoint(checkpoint, builder=tiny_sam)
    seen = {}
    encoder = segmenter.model.prompt_encoder
    original = encoder.forward

    def spy(points, boxes, masks):
        seen["points"], seen["boxes"] = points, boxes
        return original(points, boxes, masks)

    encoder.forward = spy
    mask = segmenter.segment(
        image, box=[10, 10, 60, 50], points=[[40, 20], [100, 80]], labels=[1, 0]
    )
    assert mask.shape == (96, 128) and mask.dtype == bool
    scale = SIDE / 128  # ResizeLongestSide: the long side becomes the model's input side
    coords, labels = seen["points"]
    np.testing.assert_allclose(coords[0].numpy(), np.array([[40, 20], [100, 80]]) * scale)
    np.testing.assert_array_equal(labels[0].numpy(), [1, 0])
    np.testing.assert_allclose(seen["boxes"].numpy().ravel(), np.array([10, 10, 60, 50]) * scale)


def test_the_same_prompt_gives_the_same_mask(checkpoint, image):
    segmenter = SamSegmenter.from_checkpoint(checkpoint, builder=tiny_sam)
    first = segmenter.segment(image, points=[[30, 30]], labels=[1])
    again = segmenter.segment(image, points=[[30, 30]], labels=[1])
    np.testing.assert_array_equal(first, again)
    assert segmenter.predict(image).shape == (96, 128)


def test_bad_checkpoints_and_prompts_are_refused(checkpoint, image, tmp_path):
    with pytest.raises(ValueError, match="not found"):
        SamSegmenter.from_checkpoint(tmp_path / "missing.pth")
    truncated = tmp_path / "truncated.pth"
    truncated.write_bytes(checkpoint.read_bytes()[:1000])
    with pytest.raises(ValueError, match="SAM checkpoint"):
        SamSegmenter.from_checkpoint(truncated, builder=tiny_sam)
    with pytest.raises(ValueError, match="model_type"):
        SamSegmenter.from_checkpoint(checkpoint, model_type="vit_q")
    segmenter = SamSegmenter.from_checkpoint(checkpoint, builder=tiny_sam)
    for kwargs in (
        {},
        {"box": [50, 10, 10, 50]},
        {"box": [500, 500, 600, 600]},
        {"points": [[1, 2]]},
        {"points": [[1, 2]], "labels": [2]},
    ):
        with pytest.raises(ValueError):
            segmenter.segment(image, **kwargs)
    with pytest.raises(ValueError, match="uint8"):
        segmenter.segment(image.astype(float), points=[[1, 2]], labels=[1])
