"""The pull tab benchmark's summary: key point errors by key point, axis and group, and its
run records on disk (``tabs.json`` or ``tabs.json.gz``)."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np

from ..sim.pulltab import KEYPOINT_NAMES
from ..switch import is_edge_port

__all__ = ["TAB_ROWS_FILES", "read_tab_rows", "summarize_pulltabs"]


def _percentiles(values: np.ndarray) -> dict:
    values = values[np.isfinite(values)]
    if not values.size:
        return {"n": 0, "median": None, "p95": None, "mean": None}
    return {
        "n": int(values.size),
        "median": float(np.median(values)),
        "p95": float(np.percentile(values, 95)),
        "mean": float(values.mean()),
    }


def _per_keypoint(rows: list[dict], key: str, axis_views: bool) -> dict:
    values = [np.asarray(r[key], dtype=float) for r in rows if key in r]
    if not values:
        return {}
    # (N, 5), or per view (V, 5) each, V differing where only some tabs got a second look
    array = np.concatenate(values) if axis_views else np.stack(values)
    table = {name: _percentiles(array[:, k]) for k, name in enumerate(KEYPOINT_NAMES)}
    table["all"] = _percentiles(array.ravel())
    return table


def _ious(rows: list[dict], key: str) -> np.ndarray:
    """Every view's IoU under ``key`` ('iou_first' or 'iou_refined') of the tabs that have one."""
    return np.concatenate([r[key] for r in rows if key in r] or [[]])


def _group(rows: list[dict]) -> dict:
    """3D and 2D errors and the refined masks' IoU of a subset of tabs."""
    found = [r for r in rows if r["found"]]
    return {
        "tabs": len(rows),
        "found": len(found),
        "iou_refined": _percentiles(_ious(rows, "iou_refined")),
        "error_3d_mm": _per_keypoint(found, "error_3d_mm", False),
        "error_3d_first_mm": _per_keypoint(
            [r for r in rows if "error_3d_first_mm" in r], "error_3d_first_mm", False
        ),
        "error_2d_refined_px": _per_keypoint(found, "error_2d_refined_px", True),
    }


def _per_axis(found: list[dict]) -> dict:
    """Per key point and world axis (x across, y along the view, z up): median |error| and
    mean error (the bias), mm. Along y is what the stereo disparity measures."""
    if not found:
        return {}
    xyz = np.array([r["error_3d_xyz_mm"] for r in found], dtype=float)  # (N, 5, 3)
    return {
        name: {
            "median_abs": np.median(np.abs(xyz[:, k]), axis=0).round(4).tolist(),
            "mean": xyz[:, k].mean(axis=0).round(4).tolist(),
        }
        for k, name in enumerate(KEYPOINT_NAMES)
    }


def summarize_pulltabs(rows: list[dict]) -> dict:
    """The summary of per-tab records (see the module docstring); the rows of scenes whose
    worker crashed or timed out (they carry a ``reason``) are listed under ``failed_scenes``
    and counted nowhere else."""
    failed = [
        {key: r[key] for key in ("scene_index", "scene_seed", "reason")}
        for r in rows
        if "reason" in r
    ]
    rows = [r for r in rows if "reason" not in r]
    found = [r for r in rows if r["found"]]
    accepted = np.array([r["ok"] for r in found], dtype=bool).reshape(-1, 5)
    seconds = np.array([r["seconds"] for r in rows])
    errors_3d = np.array([r["error_3d_mm"] for r in found]).reshape(-1, 5)
    accepted_errors = np.where(accepted, errors_3d, np.nan)
    return {
        "tabs": len(rows),
        "found": len(found),
        "not_found": len(rows) - len(found),
        "failures": sorted({r["failure"] for r in rows if r["failure"]}),
        "rejected_keypoints": int((~accepted).sum()),
        "tabs_with_a_rejected_keypoint": int((~accepted).any(axis=1).sum()),
        "tabs_seen_from_more_poses": sum(r.get("poses", 1) > 1 for r in rows),
        "error_2d_first_px": _per_keypoint(rows, "error_2d_first_px", True),
        "error_2d_refined_px": _per_keypoint(rows, "error_2d_refined_px", True),
        "iou_first": _percentiles(_ious(rows, "iou_first")),
        "iou_refined": _percentiles(_ious(rows, "iou_refined")),
        "error_3d_first_mm": _per_keypoint(rows, "error_3d_first_mm", False),
        "error_3d_mm": _per_keypoint(found, "error_3d_mm", False),
        "error_3d_accepted_mm": {
            name: _percentiles(accepted_errors[:, k]) for k, name in enumerate(KEYPOINT_NAMES)
        }
        | {"all": _percentiles(accepted_errors.ravel())},
        "error_3d_axes_mm": _per_axis(found),
        "time_per_tab_ms": _percentiles(1e3 * seconds),
        "cpu_time_per_tab_ms": _percentiles(1e3 * np.array([r["cpu_seconds"] for r in rows])),
        "groups": {
            "black": _group([r for r in rows if r["black"]]),
            "not_black": _group([r for r in rows if not r["black"]]),
            "strong_bend": _group([r for r in rows if r["strong_bend"]]),
            "mild_bend": _group([r for r in rows if not r["strong_bend"]]),
            "loop": _group([r for r in rows if r["style"] == "loop"]),
            "solid": _group([r for r in rows if r["style"] == "solid"]),
            "target": _group([r for r in rows if r.get("target")]),  # runs before it: none
            # the three ports at either end of the row: the other ports' cables sweep across
            # them; a scene's ports cluster in the middle, the targets lie uniformly
            "edge_ports": _group([r for r in rows if is_edge_port(r["port"])]),
            "middle_ports": _group([r for r in rows if not is_edge_port(r["port"])]),
        },
        "failed_scenes": failed,
    }


TAB_ROWS_FILES = ("tabs.json", "tabs.json.gz")


def read_tab_rows(folder: str | Path) -> list[dict]:
    """The per-tab rows of a ``bench pulltabs`` output folder.

    Reads ``tabs.json``, or ``tabs.json.gz``: the gzipped copy that
    ``benchmarks/results`` keeps (a run's rows are about 0.5 MB, a tenth of that gzipped), so
    committed runs can still be paired tab by tab.

    Parameters
    ----------
    folder : str or Path
        A ``bench pulltabs`` output folder (``--out``), or a copy holding ``tabs.json.gz``.

    Returns
    -------
    list of dict
        One row per tab, as :func:`run_pulltabs` wrote them.

    Raises
    ------
    ValueError
        If the folder holds neither file, or the file is not a JSON list.
    """

    folder = Path(folder)
    for name in TAB_ROWS_FILES:
        path = folder / name
        if path.is_file():
            opener = gzip.open if name.endswith(".gz") else open
            with opener(path, "rt", encoding="utf-8") as handle:
                rows = json.load(handle)
            if not isinstance(rows, list):
                raise ValueError(f"{path} does not hold a list of tab rows")
            return rows
    raise ValueError(
        f"{folder} holds neither {' nor '.join(TAB_ROWS_FILES)}: not a bench pulltabs run"
    )
