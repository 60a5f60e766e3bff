"""Triangulation of detected key points: the robust merge of views, weighted by the key point
network's spread in each view."""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from ...camera import Camera
from ...triangulation import triangulate_robust
from .config import DetectionConfig, PullTab, keypoint_confidence


def triangulated(cameras, known: dict, config: DetectionConfig) -> PullTab:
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
    tab = triangulated([c for i in used for c in cameras[i]], known, config)
    merged = time.perf_counter() - started
    tab.seconds = {"total": sum(t.seconds.get("total", 0.0) for t in looks) + merged}
    return tab, used
