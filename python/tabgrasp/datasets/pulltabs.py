"""Generating the synthetic pull tab data set: parametric tabs rendered in their switch, cut out.

:func:`generate_pulltab_dataset` (``tabgrasp data pulltabs``) imports the simulator (lazily,
per scene); the files it writes are read by :mod:`tabgrasp.datasets.pulltab_format` and the
torch :class:`tabgrasp.datasets.PullTabDataset`, with numpy only (and torch for the Dataset).
What a scene renders and the crop rule are in :mod:`tabgrasp.datasets.pulltab_scenes`.

The files (fields, shards, manifest) are described in :mod:`tabgrasp.datasets.pulltab_format`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import numbers
import time
from pathlib import Path

from ..execution import Backend, stream_jobs
from .pulltab_format import (
    DATASET_FORMAT,
    DATASET_VERSION,
    FIELDS,
    MANIFEST_NAME,
    PROGRESS_NAME,
    ShardWriter,
    prepare_output,
)
from .pulltab_scenes import (
    PULLTAB_TAG,
    PullTabDataConfig,
    keypoint_visibility,
    scene_job,
    training_scene_seed,
)

__all__ = [
    "PULLTAB_TAG",
    "PullTabDataConfig",
    "generate_pulltab_dataset",
    "keypoint_visibility",
    "training_scene_seed",
]


def _check_int(value: object, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")
    return int(value)


def _scenes_in_order(
    seed: int, first: int, stop: int, config, workers: int, backend, timeout_s: float | None
):
    """``(scene_index, samples, counts)`` for scenes ``first, first + 1, ...`` (< ``stop``),
    in that order however the workers finish; close it to stop the workers. A scene whose
    worker crashed or timed out comes as ``(scene_index, None, "crashed" | "timeout")``; one
    that raised stops the run (a bug, not a fault of the machine)."""
    jobs = ((index, (seed, index, config)) for index in range(first, stop))
    finished: dict[int, tuple] = {}
    following = first
    for index, status, payload in stream_jobs(jobs, scene_job, workers, backend, timeout_s):
        if status == "error":
            raise RuntimeError(f"scene {index} of the data set failed in a worker:\n{payload}")
        finished[index] = payload if status == "ok" else (None, status)
        while following in finished:
            yield (following, *finished.pop(following))
            following += 1


# ====================================================================== the data set
def generate_pulltab_dataset(
    n: int,
    seed: int,
    out: str | Path,
    config: PullTabDataConfig | None = None,
    progress: bool = True,
    overwrite: bool = False,
    resume: bool = False,
    workers: int = 1,
    backend: Backend | str | None = None,
    scene_timeout_s: float | None = None,
) -> dict:
    """Render ``n`` pull tab samples into ``out`` (format in the module docstring).

    Scenes ``training_scene_seed(seed, 0), (seed, 1), ...`` are taken in order until ``n``
    samples are collected (the last scene's extra samples are dropped); each scene's poses
    come from its own stream ``default_rng([PULLTAB_TAG, seed, i])``, so a sample depends on
    its scene index only. Scenes render in ``workers`` processes or Ray tasks and their
    samples come back to this process, which writes every shard in scene order: the same
    files whatever the workers or the backend (and no file system shared with the workers).

    Parameters
    ----------
    n : int
        Samples to write (>= 1).
    seed : int
        Data set seed (>= 0).
    out : str or Path
        Directory; created if missing. One that already holds a data set is refused
        unless ``overwrite``, which deletes its manifest and shards (nothing else).
    config : PullTabDataConfig, optional
    progress : bool
        Show a tqdm progress bar.
    overwrite : bool
    resume : bool
        Go on with an interrupted generation of the same ``n``, ``seed`` and ``config`` in
        ``out``: after every written shard its state is kept in ``progress.json``, and a
        resumed run writes the same data set as one that never stopped.
    workers : int
        Scenes rendered at once (1 with the local backend: in this process, with no guard
        against a crash). A scene whose worker dies (a segfault, an OOM kill) gives no
        samples: it is listed in the manifest's ``failed_scenes`` (``scene_index``, ``seed``,
        ``reason``), left out of ``scene_seeds``, and the next scenes fill its place.
    backend : tabgrasp.execution.Backend or str, optional
        Local worker processes (the default) or Ray tasks.
    scene_timeout_s : float, optional
        With workers: a scene rendering longer than this (s) is given up the same way
        (``reason`` ``"timeout"``).

    Returns
    -------
    dict
        The manifest, plus ``wall_time_s`` and ``samples_per_second`` (not written).
    """
    n = _check_int(n, "n", 1)
    seed = _check_int(seed, "seed", 0)
    config = PullTabDataConfig() if config is None else config
    if not isinstance(config, PullTabDataConfig):
        raise ValueError("config must be a PullTabDataConfig")
    workers = _check_int(workers, "workers", 1)
    backend = Backend.of(backend)
    if overwrite and resume:
        raise ValueError("overwrite and resume exclude each other")
    out = prepare_output(out, overwrite, resume)
    from tqdm import tqdm

    writer = ShardWriter(out, config.shard_size)
    scene_seeds: list[int] = []
    failed_scenes: list[dict] = []
    counts = {"scenes": 0, "poses": 0, "views": 0, "rejected": 0}
    first_scene, skip = 0, 0  # where a resumed run goes on: a scene, samples already written
    identity = {"n": n, "seed": seed, "config": json.loads(json.dumps(dataclasses.asdict(config)))}
    if resume:
        state = _read_progress(out, identity)
        writer.restore(state["writer"])
        first_scene, skip = state["scene_index"], state["skip"]
        counts, scene_seeds = state["counts"], state["scene_seeds"]
        failed_scenes = state.get("failed_scenes", [])
    start = time.perf_counter()
    max_scenes = n + 10  # bound: a scene that yields no sample at all is already odd
    scenes = _scenes_in_order(
        seed, first_scene, max_scenes, config, workers, backend, scene_timeout_s
    )
    # closed on the way out: the workers stop, and scenes rendered ahead are dropped
    bar = tqdm(total=n, desc="pull tabs", unit="sample", disable=not progress)
    with contextlib.closing(scenes), bar:
        bar.update(writer.count)
        for scene_index, samples, scene_counts in scenes:
            if samples is None:  # its worker died or hung: no samples, the next scene goes on
                scene = training_scene_seed(seed, scene_index)
                failed_scenes.append(
                    {"scene_index": scene_index, "seed": scene, "reason": scene_counts}
                )
                continue
            before = {
                "counts": dict(counts),
                "scene_seeds": list(scene_seeds),
                "failed_scenes": list(failed_scenes),
            }
            scene_seeds.append(training_scene_seed(seed, scene_index))
            counts["scenes"] += 1
            counts["poses"] += config.poses_per_scene
            counts["views"] += scene_counts["views"]
            counts["rejected"] += scene_counts["rejected"]
            for offset in range(skip, min(len(samples), skip + n - writer.count)):
                if writer.add(samples[offset]):  # a shard written: keep the state after it
                    _write_progress(out, identity, writer, scene_index, offset + 1, before)
                bar.update(1)
            skip = 0
            if writer.count >= n:
                break
        else:
            if failed_scenes:
                raise RuntimeError(
                    f"only {writer.count} of {n} samples after {max_scenes} scenes, "
                    f"{len(failed_scenes)} of which crashed or timed out in their worker "
                    f"(the first: {failed_scenes[0]})"
                )
            raise ValueError(
                f"only {writer.count} of {n} samples after {max_scenes} scenes: "
                "the crop rule rejects (nearly) every tab; check the config"
            )
    writer.flush()
    elapsed = time.perf_counter() - start
    counts.update(samples=n, **writer.tallies)
    manifest = _manifest(n, seed, config, writer.shards, scene_seeds, counts, failed_scenes)
    (out / MANIFEST_NAME).write_text(json.dumps(manifest, indent=1) + "\n")
    (out / PROGRESS_NAME).unlink(missing_ok=True)  # complete: nothing to resume
    return {**manifest, "wall_time_s": elapsed, "samples_per_second": n / elapsed}


def _write_progress(out: Path, identity: dict, writer, scene_index: int, skip: int, before) -> None:
    """The state after a written shard: go on at ``scene_index``, its first ``skip`` samples
    written, with the counts, scene seeds and failed scenes from before that scene."""
    state = {**identity, "writer": writer.state(), "scene_index": scene_index, "skip": skip}
    partial = out / (PROGRESS_NAME + ".partial")
    partial.write_text(json.dumps({**state, **before}) + "\n")
    partial.replace(out / PROGRESS_NAME)  # whole or not at all, whenever the run is killed


def _read_progress(out: Path, identity: dict) -> dict:
    path = out / PROGRESS_NAME
    if (out / MANIFEST_NAME).exists():
        raise ValueError(f"{out} holds a finished data set: nothing to resume")
    if not path.exists():
        raise ValueError(f"{out} holds no interrupted generation ({PROGRESS_NAME} is missing)")
    try:
        state = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"{path} is damaged ({error})") from None
    if {key: state.get(key) for key in identity} != identity:
        raise ValueError(f"{out} was generated with another n, seed or config: not resumed")
    return state


def _manifest(
    n: int,
    seed: int,
    config: PullTabDataConfig,
    shards: list[dict],
    scene_seeds: list[int],
    counts: dict,
    failed_scenes: list[dict],
) -> dict:
    from ..sim.pulltab import KEYPOINT_NAMES, PARAM_COLUMNS

    return {
        "format": DATASET_FORMAT,
        "version": DATASET_VERSION,
        "n_samples": n,
        "seed": seed,
        "crop_size": config.crop_size,
        "image_size": [config.image_width, config.image_height],
        "rig": dataclasses.asdict(config.rig()),
        "generator": dataclasses.asdict(config),
        "keypoint_names": list(KEYPOINT_NAMES),
        "param_columns": list(PARAM_COLUMNS),
        "fields": {
            name: {"shape": ["N", *shape], "dtype": dtype, "meaning": meaning}
            for name, (shape, dtype, meaning) in FIELDS.items()
        },
        "shards": shards,
        "scene_seeds": scene_seeds,
        "counts": counts,
        "failed_scenes": failed_scenes,
    }
