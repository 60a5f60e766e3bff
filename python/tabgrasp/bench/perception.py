"""The cable perception benchmark: render, segment, reconstruct, trace; errors in mm.

Every stage is run as the robot would (calibrated RGB views in, cable points out); only the
metrics read the simulator's truth (the cable centre lines, the segmentation render).

The pipelines are :func:`tabgrasp.perception.cables.perceive` (scans and masks described
there).
"""

from __future__ import annotations

import functools
import json
import tempfile
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from .._environment import describe_environment, torch_threads
from ..execution import Backend
from ..perception.cables import PerceptionConfig, perceive
from ..sim import make_scene
from ..sim.geometry import resample_polyline
from .observers import describe_cable_segmenter, scan_camera
from .runner import run_jobs


# ---------------------------------------------------------------------------- metrics
def true_centre_lines(scene, workspace, step: float = 0.0005) -> list[np.ndarray]:
    """Per cable, its centre line (K_i, 3) resampled at ``step`` and cut to the workspace."""
    lower, upper = workspace
    lines = []
    for points in scene.cable_points():
        line = resample_polyline(points, step)
        lines.append(line[np.all((line >= lower) & (line <= upper), axis=1)])
    return lines


def mask_iou(predicted: np.ndarray, truth: np.ndarray) -> float:
    union = np.logical_or(predicted, truth).sum()
    return float(np.logical_and(predicted, truth).sum() / union) if union else 1.0


def reconstruction_metrics(points: np.ndarray, lines: list[np.ndarray], near: np.ndarray) -> dict:
    """Chamfer (mm), accuracy and completeness (share of true length within 2 mm).

    ``near`` is a (K,) bool over the concatenated truth: the target's neighbourhood (the
    planner's crop).
    """
    truth = np.vstack([line for line in lines if len(line)])
    if len(points) == 0:
        return {"chamfer_mm": float("inf"), "completeness": 0.0, "completeness_near": 0.0}
    to_truth = cKDTree(truth).query(points)[0]
    to_points = cKDTree(points).query(truth)[0]
    return {
        "points": len(points),
        "chamfer_mm": 1e3 * 0.5 * (to_truth.mean() + to_points.mean()),
        "accuracy_median_mm": 1e3 * float(np.median(to_truth)),
        "accuracy_p95_mm": 1e3 * float(np.percentile(to_truth, 95)),
        "completeness": float(np.mean(to_points < 0.002)),
        "completeness_near": float(np.mean(to_points[near] < 0.002)) if near.any() else None,
    }


def tracing_metrics(tracing, lines: list[np.ndarray], min_length: float = 0.02) -> dict:
    """Purity (share of a traced cable's points nearest to its majority true cable, pooled
    over cables) and count error against the true cables with >= ``min_length`` in view."""
    present = sum(len(line) * 0.0005 >= min_length for line in lines)
    if tracing is None or not tracing.cables:
        return {"purity": None, "traced": 0, "true_cables": int(present), "count_error": -present}
    stacked = np.vstack([line for line in lines if len(line)])
    owner = np.concatenate([np.full(len(line), i) for i, line in enumerate(lines) if len(line)])
    tree = cKDTree(stacked)
    pure = total = 0
    for cable in tracing.cables:
        nearest = owner[tree.query(cable.points)[1]]
        pure += np.bincount(nearest).max()
        total += len(nearest)
    traced = len(tracing.cables)
    return {
        "purity": pure / total,
        "traced": traced,
        "true_cables": int(present),
        "count_error": traced - int(present),
        "obstacle_points": len(tracing.obstacles),
    }


def evaluate_scene(
    seed: int, configs: Sequence[PerceptionConfig], segmenter=None, picture_dir: Path | None = None
) -> list[dict]:
    """Every pipeline on the scene built from ``seed``; with ``picture_dir`` also one PNG per
    pipeline (:func:`tabgrasp.bench.plots.plot_reconstruction`)."""
    scene = make_scene(seed)
    records = []
    for config in configs:
        k5 = scene.keypoints[scene.target_cable][4]
        perceived = perceive(scan_camera(config)(scene), k5, scene.config, config, segmenter)
        lines = true_centre_lines(scene, perceived.workspace)
        if picture_dir is not None:
            from .plots import plot_reconstruction

            title = f"{config.name}, scene seed {seed}"
            plot_reconstruction(lines, perceived, title, picture_dir / f"{config.name}.png")
        crop = [
            np.all(np.abs(line - scene.crop_center) <= scene.crop_size / 2, 1) for line in lines
        ]
        record = {"seed": seed, "pipeline": config.name, "timings_s": perceived.timings_s}
        record.update(reconstruction_metrics(perceived.points, lines, np.concatenate(crop)))
        record.update(tracing_metrics(perceived.tracing, lines))
        truth_masks = [view.cable_mask for view in perceived.views]
        record["mask_iou"] = float(
            np.mean([mask_iou(m, t) for m, t in zip(perceived.masks, truth_masks)])
        )
        records.append(record)
    return records


@functools.lru_cache(maxsize=1)
def _shipped_cable_segmenter():
    from ..models import CableSegmenter

    return CableSegmenter.load()  # once per worker process


def _segmenter_for(configs: Sequence[PerceptionConfig]):
    learned = any(config.masks == "learned" for config in configs)
    return _shipped_cable_segmenter() if learned else None


def scene_records(
    seed: int, index: int, configs: Sequence[PerceptionConfig], pictures: bool = False
) -> list[dict]:
    """One job of :func:`run_perception`: every pipeline on its scene ``index``; with
    ``pictures`` the first record carries the PNGs (name to bytes) as ``_pictures``, for the
    caller to write wherever the run's results are."""
    from .planning import scene_seed  # planning imports this module for its observers

    scene = scene_seed(seed + 1000, index)
    if not pictures:
        return evaluate_scene(scene, configs, _segmenter_for(configs))
    with tempfile.TemporaryDirectory() as folder:
        records = evaluate_scene(scene, configs, _segmenter_for(configs), Path(folder))
        records[0]["_pictures"] = {p.name: p.read_bytes() for p in Path(folder).glob("*.png")}
    return records


def run_perception(
    n_scenes: int = 10,
    seed: int = 0,
    configs: Sequence[PerceptionConfig] = (PerceptionConfig(),),
    out: str | Path | None = None,
    progress: bool = True,
    resume: bool = False,
    workers: int = 1,
    backend: Backend | str | None = None,
    scene_timeout_s: float | None = None,
) -> dict:
    """Run the perception benchmark and return its summary (medians per pipeline).

    Scene i is :func:`scene_seed` (seed + 1000, i): never a planning-benchmark scene of the
    same seed, nor a training scene of the segmenter (its seeds are drawn separately). The
    rows go to ``out / "scenes.jsonl"`` as each scene finishes; ``resume`` keeps those of a
    killed run and runs the scenes they lack (:func:`tabgrasp.bench.runner.run_jobs`).
    Scenes run in ``workers`` local processes (1: this one, with no guard against a crash)
    or Ray tasks (``backend``, :class:`tabgrasp.execution.Backend`), each loading the
    segmenter once. A scene whose worker dies (a segfault, an OOM kill), or runs past
    ``scene_timeout_s``, gets one row per pipeline ``{"seed", "pipeline", "reason":
    "crashed" | "timeout"}`` and the run goes on; the summary counts them per pipeline
    (``crashed``, ``timeout``) and leaves them out of every median.
    """
    if isinstance(n_scenes, bool) or int(n_scenes) != n_scenes or n_scenes < 1:
        raise ValueError(f"n_scenes must be a positive integer, got {n_scenes!r}")
    from tqdm import tqdm

    backend = Backend.of(backend)
    cluster = backend.describe()  # as the run starts (a node may leave during it)
    configs = tuple(configs)
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=int(n_scenes), unit="scene", disable=not progress)
    from .planning import scene_seed  # planning imports this module for its observers

    def on_failure(index: int, reason: str) -> list[dict]:
        seed_of_scene = scene_seed(seed + 1000, index)
        return [{"seed": seed_of_scene, "pipeline": c.name, "reason": reason} for c in configs]

    records = run_jobs(
        [(seed, i, configs, out is not None and i == 0) for i in range(int(n_scenes))],
        scene_records,
        on_failure,
        workers=workers,
        rows_path=None if out is None else out / "scenes.jsonl",
        resume=resume,
        timeout_s=scene_timeout_s,
        progress=bar.update,
        backend=backend,
    )
    bar.close()
    for record in records:
        for name, png in record.pop("_pictures", {}).items():
            (out / name).write_bytes(png)
    summary = summarize_perception(
        records,
        configs,
        n_scenes=int(n_scenes),
        seed=int(seed),
        workers=int(workers),
        backend=cluster,
        cable_segmenter=describe_cable_segmenter(_segmenter_for(configs)),
        environment=describe_environment(torch_threads()),
    )
    if out is not None:
        (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    return summary


def summarize_perception(records: list[dict], configs, **run) -> dict:
    result = {"run": run, "pipelines": {}}
    for config in configs:
        rows = [r for r in records if r["pipeline"] == config.name]
        failed = [r["reason"] for r in rows if "reason" in r]
        rows = [r for r in rows if "reason" not in r]
        row = {"scenes": len(rows), "config": _config_dict(config)}
        row.update(crashed=failed.count("crashed"), timeout=failed.count("timeout"))
        for key in ("chamfer_mm", "accuracy_median_mm", "completeness", "completeness_near"):
            row[f"median_{key}"] = _median([r.get(key) for r in rows])
        row["median_purity"] = _median([r["purity"] for r in rows])
        row["mean_purity"] = _mean([r["purity"] for r in rows])
        row["mean_abs_count_error"] = _mean([abs(r["count_error"]) for r in rows])
        row["mean_mask_iou"] = _mean([r["mask_iou"] for r in rows])
        row["median_timings_s"] = {
            stage: _median([r["timings_s"][stage] for r in rows])
            for stage in ("render", "segment", "ray_casting", "reconstruct", "trace")
        }
        result["pipelines"][config.name] = row
    return result


def _config_dict(config: PerceptionConfig) -> dict:
    values = asdict(config)
    values["rig"] = asdict(config.rig)
    return values


def _median(values) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def _mean(values) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None
