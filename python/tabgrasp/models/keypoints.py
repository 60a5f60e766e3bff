"""Pull tab key points k1..k5 on a segmented crop (paper III-A-1, docs/design.md section 6).

:class:`KeypointDetector` takes the crop around a port's expected tab region, the tab mask
from a promptable segmenter and the prompt box; it resamples the box's ROI
(:mod:`tabgrasp.models.roi`), runs a MobileNetV3-small network on RGB + mask and returns
the five key points in crop pixels with a per-point spread (pixels) that the caller turns
into a confidence.

The shipped weights are two ``"heatmap_mnv3s"`` networks, both trained by ``tabgrasp train
keypoints --seed 0`` on the masks of different segmenters: ``weights/pulltab_keypoints.pt`` on
those of a 6,000-step segmenter, ``pulltab_keypoints_2.pt`` on those of the 12,000-step one
(the shipped segmenter's base, before its fine-tune on higher rig poses). Detection uses their
mean (:class:`KeypointEnsemble`, :data:`SHIPPED_KEYPOINT_ENSEMBLE`). Each training record
(data, command, curve, held-out errors; the first also the heatmap-vs-regression comparison)
lies beside it as ``.json``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

from .inference import CompiledModel
from .pulltab_nets import KEYPOINT_ARCHITECTURES, build_keypoint_network
from .roi import ROI_SIZE, roi_from_boxes, roi_to_crop, sample_to_roi
from .weights import load_state_strict, load_weights, save_weights

__all__ = [
    "KEYPOINT_TASK",
    "KeypointDetector",
    "KeypointEnsemble",
    "SHIPPED_KEYPOINT_ENSEMBLE",
    "SHIPPED_KEYPOINT_WEIGHTS",
    "check_crops",
    "keypoint_inputs",
    "normalise_rgb",
]

KEYPOINT_TASK = "pulltab_keypoints"
SHIPPED_KEYPOINT_WEIGHTS = Path(__file__).resolve().parent / "weights" / "pulltab_keypoints.pt"
#: The shipped ensemble's members: the first (:data:`SHIPPED_KEYPOINT_WEIGHTS`) and a second
#: network trained on the masks of the 12,000-step segmenter (the shipped segmenter's base).
SHIPPED_KEYPOINT_ENSEMBLE = (
    SHIPPED_KEYPOINT_WEIGHTS,
    SHIPPED_KEYPOINT_WEIGHTS.with_name("pulltab_keypoints_2.pt"),
)
INPUT_SPEC = {
    "roi_size": ROI_SIZE,
    "channels": "RGB + mask, ROI of the prompt box",
    "dtype": "uint8 crop, bool mask",
}
_MIN_CROP, _MAX_CROP = 32, 1024
_MIRROR_ORDER = [1, 0, 3, 2, 4]  # k1 <-> k2, k3 <-> k4 in a mirror image


def normalise_rgb(images: torch.Tensor) -> torch.Tensor:
    """``(B, 3, H, W)`` float RGB in [0, 1] -> roughly [-2, 2]."""
    return (images - 0.5) / 0.25


def keypoint_inputs(
    images: torch.Tensor, masks: torch.Tensor, boxes: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Network input from crops: the prompt box ROI of RGB and mask.

    Parameters
    ----------
    images : (B, 3, S, S) float tensor in [0, 1]
    masks : (B, S, S) bool or float tensor
    boxes : (B, 4) tensor
        Prompt boxes in crop pixels.

    Returns
    -------
    x : (B, 4, R, R) tensor
        Normalised RGB, then the mask as -1 (off) .. 1 (on).
    origin : (B, 2) tensor
    scale : (B,) tensor
        The ROI (see :func:`tabgrasp.models.roi.roi_from_boxes`).
    """
    origin, scale = roi_from_boxes(boxes)
    stacked = torch.cat([images, masks.to(images.dtype)[:, None]], dim=1)
    roi = sample_to_roi(stacked, origin, scale)
    x = torch.cat([normalise_rgb(roi[:, :3]), 2.0 * roi[:, 3:] - 1.0], dim=1)
    return x, origin, scale


def check_crops(crops: object, name: str = "crops") -> np.ndarray:
    """(B, S, S, 3) uint8 crops, S in [32, 1024], or ValueError."""
    if not isinstance(crops, np.ndarray) or crops.dtype != np.uint8:
        raise ValueError(f"{name} must be a uint8 numpy array")
    if crops.ndim != 4 or crops.shape[-1] != 3 or crops.shape[1] != crops.shape[2]:
        raise ValueError(f"{name} must have shape (B, S, S, 3), got {crops.shape}")
    if not (_MIN_CROP <= crops.shape[1] <= _MAX_CROP) or len(crops) == 0:
        raise ValueError(f"{name}: need B >= 1 and S in [{_MIN_CROP}, {_MAX_CROP}]")
    return crops


def _check_masks_and_boxes(
    masks: object, boxes: object, crops: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    masks = np.asarray(masks)
    if masks.shape != crops.shape[:3]:
        raise ValueError(f"masks must have shape {crops.shape[:3]}, got {masks.shape}")
    boxes = np.asarray(boxes, dtype=np.float64)
    if boxes.shape != (len(crops), 4) or not np.isfinite(boxes).all():
        raise ValueError(f"boxes must be finite with shape ({len(crops)}, 4)")
    if not ((boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])).all():
        raise ValueError("boxes must be (u_min, v_min, u_max, v_max) with min < max")
    return masks.astype(bool), boxes


class KeypointDetector(CompiledModel):
    """A trained key point network: crop + mask + prompt box in, k1..k5 out.

    Parameters
    ----------
    network : torch.nn.Module
        One of :data:`tabgrasp.models.pulltab_nets.KEYPOINT_ARCHITECTURES`.
    architecture : str
    header : dict, optional
        The weights file header it was loaded from.
    optimize : bool
        Compile the network for inference on the first call
        (:class:`~tabgrasp.models.inference.CompiledForward`); leave it False for a network
        that is still being trained.
    flip_average : bool
        Average the answers for the crop and its mirror image (twice the work).
    runtime : str
        With ``optimize``: one of :data:`tabgrasp.models.inference.RUNTIMES` (default
        ``"auto"``: ONNX Runtime where installed, else TorchScript).

    Notes
    -----
    Inference runs on the CPU with torch's current thread count.
    """

    input_size = ROI_SIZE

    def __init__(
        self,
        network: nn.Module,
        architecture: str,
        header: dict | None = None,
        optimize: bool = False,
        flip_average: bool = False,
        runtime: str = "auto",
    ) -> None:
        if architecture not in KEYPOINT_ARCHITECTURES:
            raise ValueError(f"unknown key point architecture {architecture!r}")
        self.network = network.eval()
        self.architecture = architecture
        self.header = header or {}
        self.flip_average = bool(flip_average)
        self._compile_network(optimize, runtime)

    @classmethod
    def load(
        cls, path: str | Path | None = None, flip_average: bool = True, runtime: str = "auto"
    ) -> KeypointDetector:
        """Load a weights file written by :meth:`save` (None: the shipped weights), optimised.

        Parameters
        ----------
        path : path, optional
        flip_average : bool
            On by default: on the 30-scene benchmark it lowered the median 3D error of k5
            from 0.65 to 0.60 mm for 5 ms more per tab.
        runtime : str
            The inference runtime (:data:`tabgrasp.models.inference.RUNTIMES`).

        Raises
        ------
        FileNotFoundError
            No such file.
        ValueError
            Not a key point weights file, truncated or corrupted, or tensors that do not fit
            the architecture its header names.
        """
        path = SHIPPED_KEYPOINT_WEIGHTS if path is None else Path(path)
        state_dict, header = load_weights(
            path, task=KEYPOINT_TASK, architectures=tuple(KEYPOINT_ARCHITECTURES)
        )
        network = build_keypoint_network(header["architecture"])
        load_state_strict(network, state_dict, path, header["architecture"])
        return cls(network, header["architecture"], header, True, flip_average, runtime)

    def save(self, path: str | Path, metadata: dict | None = None) -> dict:
        """Write the network to a weights file (:mod:`tabgrasp.models.weights`)."""
        return save_weights(
            path,
            self.network.state_dict(),
            task=KEYPOINT_TASK,
            architecture=self.architecture,
            input_spec=INPUT_SPEC,
            metadata=metadata,
        )

    def _flip_averaged(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean of the network on the ROIs and on their mirror images (about the box centre).

        The mirror of a tab is a tab with k1 <-> k2 and k3 <-> k4 (the training data were
        flipped the same way); averaging the two answers halves part of the network's own
        noise.
        """
        size = x.shape[-1]
        batch = len(x)
        positions, spread = self.network.decode(self._forward(torch.cat([x, x.flip(-1)])), size)
        mirrored = positions[batch:, _MIRROR_ORDER].clone()
        mirrored[..., 0] = (size - 1) - mirrored[..., 0]
        return 0.5 * (positions[:batch] + mirrored), 0.5 * (
            spread[:batch] + spread[batch:, _MIRROR_ORDER]
        )

    def predict(
        self, crops: np.ndarray, masks: np.ndarray, boxes: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Key points of the tabs in a batch of crops (mirror-averaged if ``flip_average``).

        Parameters
        ----------
        crops : (B, S, S, 3) uint8 array
        masks : (B, S, S) bool array
            The tab's segmentation in each crop.
        boxes : (B, 4) array
            Prompt boxes ``(u_min, v_min, u_max, v_max)``, crop pixels.

        Returns
        -------
        keypoints : (B, 5, 2) float64 array
            k1..k5, crop pixels (u, v).
        spread : (B, 5) float64 array
            Heatmap spread per point in crop pixels (0 for a regression network).
        """
        return self.predict_mirrored(crops, masks, boxes, self.flip_average)

    def predict_mirrored(
        self, crops: np.ndarray, masks: np.ndarray, boxes: np.ndarray, mirrored: bool
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`predict` with the mirror averaging set by ``mirrored`` for this call only."""
        crops = check_crops(crops)
        masks, boxes = _check_masks_and_boxes(masks, boxes, crops)
        images = torch.from_numpy(crops).permute(0, 3, 1, 2).float() / 255.0
        with torch.inference_mode():
            x, origin, scale = keypoint_inputs(
                images, torch.from_numpy(masks), torch.from_numpy(boxes)
            )
            if mirrored:
                positions, spread = self._flip_averaged(x)
            else:
                positions, spread = self.network.decode(self._forward(x), x.shape[-1])
            keypoints = roi_to_crop(positions, origin, scale)
            spread = spread / scale[:, None]
        return keypoints.double().numpy(), spread.double().numpy()


class KeypointEnsemble:
    """Several trained key point detectors as one: the mean of all their network evaluations.

    Two networks trained alike on masks of different segmenters err partly independently;
    averaging them cancels part of that, as the mirror averaging of one does for its own
    noise. A member may be mirror-averaged or not (``mirrored``); its answer then counts as
    its two evaluations in the mean. The shipped pair: both networks and their mirror images,
    four evaluations (docs/decisions/0008). Same interface as :class:`KeypointDetector`, so
    :func:`tabgrasp.perception.detect_pulltab` takes either.

    Parameters
    ----------
    members : sequence of KeypointDetector
        At least one.
    mirrored : sequence of bool, optional
        Per member, whether to average it with the mirror image; default: every member (as
        the shipped pair).

    Attributes
    ----------
    flip_average : bool
        False: no member mirror-averaged (for measuring it); True: as ``mirrored`` says.
    """

    def __init__(self, members, mirrored=None) -> None:
        members = list(members)
        if not members or not all(isinstance(m, KeypointDetector) for m in members):
            raise ValueError("KeypointEnsemble needs one or more KeypointDetector members")
        if mirrored is None:
            mirrored = [True] * len(members)
        if isinstance(mirrored, (bool, str)) or not hasattr(mirrored, "__len__"):
            raise ValueError("mirrored must be a sequence of bools, one per member")
        if len(mirrored) != len(members) or not all(isinstance(m, bool) for m in mirrored):
            raise ValueError(f"mirrored needs one bool per member ({len(members)})")
        self.members = members
        self.mirrored = tuple(mirrored)
        self.flip_average = True

    @classmethod
    def load(
        cls, paths=None, mirrored=None, flip_average: bool = True, runtime: str = "auto"
    ) -> KeypointEnsemble:
        """Members from weights files (:meth:`KeypointDetector.load`), optimised.

        Parameters
        ----------
        paths : sequence of paths, optional
            Default: the shipped pair (:data:`SHIPPED_KEYPOINT_ENSEMBLE`).
        mirrored : sequence of bool, optional
            Default: every member mirror-averaged (as shipped).
        flip_average : bool
        runtime : str
            The members' inference runtime (:data:`tabgrasp.models.inference.RUNTIMES`).

        Raises
        ------
        FileNotFoundError, ValueError
            As :meth:`KeypointDetector.load`, for the first file that fails; also for an
            empty list.
        """
        paths = list(SHIPPED_KEYPOINT_ENSEMBLE if paths is None else paths)
        if not paths:
            raise ValueError("KeypointEnsemble.load needs at least one weights file")
        members = (KeypointDetector.load(path, runtime=runtime) for path in paths)
        ensemble = cls(members, mirrored)
        ensemble.flip_average = bool(flip_average)
        return ensemble

    def predict(
        self, crops: np.ndarray, masks: np.ndarray, boxes: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The mean over the members' evaluations; see :meth:`KeypointDetector.predict`."""
        keypoints, spread, weights = 0.0, 0.0, 0
        for member, mirrored in zip(self.members, self.mirrored):
            flip = mirrored and self.flip_average  # the members' own setting is left alone
            member_keypoints, member_spread = member.predict_mirrored(crops, masks, boxes, flip)
            weight = 2 if flip else 1
            keypoints = keypoints + weight * member_keypoints
            spread = spread + weight * member_spread
            weights += weight
        return keypoints / weights, spread / weights

    def compile_for_inference(self) -> list[str]:
        """Each member's :meth:`KeypointDetector.compile_for_inference`: their runtimes."""
        return [member.compile_for_inference() for member in self.members]

    def predict_quick(
        self, crops: np.ndarray, masks: np.ndarray, boxes: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The first member alone, without mirror averaging (one network evaluation): for
        the first pass of detection, whose key points only place the refined prompt."""
        return self.members[0].predict_mirrored(crops, masks, boxes, False)
