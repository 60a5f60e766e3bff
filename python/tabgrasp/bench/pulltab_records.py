"""One tab's row of the pull tab benchmark: its detection against the simulator's truth (2D
and 3D key point errors, mask IoU, the tab's groups: colour, bend, style, port)."""

from __future__ import annotations

import numpy as np

from ..sim.render import TAB_COLORS

__all__ = ["STRONG_BEND_DEG", "tab_record", "truth_crop_masks"]

STRONG_BEND_DEG = 20.0


def _is_black(rgb) -> bool:
    black = np.array(TAB_COLORS["black"])
    return bool(np.abs(np.asarray(rgb) - black).max() < 0.05)


def _mask_iou(predicted: np.ndarray, truth: np.ndarray) -> float:
    union = np.count_nonzero(predicted | truth)
    return float(np.count_nonzero(predicted & truth) / union) if union else 1.0


def _triangulated_error(cameras, pixels: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(5,) mm error of the points triangulated from (V, 5, 2) pixels."""
    from ..triangulation import triangulate

    if not np.isfinite(pixels).all():
        return np.full(5, np.nan)
    result = triangulate(cameras, pixels)
    return 1e3 * np.linalg.norm(np.asarray(result.points) - truth, axis=1)


def truth_crop_masks(views, tab: int, hinge, crop_size: int) -> np.ndarray | None:
    from ..perception.prompts import first_prompt
    from ..switch import crop_origin

    masks = []
    for view in views:
        camera = view.camera
        origin = crop_origin(
            first_prompt(camera, hinge).box, crop_size, camera.width, camera.height
        )
        if origin is None:
            return None
        u0, v0 = int(origin[0]), int(origin[1])
        masks.append(view.tab_ids[v0 : v0 + crop_size, u0 : u0 + crop_size] == tab)
    return np.array(masks)


def tab_record(scene, tab: int, views, detection, seconds: float) -> dict:
    """Every number the summary needs for one tab."""
    truth = scene.keypoints[tab]
    cameras = [view.camera for view in views]
    projected = np.stack([camera.project(truth) for camera in cameras])
    params = scene.tab_params[tab]
    record = {
        "tab_index": tab,
        "port": int(scene.occupied_ports[tab]),
        "style": params.style,
        "black": _is_black(params.rgb),
        "bend_deg": float(params.bend_deg),
        "strong_bend": abs(params.bend_deg) >= STRONG_BEND_DEG,
        "found": bool(detection.found),
        "failure": detection.failure,
        "seconds": seconds,
        "truth_mask_pixels": [int(np.count_nonzero(v.tab_ids == tab)) for v in views],
    }
    if not np.isfinite(detection.first_keypoints_2d).all():
        return record
    first_2d = np.linalg.norm(detection.first_keypoints_2d - projected, axis=-1)
    refined_2d = np.linalg.norm(detection.keypoints_2d - projected, axis=-1)
    record.update(
        error_2d_first_px=first_2d.round(4).tolist(),
        error_2d_refined_px=refined_2d.round(4).tolist(),
        iou_first=[_mask_iou(m, v.tab_ids == tab) for m, v in zip(detection.first_masks, views)],
        iou_refined=[_mask_iou(m, v.tab_ids == tab) for m, v in zip(detection.masks, views)],
        error_3d_first_mm=_triangulated_error(cameras, detection.first_keypoints_2d, truth)
        .round(5)
        .tolist(),
    )
    if detection.found:
        error_xyz = 1e3 * (detection.keypoints - truth)
        record.update(
            error_3d_mm=np.linalg.norm(error_xyz, axis=1).round(5).tolist(),
            error_3d_xyz_mm=error_xyz.round(5).tolist(),
            ok=detection.ok.tolist(),
            confidence=detection.confidence.round(4).tolist(),
            reprojection_error_px=np.asarray(detection.reprojection_error).round(4).tolist(),
        )
    return record
