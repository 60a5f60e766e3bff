"""Adapter to Meta's Segment Anything (``pip install segment-anything``, optional extra ``sam``).

SAM weights cannot be shipped or downloaded here: the user passes the checkpoint file
(``sam_vit_b_01ec64.pth`` and friends from the SAM repository). The adapter answers the
prompt interface of our own segmenters, ``segment(image, box, points, labels) -> mask``, and
the cable segmenter's ``predict(rgb) -> mask`` (the whole image as the box prompt).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from .prompt_checks import check_box

__all__ = ["SamSegmenter"]


def _segment_anything():
    try:
        import segment_anything
    except ImportError as error:  # pragma: no cover - exercised only without the extra
        raise ImportError(
            "the SAM adapter needs segment-anything: pip install 'tabgrasp[sam]'"
        ) from error
    return segment_anything


class SamSegmenter:
    """Promptable segmentation with a SAM model.

    Parameters
    ----------
    model : segment_anything.modeling.Sam
        A built model with its weights (see :meth:`from_checkpoint`).
    """

    def __init__(self, model) -> None:
        sam = _segment_anything()
        self.model = model.eval()
        self.predictor = sam.SamPredictor(self.model)
        self._image_key: tuple | None = None

    @classmethod
    def from_checkpoint(
        cls,
        checkpoint: str | Path,
        model_type: str = "vit_b",
        builder: Callable[[], object] | None = None,
    ) -> SamSegmenter:
        """Load a user-supplied checkpoint.

        Parameters
        ----------
        checkpoint : path
            A SAM ``state_dict`` file.
        model_type : str
            ``vit_b``, ``vit_l`` or ``vit_h`` (segment_anything's registry).
        builder : callable, optional
            Builds an untrained model of another architecture to load the weights into.
        """
        import torch

        sam = _segment_anything()
        path = Path(checkpoint)
        if not path.is_file():
            raise ValueError(f"SAM checkpoint not found: {path}")
        if builder is None:
            if model_type not in sam.sam_model_registry:
                known = sorted(sam.sam_model_registry)
                raise ValueError(f"unknown SAM model_type {model_type!r}; known: {known}")
            builder = sam.sam_model_registry[model_type]
        model = builder()
        try:
            state = torch.load(path, map_location="cpu", weights_only=True)
            model.load_state_dict(state)
        except Exception as error:  # torch raises several types for bad files
            raise ValueError(f"{path} is not a {model_type} SAM checkpoint: {error}") from error
        return cls(model)

    def segment(
        self,
        image: ArrayLike,
        box: ArrayLike | None = None,
        points: ArrayLike | None = None,
        labels: ArrayLike | None = None,
    ) -> np.ndarray:
        """Mask of the object the prompt names.

        Parameters
        ----------
        image : (H, W, 3) uint8 array
        box : (4,) array, optional
            ``(u_min, v_min, u_max, v_max)`` in pixels.
        points : (N, 2) array, optional
            Prompt points (u, v) in pixels.
        labels : (N,) array, optional
            1 = foreground, 0 = background, one per point.

        Returns
        -------
        (H, W) bool array
            The candidate mask SAM scores best.
        """
        image = _check_image(image)
        height, width = image.shape[:2]
        box = None if box is None else check_box(box, width, height)
        points, labels = _check_points(points, labels)
        if box is None and points is None:
            raise ValueError("segment needs a box or points as the prompt")
        self._set_image(image)
        masks, scores, _ = self.predictor.predict(
            point_coords=points, point_labels=labels, box=box, multimask_output=True
        )
        return masks[int(np.argmax(scores))].astype(bool)

    def predict(self, rgb: ArrayLike) -> np.ndarray:
        """The cable segmenter interface: everything SAM finds in the whole-image box."""
        image = _check_image(rgb)
        height, width = image.shape[:2]
        return self.segment(image, box=np.array([0.0, 0.0, width - 1.0, height - 1.0]))

    def _set_image(self, image: np.ndarray) -> None:
        # The image embedding is the expensive part: reuse it for prompts on the same image.
        key = (image.shape, hash(image.tobytes()))
        if key != self._image_key:
            self.predictor.set_image(image)
            self._image_key = key


def _check_image(image: ArrayLike) -> np.ndarray:
    array = np.asarray(image)
    if array.ndim != 3 or array.shape[2] != 3 or array.dtype != np.uint8:
        raise ValueError(f"image must be (H, W, 3) uint8, got {array.dtype} {array.shape}")
    return np.ascontiguousarray(array)


def _check_points(points, labels) -> tuple[np.ndarray | None, np.ndarray | None]:
    if points is None and labels is None:
        return None, None
    if points is None or labels is None:
        raise ValueError("points and labels go together")
    points = np.asarray(points, dtype=float)
    labels = np.asarray(labels)
    if points.ndim != 2 or points.shape[1] != 2 or len(points) == 0:
        raise ValueError(f"points must have shape (N, 2) with N >= 1, got {points.shape}")
    if not np.isfinite(points).all():
        raise ValueError("points must be finite")
    if labels.shape != (len(points),) or not np.isin(labels, (0, 1)).all():
        raise ValueError("labels must be one 0 (background) or 1 (foreground) per point")
    return points, labels.astype(int)
