"""Learned cable segmentation: a small network that turns an RGB render into a cable mask.

Candidates of the same size class (``docs/design.md``):

* ``"unet_mnv3s"`` (:class:`CableUNet`, shipped): torchvision's MobileNetV3-small feature
  extractor (randomly initialised: no pretrained weights can be downloaded here) as the
  encoder, a U-Net decoder of depthwise-separable blocks with skip connections down to
  stride 2, and a sub-pixel head (each stride-2 cell predicts its 2 x 2 full-resolution
  pixels), so that cables 4-6 px wide keep their edges. 0.90 M parameters, 3.8 MB file.
* ``"lraspp_mnv3l"`` (:class:`LRASPPWrapper`): torchvision's ``lraspp_mobilenet_v3_large``
  with one class. Its finest branch is at stride 8 and its output is upsampled bilinearly
  from there: downsampling a ground-truth mask by 8 and upsampling it back already caps the
  IoU at about 0.71 at 0.2 m and 0.62 at 0.3 m working distance (by 2: 0.99 / 0.97).
  3.2 M parameters, 12.9 MB.

The U-Net with the sub-pixel head is shipped: it beats LR-ASPP clearly at the same steps,
and a full-resolution head costs 2.7 times the compute per step for a small gain.

Shipped weights (``weights/cable_seg.pt``; record with curve and per-image IoU in
``weights/cable_seg.json``): ``tabgrasp train cable-seg --seed 0 --out
python/tabgrasp/models/weights/cable_seg.pt`` (100 scenes x 4 poses x 2 cameras = 800
training images, 8000 steps of 8 crops, dark cable pixels weighted 5 times in the BCE, one
torch thread; :mod:`tabgrasp.training.cable_segmenter`). The probability threshold, 0.7, was
chosen on the validation scenes (``choose_threshold``) and is stored with the weights.
Held-out IoU at 640 x 480 with random appearance (80 images of 10 scenes never used in
training nor for any choice): mean 0.86 (target 0.85). Mirror-image averaging (``flip=True``
in :meth:`CableSegmenter.predict`) adds about 0.005 but doubles the inference time, so it is
off by default. With two torch threads inference needs ``OMP_WAIT_POLICY=PASSIVE``
(otherwise OpenMP's spinning threads make it many times slower). The runs behind these
choices are in this file's git history.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torchvision
from torch import nn
from torch.nn import functional as F

from .blocks import UpBlock
from .inference import CompiledModel, spatial_size
from .weights import load_state_strict, load_weights, save_weights

__all__ = [
    "ARCHITECTURES",
    "CableSegmenter",
    "CableUNet",
    "LRASPPWrapper",
    "SHIPPED_WEIGHTS",
    "build_network",
    "normalize",
    "parameter_count",
]

# The encoder's strides 2, 4, 8, 16, 32 end after these layers of mobilenet_v3_small.features
# (0: stride 2, 1: stride 4, 2-3: stride 8, 4-8: stride 16, 9-11: stride 32). Layer 12 (the
# 576-channel 1x1 conv) is dropped: it holds parameters, not resolution.
_MNV3S_STAGE_ENDS = (1, 2, 4, 9, 12)
_MNV3S_STAGE_CHANNELS = (16, 16, 24, 48, 96)


class CableUNet(nn.Module):
    """MobileNetV3-small encoder, separable U-Net decoder to stride 2, sub-pixel head.

    The head predicts, at stride 2, the four logits of each 2 x 2 block of full-resolution
    pixels (``pixel_shuffle``): full-resolution edges for 6 px wide cables without any
    full-resolution convolution (a full-resolution stem + separable head scored 0.02 IoU
    more per step but cost 2.7 times the training compute, see the module docstring).

    Input ``(B, 3, H, W)`` float (normalised RGB, see :func:`normalize`), H and W multiples
    of 32; output ``(B, 1, H, W)`` logits.

    Parameters
    ----------
    rgb_skip : bool
        Also hand the last (stride-2) decoder block the input pixels themselves, each 2 x 2
        block as 12 channels (``pixel_unshuffle``): the sub-pixel head then sees the exact
        full-resolution values it places its edges by, not only the encoder's 16 first-layer
        features, for about 5 % more compute.
    """

    decoder_channels = (64, 48, 32, 24)

    def __init__(self, rgb_skip: bool = False) -> None:
        super().__init__()
        self.rgb_skip = bool(rgb_skip)
        features = torchvision.models.mobilenet_v3_small(weights=None).features
        starts = (0, *_MNV3S_STAGE_ENDS[:-1])
        self.stages = nn.ModuleList(
            nn.Sequential(*features[start:end]) for start, end in zip(starts, _MNV3S_STAGE_ENDS)
        )
        skips = list(_MNV3S_STAGE_CHANNELS[:-1][::-1])  # stride 16, 8, 4, 2
        if self.rgb_skip:
            skips[-1] += 3 * 2 * 2
        ins = (_MNV3S_STAGE_CHANNELS[-1], *self.decoder_channels[:-1])
        self.up_blocks = nn.ModuleList(
            UpBlock(i, s, o) for i, s, o in zip(ins, skips, self.decoder_channels)
        )
        self.head = nn.Conv2d(self.decoder_channels[-1], 4, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skips = []
        y = x
        for stage in self.stages:
            y = stage(y)
            skips.append(y)
        if self.rgb_skip:
            skips[0] = torch.cat([skips[0], F.pixel_unshuffle(x, 2)], dim=1)
        y = skips.pop()
        for block in self.up_blocks:
            y = block(y, skips.pop())
        return F.pixel_shuffle(self.head(y), 2)


class LRASPPWrapper(nn.Module):
    """torchvision's LR-ASPP MobileNetV3-large, returning the logit tensor only."""

    def __init__(self) -> None:
        super().__init__()
        self.net = torchvision.models.segmentation.lraspp_mobilenet_v3_large(
            weights=None, weights_backbone=None, num_classes=1
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)["out"]


ARCHITECTURES = {
    "unet_mnv3s": CableUNet,
    "unet_mnv3s_rgb": lambda: CableUNet(rgb_skip=True),
    "lraspp_mnv3l": LRASPPWrapper,
}


def build_network(architecture: str) -> nn.Module:
    """A freshly initialised network by name (one of :data:`ARCHITECTURES`)."""
    if architecture not in ARCHITECTURES:
        raise ValueError(
            f"unknown architecture {architecture!r}; choose one of {sorted(ARCHITECTURES)}"
        )
    return ARCHITECTURES[architecture]()


def parameter_count(network: nn.Module) -> int:
    return sum(p.numel() for p in network.parameters())


def normalize(rgb: torch.Tensor) -> torch.Tensor:
    """``(B, H, W, 3)`` uint8 -> ``(B, 3, H, W)`` float32 roughly in [-2, 2]."""
    return (rgb.permute(0, 3, 1, 2).float() / 255.0 - 0.5) / 0.25


# ---------------------------------------------------------------------------- inference
TASK = "cable_seg"
DEFAULT_ARCHITECTURE = "unet_mnv3s"
SIZE_MULTIPLE = 32  # the encoder's total stride: inputs are padded up to a multiple of it
INPUT_SPEC = {
    "size_multiple": SIZE_MULTIPLE,
    "nominal_size": [480, 640],
    "channels": "RGB",
    "dtype": "uint8",
}
SHIPPED_WEIGHTS = Path(__file__).resolve().parent / "weights" / "cable_seg.pt"
_MAX_SIDE = 4096
_CHUNK = 4  # images per forward pass in predict_batch: bounds the activation memory


def _check_threshold(threshold: float) -> float:
    value = float(threshold)
    if not 0.0 < value < 1.0:
        raise ValueError(f"threshold must be in (0, 1), got {threshold!r}")
    return value


def _check_images(images: object, name: str, ndim: int) -> np.ndarray:
    if not isinstance(images, np.ndarray):
        raise ValueError(f"{name} must be a numpy array, got {type(images).__name__}")
    shape = "(H, W, 3)" if ndim == 3 else "(B, H, W, 3)"
    if images.ndim != ndim or images.shape[-1] != 3:
        raise ValueError(f"{name} must have shape {shape}, got {images.shape}")
    if images.dtype != np.uint8:
        raise ValueError(f"{name} must be uint8 RGB (0..255), got dtype {images.dtype}")
    height, width = images.shape[-3:-1]
    if not (SIZE_MULTIPLE <= height <= _MAX_SIDE and SIZE_MULTIPLE <= width <= _MAX_SIDE):
        raise ValueError(
            f"{name}: height and width must be in [{SIZE_MULTIPLE}, {_MAX_SIDE}] pixels, "
            f"got {height} x {width}"
        )
    if ndim == 4 and images.shape[0] == 0:
        raise ValueError(f"{name} is empty")
    return images


class CableSegmenter(CompiledModel):
    """A trained cable segmentation network: RGB image in, binary cable mask out.

    The shipped weights (``tabgrasp/models/weights/cable_seg.pt``) are a
    ``"unet_mnv3s"`` trained by ``tabgrasp train cable-seg`` on our own renders; their
    training record (command, curve, held-out IoU) is ``weights/cable_seg.json``.

    Parameters
    ----------
    network : torch.nn.Module
        One of :data:`ARCHITECTURES`, producing ``(B, 1, H, W)`` logits.
    architecture : str
        Its name.
    threshold : float
        Probability above which a pixel is a cable, in (0, 1).
    header : dict, optional
        The weights file header it was loaded from.
    flip : bool
        Default of the methods' ``flip``: average the probabilities of the image and of its
        mirror image (horizontal flip test-time augmentation). Off by default: it doubles
        the inference time for a small gain (see the module docstring).
    optimize : bool
        Compile the network for inference, per image size on its first call
        (:class:`~tabgrasp.models.inference.CompiledForward`); leave it False for a network
        that is still being trained.
    runtime : str
        With ``optimize``: one of :data:`tabgrasp.models.inference.RUNTIMES` (default
        ``"auto"``: ONNX Runtime where installed, else TorchScript).

    Notes
    -----
    Inference runs on the CPU with torch's current thread count (``torch.set_num_threads``;
    an ONNX Runtime session takes it when it is made).
    """

    def __init__(
        self,
        network: nn.Module,
        architecture: str,
        threshold: float = 0.5,
        header: dict | None = None,
        flip: bool = False,
        optimize: bool = False,
        runtime: str = "auto",
    ) -> None:
        self.network = network.eval().to(memory_format=torch.channels_last)
        self.architecture = architecture
        self.threshold = _check_threshold(threshold)
        self.header = header or {}
        self.flip = bool(flip)
        self._compile_network(optimize, runtime)

    @classmethod
    def load(
        cls,
        path: str | Path | None = None,
        threshold: float | None = None,
        flip: bool = False,
        runtime: str = "auto",
    ) -> CableSegmenter:
        """Load weights written by :meth:`save` (None: the weights shipped with tabgrasp),
        optimised for inference.

        ``threshold`` and ``flip`` are passed to the constructor; a None threshold is the
        one stored with the weights (chosen on validation scenes by the training, see
        :func:`tabgrasp.training.cable_segmenter.choose_threshold`), or 0.5 for files without one.
        ``runtime`` is one of :data:`tabgrasp.models.inference.RUNTIMES` (default ``"auto"``:
        ONNX Runtime where installed); each image size is compiled on its first call.

        Raises
        ------
        ValueError
            The file is not a cable segmentation weights file, is truncated or corrupted,
            or its tensors do not fit its architecture.
        """
        path = SHIPPED_WEIGHTS if path is None else Path(path)
        state_dict, header = load_weights(path, task=TASK, architectures=tuple(ARCHITECTURES))
        network = build_network(header["architecture"])
        load_state_strict(network, state_dict, path, header["architecture"])
        if threshold is None:
            threshold = header.get("metadata", {}).get("threshold", 0.5)
        return cls(
            network, header["architecture"], threshold, header, flip, optimize=True, runtime=runtime
        )

    def save(self, path: str | Path, metadata: dict | None = None) -> dict:
        """Write the network to a weights file (:mod:`tabgrasp.models.weights`)."""
        return save_weights(
            path,
            self.network.state_dict(),
            task=TASK,
            architecture=self.architecture,
            input_spec=INPUT_SPEC,
            metadata=metadata,
        )

    def compile_for_inference(self, size: int | tuple[int, int] | None = None) -> str:
        """Compile the network for images of ``size`` ((H, W), or H = W) now rather than on
        the first image of that size; returns the runtime that serves them.

        Raises
        ------
        ValueError
            ``size`` is None: the segmenter reads images of any size.
        """
        if size is None:
            return super().compile_for_inference(None)  # raises: no size of its own
        height, width = spatial_size(size)
        return super().compile_for_inference(
            (height + (-height % SIZE_MULTIPLE), width + (-width % SIZE_MULTIPLE))
        )

    def _probabilities(self, x: torch.Tensor, height: int, width: int) -> torch.Tensor:
        """(B, H, W) probabilities of normalised (B, 3, H, W) images, cropped to H x W."""
        pad_h, pad_w = -height % SIZE_MULTIPLE, -width % SIZE_MULTIPLE
        if pad_h or pad_w:  # replicate: a black border would look like background
            x = F.pad(x, (0, pad_w, 0, pad_h), mode="replicate")
        logits = self._forward(x.contiguous(memory_format=torch.channels_last))
        return torch.sigmoid(logits[:, 0, :height, :width])

    def probabilities_batch(self, images: np.ndarray, flip: bool | None = None) -> np.ndarray:
        """Cable probability per pixel.

        Parameters
        ----------
        images : (B, H, W, 3) uint8 array
            RGB images of one size, H and W in [32, 4096].
        flip : bool, optional
            Average with the (flipped back) probabilities of the mirror images; None: the
            segmenter's default. The image is mirrored before padding, so the padding stays
            on the right and the sub-pixel head sees a plain image either way.

        Returns
        -------
        (B, H, W) float32 array in [0, 1]
        """
        images = _check_images(images, "images", 4)
        flip = self.flip if flip is None else bool(flip)
        height, width = images.shape[1:3]
        out = np.empty(images.shape[:3], dtype=np.float32)
        self.network.eval()
        with torch.inference_mode():
            for start in range(0, len(images), _CHUNK):
                x = normalize(torch.from_numpy(images[start : start + _CHUNK]))
                probability = self._probabilities(x, height, width)
                if flip:
                    mirrored = self._probabilities(x.flip(-1), height, width).flip(-1)
                    probability = 0.5 * (probability + mirrored)
                out[start : start + _CHUNK] = probability.numpy()
        return out

    def probabilities(self, rgb: np.ndarray, flip: bool | None = None) -> np.ndarray:
        """(H, W) float32 cable probability of one (H, W, 3) uint8 RGB image.

        ``flip`` as in :meth:`probabilities_batch`.
        """
        return self.probabilities_batch(_check_images(rgb, "rgb", 3)[None], flip)[0]

    def predict_batch(
        self, images: np.ndarray, threshold: float | None = None, flip: bool | None = None
    ) -> np.ndarray:
        """(B, H, W) bool cable masks of (B, H, W, 3) uint8 RGB images.

        ``threshold`` and ``flip`` as in :meth:`predict`.
        """
        limit = self.threshold if threshold is None else _check_threshold(threshold)
        return self.probabilities_batch(images, flip) > limit

    def predict(
        self, rgb: np.ndarray, threshold: float | None = None, flip: bool | None = None
    ) -> np.ndarray:
        """(H, W) bool cable mask of one (H, W, 3) uint8 RGB image.

        Parameters
        ----------
        rgb : (H, W, 3) uint8 array
            H and W in [32, 4096]; any size works (padded internally to a multiple of 32).
        threshold : float, optional
            Overrides the segmenter's threshold for this call.
        flip : bool, optional
            Overrides the segmenter's ``flip`` (mirror-image averaging) for this call.
        """
        limit = self.threshold if threshold is None else _check_threshold(threshold)
        return self.probabilities(rgb, flip) > limit
