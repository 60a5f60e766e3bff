"""Pull tab detection from a stereo pair: segment, key points, refine, triangulate (paper III-A-1).

For each view (no simulator here: what a real robot knows is the port's hinge, from the
switch model and calibration):

1. the first prompt (:func:`tabgrasp.data.prompts.first_prompt`): the projected expected tab
   region as the box and one background point;
2. the crop: the ``crop_size`` square centred on the box, shifted into the image
   (:func:`tabgrasp.data.pulltabs.crop_origin`, the rule the training data were cut by, so
   the networks see what they were trained on);
3. segment (any ``segment(image, box, points, labels) -> mask`` segmenter: ours or SAM), then
   the key points k1..k5 on the segmented crop (the model's quick answer where it has one:
   they only place the next prompt);
4. the refined prompt (:func:`tabgrasp.data.prompts.refined_prompt`: background at the
   centre of k1..k4, foreground at the midpoints of k3-k5 and k4-k5, the box kept), segment
   again, key points again (the model's full answer: the shipped pair of networks, each
   averaged with its mirror image).

The refined key points of all views are triangulated (:func:`tabgrasp.triangulate_robust`):
from a stereo pair, a point whose reprojection error exceeds ``max_reprojection_px`` in a
view is rejected (``ok`` False, confidence 0): the two views disagree about where it is.
(Views of several rig poses: detect each pose's pair, then :func:`merge_detections`.)
With more views (another rig pose) each point is triangulated from the views that agree
within ``max_reprojection_px``, so one view's miss does not pull it; it is rejected only
when no two views agree. Each accepted point is then refined over its inlier views with
each view weighted by the key point network's spread there
(``DetectionConfig.spread_weighted``), as long as every inlier view stays within
``max_reprojection_px`` of it.
"""

from __future__ import annotations

import functools
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..camera import Camera
from ..data.prompts import first_prompt, refined_prompt
from ..switch import crop_origin
from ..triangulation import triangulate_robust

__all__ = [
    "DetectionConfig",
    "GOAL_KEYPOINTS",
    "PullTab",
    "detect_pulltab",
    "keypoint_confidence",
    "load_pulltab_models",
    "load_trained_models",
    "merge_detections",
]

#: k1, k2, k5: the key points the planner's goals come from (``p_f`` and ``p_p``).
GOAL_KEYPOINTS = [0, 1, 4]
_SPREAD_SCALE_PX = 3.0
_REPROJECTION_SCALE_PX = 1.0


@dataclass(frozen=True)
class DetectionConfig:
    """Settings of :func:`detect_pulltab`.

    Attributes
    ----------
    crop_size : int
        Side of the crop around the expected tab region (the training data's, 160).
    min_mask_pixels : int
        Fewer segmented pixels in a view than this: no tab found.
    max_reprojection_px : float
        Pixels: a view agrees with a triangulated key point within this; a point no two
        views agree on is rejected.
    refine : bool
        Run the refinement pass (False stops after the first prompt; for measuring it).
    quick_first_pass : bool
        With ``refine``: the first key points from the key point model's ``predict_quick``
        where it has one (:class:`~tabgrasp.models.keypoints.KeypointEnsemble`: its first
        network once; these key points only place the refined prompt), the refined ones
        from its ``predict``. With both networks mirror-averaged on the refined pass, the
        benchmark's 270 tabs (seed 0) came out the same with a quick first pass as with the
        full ensemble on both passes (k5 median 0.36 mm, paired Wilcoxon p 0.44). A model
        without ``predict_quick`` (one :class:`~tabgrasp.models.KeypointDetector`) runs its
        ``predict`` on both passes.
    min_pair_angle_deg : float
        Degrees: two views whose rays meet at a key point at less than this do not propose
        it in the robust merge (:func:`tabgrasp.triangulate_robust`). The stereo pair's rays
        meet at about 30 degrees; those of one camera from two looks 2 cm apart at about 6,
        and such a pair took a second look's tip 51 mm off (a 10 px miss in one view).
    spread_weighted : bool
        After the robust merge, move each accepted point to the minimum of its inlier views'
        reprojection errors weighted by ``1 / spread`` (the key point network's heatmap
        spread in that view, at least 0.5 px): a view whose heatmap is flat counts less. A
        point whose refinement would leave one of its inlier views more than
        ``max_reprojection_px`` off keeps the robust value. On by default since 2026-12-18:
        over the 1,350 tabs of the pull tab benchmark's seeds 3-7 every key point is better
        or the same (all points p 7e-16, k3 / k4 p 2e-13 / 7e-10), and the loop's final k5
        is better in 566 of 1,000 scenes, worse in 431 (benchmarks/RESULTS.md). False: the
        robust merge's own least squares, as before.
    """

    crop_size: int = 160
    min_mask_pixels: int = 20
    max_reprojection_px: float = 3.0
    refine: bool = True
    quick_first_pass: bool = True
    min_pair_angle_deg: float = 10.0
    spread_weighted: bool = True

    def __post_init__(self) -> None:
        if not 32 <= int(self.crop_size) <= 1024:
            raise ValueError("DetectionConfig.crop_size must be in [32, 1024]")
        if int(self.min_mask_pixels) < 1:
            raise ValueError("DetectionConfig.min_mask_pixels must be >= 1")
        if not (np.isfinite(self.max_reprojection_px) and self.max_reprojection_px > 0):
            raise ValueError("DetectionConfig.max_reprojection_px must be positive")
        if not (np.isfinite(self.min_pair_angle_deg) and 0 <= self.min_pair_angle_deg < 90):
            raise ValueError("DetectionConfig.min_pair_angle_deg must be in [0, 90) degrees")


@dataclass
class PullTab:
    """One detected pull tab.

    Attributes
    ----------
    found : bool
        False when a view had no usable crop or no tab pixels (``failure`` says which).
    keypoints : (5, 3) array
        k1..k5 in the world (m); NaN when not found.
    confidence : (5,) array
        In [0, 1]: 0 for rejected points; decreases with the reprojection error and the
        key point network's spread.
    ok : (5,) bool array
        Triangulated from at least two views that agree within ``max_reprojection_px``.
    inliers : (5, V) bool array
        The views each point was triangulated from (all of them unless some disagree:
        :func:`tabgrasp.triangulate_robust`).
    reprojection_error : (5, V) array
        Pixels, per point and view, at the returned key points (after the spread weighting,
        which keeps every inlier within ``max_reprojection_px``).
    keypoints_2d : (V, 5, 2) array
        The refined key points, image pixels.
    first_keypoints_2d : (V, 5, 2) array
        The key points of the first prompt, image pixels.
    masks, first_masks : list of V (H, W) bool arrays
        The tab masks of the refined and the first prompt.
    prompts : list of V dict
        ``first`` and ``refined`` prompts (``box``, ``points``, ``labels``), image pixels.
    crop_origins : (V, 2) int array
        ``(u0, v0)`` of each view's crop.
    spread : (V, 5) array
        Key point network spread of the refined pass, image pixels.
    failure : str or None
    seconds : dict
        Wall time of the stages.
    """

    found: bool
    keypoints: np.ndarray
    confidence: np.ndarray
    ok: np.ndarray
    reprojection_error: np.ndarray
    keypoints_2d: np.ndarray
    first_keypoints_2d: np.ndarray
    masks: list = field(default_factory=list)
    first_masks: list = field(default_factory=list)
    prompts: list = field(default_factory=list)
    crop_origins: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=int))
    spread: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))
    inliers: np.ndarray = field(default_factory=lambda: np.zeros((5, 0), dtype=bool))
    failure: str | None = None
    seconds: dict = field(default_factory=dict)

    def proxy_mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """A flat stand-in for display: the outline k1-k3-k5-k4-k2 as three triangles.

        Returns
        -------
        vertices : (5, 3) array
            The key points (NaN if not found).
        faces : (3, 3) int array
            Vertex indices: (k1, k3, k2), (k3, k4, k2), (k3, k5, k4).
        """
        faces = np.array([[0, 2, 1], [2, 3, 1], [2, 4, 3]], dtype=np.int64)
        return self.keypoints.copy(), faces


def _mesa_llvm_without_triton() -> bool:
    """True if Mesa's LLVM (an offscreen render) is mapped and Triton is not loaded yet."""
    if "triton" in sys.modules or not sys.platform.startswith("linux"):
        return False
    try:
        return "libLLVM" in Path("/proc/self/maps").read_text()
    except OSError:
        return False


def load_pulltab_models(segmenter_weights=None, keypoint_weights=None) -> tuple:
    """The shipped segmenter and key point model, or those of the given weights files.

    Call it before the first MuJoCo render of a process: torchvision imports Triton, whose
    bundled LLVM crashes the process (a segmentation fault in its static initialisers) when
    Mesa's LLVM, which an llvmpipe EGL render loads, is already there. Loaded first, both
    live side by side. The shipped models are loaded once per process; given files are read
    at each call.

    Parameters
    ----------
    segmenter_weights : path, optional
        A segmenter trained by ``tabgrasp train pulltab-seg`` (None: the shipped one).
    keypoint_weights : path or sequence of paths, optional
        Key point networks trained by ``tabgrasp train keypoints`` (None or empty: the
        shipped pair); several: their :class:`~tabgrasp.models.keypoints.KeypointEnsemble`,
        each mirror-averaged, as the shipped pair.

    Returns
    -------
    segmenter : tabgrasp.models.PullTabSegmenter
    keypoint_model : tabgrasp.models.keypoints.KeypointEnsemble or KeypointDetector
        By default the shipped pair of key point networks, averaged.

    Raises
    ------
    RuntimeError
        Mesa's LLVM is loaded and Triton is not (loading now would crash).
    ValueError
        A given file does not exist or is not a valid weights file of its model.
    """
    segmenter, keypoint_model = load_trained_models(segmenter_weights, keypoint_weights)
    if segmenter is None or keypoint_model is None:
        shipped_segmenter, shipped_keypoints = _shipped_models()
        segmenter = shipped_segmenter if segmenter is None else segmenter
        keypoint_model = shipped_keypoints if keypoint_model is None else keypoint_model
    return segmenter, keypoint_model


def load_trained_models(segmenter_weights=None, keypoint_weights=None) -> tuple:
    """The segmenter and key point model of trained weights files, each None where no file
    is given (see :func:`load_pulltab_models`, which puts the shipped ones there).

    Raises
    ------
    RuntimeError
        Mesa's LLVM is loaded and Triton is not (loading now would crash).
    ValueError
        A given file does not exist (or is not a valid weights file of its model).
    """
    if isinstance(keypoint_weights, (str, Path)):
        keypoint_weights = [keypoint_weights]
    keypoint_weights = list(keypoint_weights or [])
    for given in [segmenter_weights, *keypoint_weights]:
        if given is not None and not Path(given).is_file():
            raise ValueError(f"weights file {given} does not exist")
    if segmenter_weights is None and not keypoint_weights:
        return None, None  # nothing to read: the shipped models' cache has its own check
    _refuse_after_a_render()
    from ..models.keypoints import KeypointDetector, KeypointEnsemble
    from ..models.pulltab_seg import PullTabSegmenter

    segmenter = None if segmenter_weights is None else PullTabSegmenter.load(segmenter_weights)
    keypoints = None
    if len(keypoint_weights) == 1:
        keypoints = KeypointDetector.load(keypoint_weights[0])
    elif keypoint_weights:  # the ensemble's default mirroring: the shipped pair's
        keypoints = KeypointEnsemble.load(keypoint_weights)
    return segmenter, keypoints


@functools.lru_cache(maxsize=1)
def _shipped_models() -> tuple:
    _refuse_after_a_render()
    from ..models.keypoints import KeypointEnsemble
    from ..models.pulltab_seg import PullTabSegmenter

    return PullTabSegmenter.load(), KeypointEnsemble.load()


def _refuse_after_a_render() -> None:
    if _mesa_llvm_without_triton():
        raise RuntimeError(
            "load the pull tab models (tabgrasp.perception.load_pulltab_models(), or import "
            "tabgrasp.models) before the first MuJoCo render: importing torchvision after Mesa's "
            "LLVM is loaded crashes the process"
        )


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


def keypoint_confidence(errors, spread, inliers, ok) -> np.ndarray:
    """The per-point confidence of :class:`PullTab`: a heuristic in [0, 1].

    Views that disagree (reprojection error, 1 px scale) or a flat heatmap (spread, 3 px
    scale) lower it; a view the robust merge left out costs through the share of views used.

    Parameters
    ----------
    errors : (5, V) array
        Reprojection error, pixels.
    spread : (V, 5) array
        Key point network spread, pixels.
    inliers : (5, V) bool array
        Views each point was triangulated from.
    ok : (5,) bool array
        Accepted points (the others get 0).

    Returns
    -------
    (5,) array
    """
    errors, spread = np.asarray(errors, dtype=float), np.asarray(spread, dtype=float)
    inliers, ok = np.asarray(inliers, dtype=bool), np.asarray(ok, dtype=bool)
    views = errors.shape[-1] if errors.ndim == 2 else -1
    if errors.shape != (5, views) or inliers.shape != (5, views) or spread.shape != (views, 5):
        raise ValueError(
            "keypoint_confidence needs errors and inliers (5, V), spread (V, 5); got "
            f"{errors.shape}, {inliers.shape}, {spread.shape}"
        )
    if ok.shape != (5,):
        raise ValueError(f"ok must be (5,), got {ok.shape}")
    worst = np.where(inliers, np.nan_to_num(errors, nan=np.inf), 0.0).max(axis=1)
    agreement = np.exp(-0.5 * (worst / _REPROJECTION_SCALE_PX) ** 2) * inliers.mean(axis=1)
    used_spread = np.where(inliers.T, spread, 0.0).sum(axis=0) / np.maximum(inliers.sum(1), 1)
    sharpness = np.exp(-0.5 * (used_spread / _SPREAD_SCALE_PX) ** 2)
    return np.where(ok, agreement * sharpness, 0.0)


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
    tab = _triangulated(cameras, known, config)
    finished = time.perf_counter()
    tab.seconds = {
        "networks": networks_done - started,
        "triangulation": finished - networks_done,
        "total": finished - started,
    }
    return tab


def _triangulated(cameras, known: dict, config: DetectionConfig) -> PullTab:
    """The found tab: ``known``'s refined key points of all views merged robustly."""
    result = triangulate_robust(
        cameras,
        known["keypoints_2d"],
        inlier_px=config.max_reprojection_px,
        min_pair_angle=np.radians(config.min_pair_angle_deg),
    )
    points, errors = np.asarray(result.points), np.asarray(result.reprojection_error)
    if config.spread_weighted:
        points, errors = _spread_weighted(
            cameras,
            known["keypoints_2d"],
            known["spread"],
            points,
            errors,
            np.asarray(result.inliers),
            np.asarray(result.ok),
            config.max_reprojection_px,
        )
    return PullTab(
        found=True,
        keypoints=points,
        confidence=keypoint_confidence(errors, known["spread"], result.inliers, result.ok),
        ok=result.ok,
        inliers=result.inliers,
        reprojection_error=errors,
        failure=None,
        **known,
    )


_MIN_SPREAD_PX = 0.5  # below this a heatmap's spread says nothing more about its accuracy
_WEIGHTED_STEPS = 4  # Gauss-Newton from the robust point: converged to < 1e-9 m in 2-3


def _projected(P: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixels (N, V, 2) of ``points`` (N, 3) through projection matrices ``P`` (V, 3, 4) and
    their homogeneous depths (N, V, 1), a depth of exactly 0 replaced by 1 so nothing divides
    by it, and whether each depth was positive (N, V): the caller rejects the others."""
    h = np.einsum("vij,nj->nvi", P, np.c_[points, np.ones(len(points))])
    depth = np.where(h[..., 2:] == 0.0, 1.0, h[..., 2:])
    return h[..., :2] / depth, depth, h[..., 2] > 0.0


def _spread_weighted(
    cameras: Sequence[Camera],
    pixels: np.ndarray,
    spread: np.ndarray,
    points: np.ndarray,
    errors: np.ndarray,
    inliers: np.ndarray,
    ok: np.ndarray,
    inlier_px: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The robust merge's points refined on their inlier views' spread-weighted errors.

    Gauss-Newton from each accepted point on ``sum_v (e_v / s_v)^2`` over its inlier views
    (``e_v``: reprojection error, ``s_v``: the spread, floored at 0.5 px), all points at once
    (a view outside a point's inliers weighs 0 for it). A point keeps its robust value when
    it is not accepted, has fewer than two inliers or a spread that is not finite, or when
    the refined one is not finite, lies behind an inlier camera or leaves an inlier view
    more than ``inlier_px`` off: the inliers the merge chose must stay inliers.

    Parameters
    ----------
    cameras : sequence of V Camera
    pixels : (V, 5, 2) array
        The key points seen in each view, image pixels.
    spread : (V, 5) array
        The key point network's spread per view and point, pixels.
    points : (5, 3) array
        The robust merge's points (m).
    errors : (5, V) array
        Their reprojection errors, pixels.
    inliers : (5, V) bool array
    ok : (5,) bool array
    inlier_px : float

    Returns
    -------
    points : (5, 3) array
    errors : (5, V) array
        The reprojection errors at the returned points.
    """
    P = np.stack([camera.projection_matrix for camera in cameras])  # (V, 3, 4)
    observed = np.asarray(pixels, dtype=float).transpose(1, 0, 2)  # (5, V, 2)
    inliers = np.asarray(inliers, dtype=bool)
    spread = np.asarray(spread, dtype=float).T  # (5, V)
    finite_spread = np.where(inliers, np.isfinite(spread), True).all(axis=1)
    refine = np.asarray(ok, dtype=bool) & (inliers.sum(axis=1) >= 2) & finite_spread
    if not refine.any():
        return points, errors
    safe_spread = np.where(np.isfinite(spread), np.maximum(spread, _MIN_SPREAD_PX), 1.0)
    weights = np.where(inliers & refine[:, None], safe_spread**-2, 0.0)  # of squared errors
    start = np.asarray(points, dtype=float)
    refined = np.where(refine[:, None], start, 0.0)  # the others: a harmless finite system
    for _ in range(_WEIGHTED_STEPS):
        uv, depth, _ = _projected(P, refined)
        # d(uv)/dx per point and view: (P_row - uv * P_row3) / h3, (5, V, 2, 3)
        jacobian = (P[None, :, :2, :3] - uv[..., None] * P[None, :, 2:3, :3]) / depth[..., None]
        jacobian = np.where(weights[..., None, None] > 0, jacobian, 0.0)
        residual = np.where(weights[..., None] > 0, uv - observed, 0.0)
        normal = np.einsum("nv,nvki,nvkj->nij", weights, jacobian, jacobian)
        gradient = np.einsum("nv,nvki,nvk->ni", weights, jacobian, residual)
        normal[~refine] = np.eye(3)
        gradient[~refine] = 0.0
        refined = refined - np.linalg.solve(normal, gradient[..., None])[..., 0]
    uv, _, positive = _projected(P, refined)
    new_errors = np.linalg.norm(uv - observed, axis=-1)
    in_front = np.where(inliers, positive, True).all(axis=1)
    agrees = np.where(inliers, new_errors <= inlier_px, True).all(axis=1)
    keep = refine & np.isfinite(refined).all(axis=1) & in_front & agrees
    points = np.where(keep[:, None], refined, start)
    errors = np.where(keep[:, None], new_errors, np.asarray(errors, dtype=float))
    return points, errors


def merge_detections(
    detections: Sequence[PullTab],
    cameras: Sequence[Sequence[Camera]],
    config: DetectionConfig | None = None,
) -> tuple[PullTab, list[int]]:
    """One tab seen in several looks (rig poses), each detected on its own: one detection.

    The found looks' refined key points are triangulated together (the robust merge of
    :func:`detect_pulltab`), so a second look costs only its own views' networks, and a look
    that found nothing does not spoil the others.

    Parameters
    ----------
    detections : sequence of L PullTab
        From :func:`detect_pulltab`, each on its own views.
    cameras : sequence of L sequences of Camera
        Each look's cameras, in its views' order.
    config : DetectionConfig, optional
        Its ``max_reprojection_px`` is the merge's inlier threshold.

    Returns
    -------
    PullTab
        Over the views of the found looks, in order (the first detection if none was found,
        the one found look unchanged if only one was).
    used : list of int
        The indices of the found looks merged (empty if none was found).
    """
    config = DetectionConfig() if config is None else config
    detections, cameras = list(detections), [list(c) for c in cameras]
    if not detections or len(detections) != len(cameras):
        raise ValueError("merge_detections needs one camera list per detection")
    for tab, look_cameras in zip(detections, cameras):
        if tab.found and len(tab.keypoints_2d) != len(look_cameras):
            raise ValueError("each detection needs as many cameras as it has views")
    used = [i for i, tab in enumerate(detections) if tab.found]
    if len(used) < 2:
        return detections[used[0] if used else 0], used
    looks = [detections[i] for i in used]
    known = {
        "keypoints_2d": np.concatenate([t.keypoints_2d for t in looks]),
        "first_keypoints_2d": np.concatenate([t.first_keypoints_2d for t in looks]),
        "masks": [m for t in looks for m in t.masks],
        "first_masks": [m for t in looks for m in t.first_masks],
        "prompts": [p for t in looks for p in t.prompts],
        "crop_origins": np.concatenate([t.crop_origins for t in looks]),
        "spread": np.concatenate([t.spread for t in looks]),
    }
    started = time.perf_counter()
    tab = _triangulated([c for i in used for c in cameras[i]], known, config)
    merged = time.perf_counter() - started
    tab.seconds = {"total": sum(t.seconds.get("total", 0.0) for t in looks) + merged}
    return tab, used


def _prompt_dict(prompt, origin: np.ndarray) -> dict:
    """A crop-pixel prompt in image pixels."""
    return {
        "box": prompt.box + np.tile(origin, 2),
        "points": prompt.points + origin,
        "labels": prompt.labels.copy(),
    }
