"""Our own promptable pull tab segmenter: the SAM prompt interface, prompts as input channels.

:class:`PullTabSegmenter` answers ``segment(image, box, points, labels) -> mask`` like
:class:`tabgrasp.models.sam.SamSegmenter`, so the two are interchangeable in
:func:`tabgrasp.perception.detect_pulltab`. It resamples the box's ROI
(:mod:`tabgrasp.models.roi`; any image size works, the box fixes the scale) and feeds a
:class:`~tabgrasp.models.pulltab_nets.PromptSegNet` six channels:

* normalised RGB (3),
* the box: 1 inside, 0 outside,
* foreground points, background points: a Gaussian blob (sigma ``BLOB_SIGMA`` ROI pixels,
  peak 1) at each point, the maximum where blobs overlap.

The mask logits are resampled back onto the image grid and thresholded.

The shipped weights (``weights/pulltab_seg.pt``) are a fine-tune. ``tabgrasp train pulltab-seg
--seed 0`` trains the base: the first and the refined prompt, 12,000 steps of 24 on two
threads, dark pixels at the tab's outline weighted 5 times in the BCE (108 min on the 2 CPU
cores; held-out IoU, 2,000 samples, first / refined prompt: 0.892 / 0.901 mean). Then
``tabgrasp train pulltab-seg --seed 2 --init-weights <base> --learning-rate 5e-4 --steps 1000``
on a data set whose rig heights reach 8 cm (``tabgrasp data pulltabs --heights -0.01 0.08``;
17 min; record: ``weights/pulltab_seg.json``, which names the base by hash); the fine-tune's
measurements are in docs/decisions/0013.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from numpy.typing import ArrayLike
from torch import nn

from .inference import CompiledModel
from .keypoints import normalise_rgb
from .prompt_checks import check_box
from .pulltab_nets import SEGMENTER_ARCHITECTURES, build_segmenter_network
from .roi import ROI_SIZE, crop_to_roi, roi_from_boxes, sample_from_roi, sample_to_roi
from .weights import load_state_strict, load_weights, save_weights

__all__ = [
    "BLOB_SIGMA",
    "PullTabSegmenter",
    "SEGMENTER_TASK",
    "SHIPPED_SEGMENTER_WEIGHTS",
    "prompt_channels",
    "segmenter_inputs",
]

SEGMENTER_TASK = "pulltab_seg"
SHIPPED_SEGMENTER_WEIGHTS = Path(__file__).resolve().parent / "weights" / "pulltab_seg.pt"
BLOB_SIGMA = 4.0  # ROI pixels: about 1.5 image pixels at 0.2 m, a point is not a region
INPUT_SPEC = {
    "roi_size": ROI_SIZE,
    "channels": "RGB, box, foreground blobs, background blobs; ROI of the box",
    "dtype": "uint8 image",
}
_MAX_POINTS = 16
_MAX_SIDE = 4096


def prompt_channels(
    boxes: torch.Tensor,
    points: Sequence[np.ndarray],
    labels: Sequence[np.ndarray],
    origin: torch.Tensor,
    scale: torch.Tensor,
) -> torch.Tensor:
    """Box, foreground and background channels in each ROI.

    Parameters
    ----------
    boxes : (B, 4) tensor
        Image pixels.
    points : sequence of B (P_b, 2) arrays
        Image pixels; P_b may be 0.
    labels : sequence of B (P_b,) arrays
        1 foreground, 0 background.
    origin, scale : (B, 2), (B,) tensors
        The ROIs.

    Returns
    -------
    (B, 3, R, R) float tensor
    """
    steps = torch.arange(ROI_SIZE, dtype=torch.float32)
    batch = len(boxes)
    box_roi = crop_to_roi(boxes.view(batch, 2, 2).float(), origin, scale)  # (B, 2 corners, 2)
    inside_u = (steps >= box_roi[:, 0, 0, None]) & (steps <= box_roi[:, 1, 0, None])
    inside_v = (steps >= box_roi[:, 0, 1, None]) & (steps <= box_roi[:, 1, 1, None])
    box_channel = (inside_v[:, :, None] & inside_u[:, None, :]).float()
    blobs = torch.zeros(batch, 2, ROI_SIZE, ROI_SIZE)
    for b in range(batch):
        if len(points[b]) == 0:
            continue
        roi_points = crop_to_roi(
            torch.as_tensor(np.asarray(points[b]), dtype=torch.float32)[None],
            origin[b : b + 1],
            scale[b : b + 1],
        )[0]
        du = steps[None, None, :] - roi_points[:, 0, None, None]
        dv = steps[None, :, None] - roi_points[:, 1, None, None]
        gaussians = torch.exp(-(du**2 + dv**2) / (2.0 * BLOB_SIGMA**2))  # (P, R, R)
        is_foreground = torch.as_tensor(np.asarray(labels[b]) == 1)
        for channel, chosen in ((0, is_foreground), (1, ~is_foreground)):
            if chosen.any():
                blobs[b, channel] = gaussians[chosen].amax(dim=0)
    return torch.cat([box_channel[:, None], blobs], dim=1)


def segmenter_inputs(
    images: torch.Tensor,
    boxes: ArrayLike,
    points: Sequence[np.ndarray],
    labels: Sequence[np.ndarray],
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Network input of a batch: ROI of RGB plus the three prompt channels.

    Parameters
    ----------
    images : (B, 3, H, W) float tensor in [0, 1]
    boxes : (B, 4) array
    points, labels : sequences of B arrays, see :func:`prompt_channels`

    Returns
    -------
    x : (B, 6, R, R) tensor
    origin : (B, 2) tensor
    scale : (B,) tensor
    """
    boxes = torch.as_tensor(np.asarray(boxes), dtype=torch.float32)
    origin, scale = roi_from_boxes(boxes)
    rgb = normalise_rgb(sample_to_roi(images, origin, scale))
    return torch.cat([rgb, prompt_channels(boxes, points, labels, origin, scale)], 1), origin, scale


def _check_image(image: object) -> np.ndarray:
    array = np.asarray(image)
    if array.ndim != 3 or array.shape[2] != 3 or array.dtype != np.uint8:
        raise ValueError(f"image must be (H, W, 3) uint8, got {array.dtype} {array.shape}")
    if not (8 <= array.shape[0] <= _MAX_SIDE and 8 <= array.shape[1] <= _MAX_SIDE):
        raise ValueError(f"image sides must be in [8, {_MAX_SIDE}], got {array.shape[:2]}")
    return array


def _check_prompt(box, points, labels, width: int, height: int):
    if box is None:
        raise ValueError("this segmenter needs a box prompt (its ROI and scale come from it)")
    box = check_box(box, width, height)
    if (points is None) != (labels is None):
        raise ValueError("points and labels go together")
    if points is None:
        return box, np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    labels = np.asarray(labels).reshape(-1)
    if len(points) > _MAX_POINTS or not np.isfinite(points).all():
        raise ValueError(f"points must be finite, at most {_MAX_POINTS}")
    if labels.shape != (len(points),) or not np.isin(labels, (0, 1)).all():
        raise ValueError("labels must be one 0 (background) or 1 (foreground) per point")
    return box, points, labels.astype(np.int64)


class PullTabSegmenter(CompiledModel):
    """A trained promptable tab segmenter (same interface as the SAM adapter).

    Parameters
    ----------
    network : torch.nn.Module
        A :data:`~tabgrasp.models.pulltab_nets.SEGMENTER_ARCHITECTURES` network.
    architecture : str
    threshold : float
        Probability above which a pixel is tab, in (0, 1).
    header : dict, optional
    optimize : bool
        Compile the network for inference on the first call
        (:class:`~tabgrasp.models.inference.CompiledForward`; False while it is being trained).
    runtime : str
        With ``optimize``: one of :data:`tabgrasp.models.inference.RUNTIMES` (default
        ``"auto"``: ONNX Runtime where installed, else TorchScript).
    """

    input_size = ROI_SIZE

    def __init__(
        self,
        network: nn.Module,
        architecture: str,
        threshold: float = 0.5,
        header: dict | None = None,
        optimize: bool = False,
        runtime: str = "auto",
    ) -> None:
        if architecture not in SEGMENTER_ARCHITECTURES:
            raise ValueError(f"unknown segmenter architecture {architecture!r}")
        if not 0.0 < float(threshold) < 1.0:
            raise ValueError(f"threshold must be in (0, 1), got {threshold!r}")
        self.network = network.eval()
        self.architecture = architecture
        self.threshold = float(threshold)
        self.header = header or {}
        self._compile_network(optimize, runtime)

    @classmethod
    def load(
        cls, path: str | Path | None = None, threshold: float = 0.5, runtime: str = "auto"
    ) -> PullTabSegmenter:
        """Load weights written by :meth:`save` (None: the shipped weights), optimised for
        inference by ``runtime`` (:data:`tabgrasp.models.inference.RUNTIMES`).

        Raises
        ------
        FileNotFoundError
            No such file.
        ValueError
            Not a tab segmenter weights file, truncated or corrupted, or tensors that do not
            fit its architecture.
        """
        path = SHIPPED_SEGMENTER_WEIGHTS if path is None else Path(path)
        state_dict, header = load_weights(
            path, task=SEGMENTER_TASK, architectures=tuple(SEGMENTER_ARCHITECTURES)
        )
        network = build_segmenter_network(header["architecture"])
        load_state_strict(network, state_dict, path, header["architecture"])
        return cls(network, header["architecture"], threshold, header, True, runtime)

    def save(self, path: str | Path, metadata: dict | None = None) -> dict:
        """Write the network to a weights file (:mod:`tabgrasp.models.weights`)."""
        return save_weights(
            path,
            self.network.state_dict(),
            task=SEGMENTER_TASK,
            architecture=self.architecture,
            input_spec=INPUT_SPEC,
            metadata=metadata,
        )

    def segment(
        self,
        image: ArrayLike,
        box: ArrayLike | None = None,
        points: ArrayLike | None = None,
        labels: ArrayLike | None = None,
    ) -> np.ndarray:
        """Mask of the tab the prompt names.

        Parameters
        ----------
        image : (H, W, 3) uint8 array
        box : (4,) array
            ``(u_min, v_min, u_max, v_max)`` in pixels (required: it sets the ROI).
        points : (N, 2) array, optional
            Prompt points (u, v), at most 16.
        labels : (N,) array, optional
            1 foreground, 0 background, one per point.

        Returns
        -------
        (H, W) bool array
        """
        return self.segment_batch(np.asarray(image)[None], [box], [points], [labels])[0]

    def segment_batch(
        self,
        images: np.ndarray,
        boxes: Sequence[ArrayLike],
        points: Sequence[ArrayLike | None],
        labels: Sequence[ArrayLike | None],
    ) -> np.ndarray:
        """:meth:`segment` for B images of one size in one forward pass.

        Parameters
        ----------
        images : (B, H, W, 3) uint8 array
        boxes : B (4,) arrays
        points, labels : B arrays (or None) each

        Returns
        -------
        (B, H, W) bool array
        """
        images = np.asarray(images)
        if images.ndim != 4 or len(images) == 0:
            raise ValueError(f"images must be (B, H, W, 3) with B >= 1, got {images.shape}")
        for image in images[:1]:
            _check_image(image)
        if not (len(boxes) == len(points) == len(labels) == len(images)):
            raise ValueError("one box, points and labels entry per image")
        height, width = images.shape[1:3]
        prompts = [_check_prompt(*p, width, height) for p in zip(boxes, points, labels)]
        tensor = torch.from_numpy(np.ascontiguousarray(images)).permute(0, 3, 1, 2).float() / 255.0
        with torch.inference_mode():
            x, origin, scale = segmenter_inputs(
                tensor,
                np.array([p[0] for p in prompts]),
                [p[1] for p in prompts],
                [p[2] for p in prompts],
            )
            probabilities = torch.sigmoid(self._forward(x))
            # Outside the ROI the resampling gives 0: no tab there (the box holds the tab).
            back = sample_from_roi(probabilities, origin, scale, width, height)
        return back[:, 0].numpy() > self.threshold
