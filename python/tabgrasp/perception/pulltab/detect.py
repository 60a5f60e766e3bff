"""One look's detection: crops, prompts, segmentation and key points in each view, then the
triangulation (see the package docstring for the steps)."""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from ...camera import Camera
from ...switch import crop_origin
from ..prompts import first_prompt, refined_prompt
from .config import DetectionConfig, PullTab
from .models import load_pulltab_models
from .triangulate import triangulated


def _check_inputs(images, cameras, hinge) -> tuple[np.ndarray, list[Camera], np.ndarray]:
    cameras = list(cameras)
    if len(cameras) < 2 or not all(isinstance(c, Camera) for c in cameras):
        raise ValueError("cameras must be two or more tabgrasp.Camera objects")
    images = np.asarray(images)
    if images.ndim != 4 or images.shape[-1] != 3 or images.dtype != np.uint8:
        raise ValueError(f"images must be (V, H, W, 3) uint8, got {images.dtype} {images.shape}")
    if len(images) != len(cameras):
        raise ValueError(f"{len(images)} images for {len(cameras)} cameras")
    for camera in cameras:
        if (camera.height, camera.width) != images.shape[1:3]:
            raise ValueError("every camera's image size must match the images")
    hinge = np.asarray(hinge, dtype=float)
    if hinge.shape != (3,) or not np.isfinite(hinge).all():
        raise ValueError("hinge must be a finite (3,) world point")
    return images, cameras, hinge


def _segment(segmenter, crops: np.ndarray, prompts: list) -> np.ndarray:
    boxes = [p.box for p in prompts]
    points = [p.points for p in prompts]
    labels = [p.labels for p in prompts]
    if hasattr(segmenter, "segment_batch"):  # ours: both views in one forward pass
        return np.asarray(segmenter.segment_batch(crops, boxes, points, labels), dtype=bool)
    return np.array([segmenter.segment(c, *p) for c, p in zip(crops, zip(boxes, points, labels))])


def _not_found(views: int, reason: str, **known) -> PullTab:
    nan = np.full((views, 5, 2), np.nan)
    return PullTab(
        found=False,
        keypoints=np.full((5, 3), np.nan),
        confidence=np.zeros(5),
        ok=np.zeros(5, dtype=bool),
        reprojection_error=np.full((5, views), np.nan),
        inliers=np.zeros((5, views), dtype=bool),
        keypoints_2d=known.pop("keypoints_2d", nan),
        first_keypoints_2d=known.pop("first_keypoints_2d", nan),
        failure=reason,
        **known,
    )


def _full_mask(crop_mask: np.ndarray, origin: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    full = np.zeros(shape, dtype=bool)
    size = crop_mask.shape[0]
    full[origin[1] : origin[1] + size, origin[0] : origin[0] + size] = crop_mask
    return full


def _crops_and_prompts(images, cameras, hinge, config):
    """Per view the first prompt (crop pixels), the crop and its origin; or a failure text."""
    crops, prompts, origins = [], [], []
    height, width = images.shape[1:3]
    for index, (image, camera) in enumerate(zip(images, cameras)):
        try:
            prompt = first_prompt(camera, hinge)
        except ValueError:
            return None, f"view {index}: the expected tab region is behind the camera"
        origin = None
        if config.crop_size <= min(width, height):
            origin = crop_origin(prompt.box, config.crop_size, width, height)
        if origin is None:
            return None, f"view {index}: the expected tab region leaves the image or the crop"
        u0, v0 = int(origin[0]), int(origin[1])
        crops.append(image[v0 : v0 + config.crop_size, u0 : u0 + config.crop_size])
        shifted = type(prompt)(
            prompt.box - np.tile(origin, 2), prompt.points - origin, prompt.labels
        )
        prompts.append(shifted)
        origins.append(origin)
    return (np.stack(crops), prompts, np.array(origins)), None


def detect_pulltab(
    images: Sequence[np.ndarray] | np.ndarray,
    cameras: Sequence[Camera],
    hinge: np.ndarray,
    segmenter=None,
    keypoint_model=None,
    config: DetectionConfig | None = None,
) -> PullTab:
    """Detect and triangulate one pull tab from calibrated views (module docstring).

    Parameters
    ----------
    images : (V, H, W, 3) uint8 array or sequence of V images
        V >= 2 views (the stereo pair) taken in front of the port.
    cameras : sequence of V Camera
    hinge : (3,) array
        The port's hinge in the world: centre of the module's top front edge (switch
        model + calibration).
    segmenter : object, optional
        ``segment(image, box, points, labels) -> mask`` (and optionally ``segment_batch``);
        default: the shipped :class:`tabgrasp.models.PullTabSegmenter`.
    keypoint_model : object, optional
        ``predict(crops, masks, boxes) -> (keypoints, spread)``; default: the shipped
        :class:`tabgrasp.models.keypoints.KeypointEnsemble`.
    config : DetectionConfig, optional

    The defaults come from :func:`load_pulltab_models`; in a process that renders with
    MuJoCo, call that first (see there). The networks see batches of two ROIs, which do
    not split well over threads: one torch thread (``torch.set_num_threads(1)``) was the
    fastest here (on TorchScript, 38 ms per tab against 90 ms with two on a shared 2-core
    machine). The networks run on ONNX Runtime where installed (28 ms per tab on one
    thread; :mod:`tabgrasp.models.inference`), whose sessions take torch's thread count at
    the first detection: set it before.

    Returns
    -------
    PullTab
        ``found`` False (with ``failure``) when a view has no usable crop or no tab.
    """
    config = DetectionConfig() if config is None else config
    images, cameras, hinge = _check_inputs(images, cameras, hinge)
    if segmenter is None or keypoint_model is None:
        shipped_segmenter, shipped_keypoints = load_pulltab_models()
        segmenter = shipped_segmenter if segmenter is None else segmenter
        keypoint_model = shipped_keypoints if keypoint_model is None else keypoint_model
    started = time.perf_counter()
    prepared, failure = _crops_and_prompts(images, cameras, hinge, config)
    if prepared is None:
        return _not_found(len(cameras), failure)
    crops, first, origins = prepared
    boxes = np.array([p.box for p in first])
    masks = _segment(segmenter, crops, first)
    quick = config.refine and config.quick_first_pass and hasattr(keypoint_model, "predict_quick")
    predict_first = keypoint_model.predict_quick if quick else keypoint_model.predict
    keypoints, spread = predict_first(crops, masks, boxes)
    first_masks, first_keypoints, prompts = masks, keypoints, first
    if config.refine:
        prompts = [refined_prompt(p.box, k) for p, k in zip(first, first_keypoints)]
        masks = _segment(segmenter, crops, prompts)
        keypoints, spread = keypoint_model.predict(crops, masks, boxes)
    networks_done = time.perf_counter()
    shape = images.shape[1:3]
    known = {
        "keypoints_2d": keypoints + origins[:, None],
        "first_keypoints_2d": first_keypoints + origins[:, None],
        "masks": [_full_mask(m, o, shape) for m, o in zip(masks, origins)],
        "first_masks": [_full_mask(m, o, shape) for m, o in zip(first_masks, origins)],
        "prompts": [
            {"first": _prompt_dict(f, o), "refined": _prompt_dict(r, o)}
            for f, r, o in zip(first, prompts, origins)
        ],
        "crop_origins": origins,
        "spread": spread,
    }
    if (masks.sum(axis=(1, 2)) < config.min_mask_pixels).any():
        known["seconds"] = {"total": time.perf_counter() - started}
        return _not_found(len(cameras), "a view shows no tab pixels", **known)
    tab = triangulated(cameras, known, config)
    finished = time.perf_counter()
    tab.seconds = {
        "networks": networks_done - started,
        "triangulation": finished - networks_done,
        "total": finished - started,
    }
    return tab


def _prompt_dict(prompt, origin: np.ndarray) -> dict:
    """A crop-pixel prompt in image pixels."""
    return {
        "box": prompt.box + np.tile(origin, 2),
        "points": prompt.points + origin,
        "labels": prompt.labels.copy(),
    }
