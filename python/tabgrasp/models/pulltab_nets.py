"""Networks of the pull tab models: key points (heatmaps or direct regression), promptable masks.

All three read a ``ROI_SIZE`` square (:mod:`tabgrasp.models.roi`) and share one encoder:
torchvision's ``mobilenet_v3_small(weights=None)`` feature extractor (randomly initialised,
no pretrained weights can be downloaded here) whose first convolution takes the extra input
channels, cut into its five resolution stages (strides 2, 4, 8, 16, 32).

* ``"heatmap_mnv3s"`` (:class:`KeypointHeatmapNet`): a U-Net style decoder back to stride 4
  and one heatmap per key point; :func:`soft_argmax` turns each into an expected position
  (differentiable, sub-cell) and a spread.
* ``"regress_mnv3s"`` (:class:`KeypointRegressionNet`): the full MobileNetV3-small trunk,
  global pooling and an MLP to 10 numbers, the five positions directly.
* ``"promptseg_mnv3s"`` (:class:`PromptSegNet`): the encoder on RGB + three prompt channels,
  a decoder to stride 2, one mask logit map upsampled to the ROI.

Training and inference run in ``torch.channels_last`` memory format: on the CPU its
depthwise convolutions take about half the time of the default layout.
"""

from __future__ import annotations

import torch
import torchvision
from torch import nn
from torch.nn import functional as F

from .blocks import UpBlock, separable

__all__ = [
    "KEYPOINT_ARCHITECTURES",
    "N_KEYPOINTS",
    "SEGMENTER_ARCHITECTURES",
    "HEATMAP_STRIDE",
    "KeypointHeatmapNet",
    "KeypointRegressionNet",
    "PromptSegNet",
    "build_keypoint_network",
    "build_segmenter_network",
    "soft_argmax",
]

N_KEYPOINTS = 5
HEATMAP_STRIDE = 4
# Stages of mobilenet_v3_small.features: layer 0 ends stride 2, 1 stride 4, 2-3 stride 8,
# 4-8 stride 16, 9-11 stride 32 (layer 12, the 576-channel 1x1, adds no resolution).
_STAGE_ENDS = (1, 2, 4, 9, 12)
_STAGE_CHANNELS = (16, 16, 24, 48, 96)


_BATCH_NORM_MOMENTUM = 0.1


def _mobilenet_features(in_channels: int) -> nn.Sequential:
    """MobileNetV3-small features with a first convolution for ``in_channels`` inputs.

    torchvision builds MobileNetV3 with batch norm momentum 0.01 (made for hundreds of
    thousands of steps); after the few thousand steps a CPU allows, its running statistics
    still lag the weights and evaluation-mode outputs are off by pixels. 0.1, the default,
    follows within tens of steps.
    """
    features = torchvision.models.mobilenet_v3_small(weights=None).features
    for module in features.modules():
        if isinstance(module, nn.BatchNorm2d):
            module.momentum = _BATCH_NORM_MOMENTUM
    first = features[0][0]
    features[0][0] = nn.Conv2d(
        in_channels,
        first.out_channels,
        first.kernel_size,
        first.stride,
        first.padding,
        bias=False,
    )
    return features


def _stages(features: nn.Sequential) -> nn.ModuleList:
    starts = (0, *_STAGE_ENDS[:-1])
    return nn.ModuleList(nn.Sequential(*features[a:b]) for a, b in zip(starts, _STAGE_ENDS))


class _EncoderDecoder(nn.Module):
    """Encoder stages and up-blocks down to the stage of ``finest_stage`` (0: stride 2)."""

    def __init__(self, in_channels: int, decoder_channels: tuple[int, ...]) -> None:
        super().__init__()
        self.stages = _stages(_mobilenet_features(in_channels))
        skips = _STAGE_CHANNELS[:-1][::-1][: len(decoder_channels)]
        ins = (_STAGE_CHANNELS[-1], *decoder_channels[:-1])
        self.up_blocks = nn.ModuleList(
            UpBlock(i, s, o) for i, s, o in zip(ins, skips, decoder_channels)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x.contiguous(memory_format=torch.channels_last)
        skips = []
        for stage in self.stages:
            x = stage(x)
            skips.append(x)
        y = skips.pop()
        for block in self.up_blocks:
            y = block(y, skips.pop())
        return y


def soft_argmax(logits: torch.Tensor, stride: int = HEATMAP_STRIDE) -> tuple[torch.Tensor, ...]:
    """Expected position and spread of each heatmap's softmax distribution.

    Parameters
    ----------
    logits : (B, K, h, w) tensor
        Heatmap cell (a, b) covers input pixels ``stride*b .. stride*b + stride - 1``; its
        centre is input pixel ``stride*b + (stride - 1) / 2``.
    stride : int

    Returns
    -------
    positions : (B, K, 2) tensor
        (u, v) in input pixels.
    spread : (B, K) tensor
        Root of the summed variances along u and v, input pixels: small for a sharp peak.
    """
    batch, count, height, width = logits.shape
    probabilities = torch.softmax(logits.flatten(2), dim=-1).view(batch, count, height, width)
    offset = 0.5 * (stride - 1)
    us = torch.arange(width, dtype=logits.dtype) * stride + offset
    vs = torch.arange(height, dtype=logits.dtype) * stride + offset
    pu, pv = probabilities.sum(dim=2), probabilities.sum(dim=3)  # marginals (B, K, w), (B, K, h)
    u, v = (pu * us).sum(-1), (pv * vs).sum(-1)
    variance = (pu * (us - u[..., None]) ** 2).sum(-1) + (pv * (vs - v[..., None]) ** 2).sum(-1)
    return torch.stack([u, v], dim=-1), variance.clamp_min(0.0).sqrt()


class KeypointHeatmapNet(nn.Module):
    """Heatmaps at stride 4 and soft-argmax.

    Input ``(B, 4, R, R)``: normalised RGB and the mask channel. ``forward`` returns the
    heatmap logits ``(B, 5, R/4, R/4)``; :meth:`keypoints` the positions ``(B, 5, 2)`` in
    ROI pixels and their spread ``(B, 5)``.
    """

    decoder_channels = (64, 48, 32)  # stride 16, 8, 4

    def __init__(self, in_channels: int = 4) -> None:
        super().__init__()
        self.body = _EncoderDecoder(in_channels, self.decoder_channels)
        self.head = nn.Sequential(
            separable(self.decoder_channels[-1], 32), nn.Conv2d(32, N_KEYPOINTS, 1)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.body(x))

    @staticmethod
    def decode(output: torch.Tensor, size: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Positions (B, 5, 2) and spread (B, 5), ROI pixels, from ``forward``'s output."""
        return soft_argmax(output, HEATMAP_STRIDE)

    def keypoints(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.decode(self.forward(x), x.shape[-1])


class KeypointRegressionNet(nn.Module):
    """MobileNetV3-small, global average pooling, MLP to the 10 coordinates.

    The last layer predicts offsets from the ROI centre in units of half the ROI side.
    :meth:`keypoints` returns ``(B, 5, 2)`` ROI pixels and a spread of zeros (a regressor
    says nothing about its own certainty).
    """

    def __init__(self, in_channels: int = 4, hidden: int = 256) -> None:
        super().__init__()
        self.features = _mobilenet_features(in_channels)
        self.head = nn.Sequential(
            nn.Linear(576, hidden), nn.Hardswish(), nn.Linear(hidden, 2 * N_KEYPOINTS)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        features = self.features(x.contiguous(memory_format=torch.channels_last))
        pooled = F.adaptive_avg_pool2d(features, 1).flatten(1)
        return self.head(pooled).view(-1, N_KEYPOINTS, 2)

    @staticmethod
    def decode(output: torch.Tensor, size: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Positions (B, 5, 2) in ROI pixels and a zero spread, from ``forward``'s output."""
        half = 0.5 * size
        positions = (half - 0.5) + half * output
        return positions, torch.zeros(positions.shape[:2], dtype=positions.dtype)

    def keypoints(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.decode(self.forward(x), x.shape[-1])


class PromptSegNet(nn.Module):
    """Promptable mask network: RGB + box + foreground + background channels -> mask logits.

    Input ``(B, 6, R, R)``; output ``(B, 1, R, R)`` logits. The decoder stops at stride 2
    and the logits are upsampled bilinearly: at the ROI's usual magnification (about 2x)
    stride 2 is one image pixel, while a decoder stage at full resolution tripled the cost
    of a training step on the CPU.
    """

    decoder_channels = (64, 48, 32, 16)  # stride 16, 8, 4, 2

    def __init__(self, in_channels: int = 6) -> None:
        super().__init__()
        self.body = _EncoderDecoder(in_channels, self.decoder_channels)
        self.head = nn.Conv2d(self.decoder_channels[-1], 1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        logits = self.head(self.body(x))
        return F.interpolate(logits, size=x.shape[-2:], mode="bilinear", align_corners=False)


KEYPOINT_ARCHITECTURES = {
    "heatmap_mnv3s": KeypointHeatmapNet,
    "regress_mnv3s": KeypointRegressionNet,
}
SEGMENTER_ARCHITECTURES = {"promptseg_mnv3s": PromptSegNet}


def _build(registry: dict, architecture: str) -> nn.Module:
    if architecture not in registry:
        raise ValueError(f"unknown architecture {architecture!r}; choose one of {sorted(registry)}")
    return registry[architecture]().to(memory_format=torch.channels_last)


def build_keypoint_network(architecture: str) -> nn.Module:
    """A freshly initialised key point network (one of :data:`KEYPOINT_ARCHITECTURES`)."""
    return _build(KEYPOINT_ARCHITECTURES, architecture)


def build_segmenter_network(architecture: str) -> nn.Module:
    """A freshly initialised prompt segmentation network (:data:`SEGMENTER_ARCHITECTURES`)."""
    return _build(SEGMENTER_ARCHITECTURES, architecture)
