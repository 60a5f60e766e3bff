"""Generating the synthetic pull tab data set: parametric tabs rendered in their switch, cut out.

:func:`generate_pulltab_dataset` (``tabgrasp data pulltabs``) imports the simulator (lazily,
per scene); the files it writes are read by :mod:`tabgrasp.datasets.pulltab_format` and the
torch :class:`tabgrasp.datasets.PullTabDataset`, with numpy only (and torch for the Dataset).

What is rendered
----------------
Scenes are ``make_scene(scene_seed, SceneConfig(tab_model="parametric"))``: nine
transceivers whose tabs are drawn by :func:`tabgrasp.sim.pulltab.sample_pulltab_params`
(loop or solid, 30-45 mm, bent and twisted, black / blue / beige / purple), with their
cables, the neighbour tabs and the panel as distractors. Per scene, ``poses_per_scene`` rig
poses, each in front of one tab chosen at random: ``gantry_pose(k5, distance, (dx, dz))``
with distance ~ U[0.15, 0.3] m, dx ~ U[-1, 1] cm, dz ~ U[-1, 5] cm (the rig looks straight
into the switch from slightly above or below). Each pose gets its own
:func:`tabgrasp.sim.random_appearance` (cable colours, panel grey, light), with each tab
keeping its own parametric colour (no red target). Both cameras are used, and every tab of
the view that passes the crop rule below becomes a sample, so one render gives up to 18.

Scene seeds are ``training_scene_seed(seed, i)``: 63-bit draws from
``numpy.random.SeedSequence([PULLTAB_TAG, TRAIN_SPLIT, seed, i])``. The benchmarks draw
theirs from two-word keys ``SeedSequence([seed, i])`` (``tabgrasp.bench.scene_seed``), so a
training scene is a benchmark scene with probability about n^2 / 2^63; the manifest lists
every scene seed, so a benchmark can check that its scenes were never trained on.

The crop rule (the first prompt)
--------------------------------
For each tab, the port's expected tab region (:func:`tabgrasp.perception.prompts.first_prompt`:
a world box in front of the port's hinge, known from the switch model) is projected into
the image; its bounding rectangle is the prompt box. The crop is the ``crop_size`` square
centred on the box centre (rounded to whole pixels), shifted to lie inside the image. A
tab becomes a sample only if its prompt box lies inside the image and fits in the crop,
its five key points project inside the crop and at least ``min_mask_pixels`` of its pixels
are seen (not hidden by cables or neighbours). Crops are cut without resampling, so crop
pixel = image pixel - crop offset, exactly.

The files (fields, shards, manifest) are described in :mod:`tabgrasp.datasets.pulltab_format`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import numbers
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..execution import Backend, stream_jobs
from ..perception.prompts import first_prompt
from ..rig import StereoRig
from ..switch import crop_origin, port_hinge
from .pulltab_format import (
    DATASET_FORMAT,
    DATASET_VERSION,
    FIELDS,
    MANIFEST_NAME,
    PROGRESS_NAME,
    ShardWriter,
    prepare_output,
)

__all__ = [
    "PULLTAB_TAG",
    "PullTabDataConfig",
    "generate_pulltab_dataset",
    "keypoint_visibility",
    "training_scene_seed",
]

PULLTAB_TAG = 0x70746273  # "ptbs": keys every seed sequence of this data set
TRAIN_SPLIT = 1
_OCCLUSION_TOLERANCE = 0.0015  # m: a surface this much nearer than a key point hides it


@dataclass(frozen=True)
class PullTabDataConfig:
    """How the data set is rendered and cut (see the module docstring).

    Attributes
    ----------
    poses_per_scene : int
        Rig poses per scene (each gives two views).
    crop_size : int
        Side of the square crops, pixels (32..the image's smaller side).
    distance_range : (float, float)
        Working distance of the rig, m.
    offset_x_range, offset_z_range : (float, float)
        Sideways / vertical rig offset (``gantry_pose`` offset), m.
    min_mask_pixels : int
        Fewest visible tab pixels for a sample.
    shard_size : int
        Samples per shard file.
    image_width, image_height : int
        Render size (the rig's default 640 x 480).
    fovy_deg : float
        Vertical field of view of the rig cameras.
    """

    poses_per_scene: int = 4
    crop_size: int = 160
    distance_range: tuple[float, float] = (0.15, 0.3)
    offset_x_range: tuple[float, float] = (-0.01, 0.01)
    offset_z_range: tuple[float, float] = (-0.01, 0.05)
    min_mask_pixels: int = 40
    shard_size: int = 500
    image_width: int = 640
    image_height: int = 480
    fovy_deg: float = 45.0

    def __post_init__(self) -> None:
        for name in ("poses_per_scene", "crop_size", "min_mask_pixels", "shard_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
                raise ValueError(f"PullTabDataConfig.{name} must be a positive int, got {value!r}")
        for name in ("image_width", "image_height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral):
                raise ValueError(f"PullTabDataConfig.{name} must be an int, got {value!r}")
        if not 32 <= self.crop_size <= min(self.image_width, self.image_height):
            raise ValueError("PullTabDataConfig.crop_size must be in [32, smaller image side]")
        for name in ("distance_range", "offset_x_range", "offset_z_range"):
            low, high = _pair(getattr(self, name), f"PullTabDataConfig.{name}")
            object.__setattr__(self, name, (low, high))
        if self.distance_range[0] <= 0.05:
            raise ValueError("PullTabDataConfig.distance_range must stay beyond 5 cm")
        if not (math.isfinite(self.fovy_deg) and 1.0 < self.fovy_deg < 170.0):
            raise ValueError("PullTabDataConfig.fovy_deg must be in (1, 170)")

    def rig(self):
        """The :class:`tabgrasp.rig.StereoRig` these settings describe."""
        return StereoRig(width=self.image_width, height=self.image_height, fovy_deg=self.fovy_deg)


def _pair(value: object, name: str) -> tuple[float, float]:
    try:
        low, high = (float(v) for v in value)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be two numbers (low, high)") from None
    if not (math.isfinite(low) and math.isfinite(high) and low <= high):
        raise ValueError(f"{name} must be finite with low <= high, got {value!r}")
    return low, high


def _check_int(value: object, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")
    return int(value)


def training_scene_seed(seed: int, index: int) -> int:
    """Scene seed of the ``index``-th scene of the data set with ``seed`` (63 bits)."""
    state = np.random.SeedSequence([PULLTAB_TAG, TRAIN_SPLIT, int(seed), int(index)])
    return int(state.generate_state(1, np.uint64)[0] >> np.uint64(1))


# ====================================================================== one view
def keypoint_visibility(view, pixels: np.ndarray, depths: np.ndarray, tab: int) -> np.ndarray:
    """(K,) bool: each key point's pixel shows this tab, or nothing nearer than the point.

    Parameters
    ----------
    view : tabgrasp.sim.View
        A render with ``tab_ids`` and ``depth`` (H, W).
    pixels : (K, 2) array
        The key points projected into the view (u, v).
    depths : (K,) array
        Their depths along the camera's axis (m).
    tab : int
        The tab's id in ``view.tab_ids``.
    """
    height, width = view.tab_ids.shape
    uv = np.rint(pixels).astype(int)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < width) & (uv[:, 1] >= 0) & (uv[:, 1] < height)
    u, v = np.clip(uv[:, 0], 0, width - 1), np.clip(uv[:, 1], 0, height - 1)
    own = view.tab_ids[v, u] == tab
    surface = view.depth[v, u]
    nearer = (surface > 0.0) & (surface < depths - _OCCLUSION_TOLERANCE)
    return inside & (own | ~nearer)


def view_sample(
    view, keypoints_world: np.ndarray, hinge: np.ndarray, tab: int, config: PullTabDataConfig
) -> dict | None:
    """Cut one tab out of one rendered view by the crop rule; None if it fails the rule.

    Parameters
    ----------
    view : tabgrasp.sim.View
    keypoints_world : (5, 3) array
    hinge : (3,) array
        The port's hinge (the only thing the prompt may know).
    tab : int
        Transceiver index (``view.tab_ids`` value).
    config : PullTabDataConfig

    Returns
    -------
    dict or None
        The per-sample arrays ``image``, ``mask``, ``keypoints``, ``visible``,
        ``prompt_box``, ``prompt_points``, ``prompt_labels``, ``crop_offset``, ``K``,
        ``T_world_camera`` (see :data:`FIELDS`).
    """
    camera, crop = view.camera, config.crop_size
    try:
        prompt = first_prompt(camera, hinge)
    except ValueError:  # the region is behind the camera
        return None
    origin = crop_origin(prompt.box, crop, camera.width, camera.height)
    if origin is None:
        return None
    pixels = camera.project(keypoints_world)
    local = pixels - origin
    if not (np.isfinite(local).all() and (local >= 0).all() and (local <= crop - 1).all()):
        return None
    u0, v0 = int(origin[0]), int(origin[1])
    mask = view.tab_ids[v0 : v0 + crop, u0 : u0 + crop] == tab
    if int(mask.sum()) < config.min_mask_pixels:
        return None
    shift = np.tile(origin, 2)
    return {
        "image": view.rgb[v0 : v0 + crop, u0 : u0 + crop].copy(),
        "mask": mask,
        "keypoints": local.astype(np.float32),
        "visible": keypoint_visibility(view, pixels, camera.depth(keypoints_world), tab),
        "keypoints_world": np.asarray(keypoints_world, dtype=np.float64),
        "prompt_box": (prompt.box - shift).astype(np.float32),
        "prompt_points": (prompt.points - origin).astype(np.float32),
        "prompt_labels": prompt.labels.astype(np.int8),
        "crop_offset": origin,
        "K": camera.K.copy(),
        "T_world_camera": camera.T_world_camera.copy(),
    }


# ====================================================================== one scene
def _droop_deg(tab_pose: np.ndarray) -> np.float64:
    """Hinge tilt of a tab from its pose: local +y is (0, -cos d, -sin d) in the world."""
    return np.float64(np.degrees(np.arctan2(-tab_pose[2, 1], -tab_pose[1, 1])))


def scene_samples(
    scene_seed: int, rng: np.random.Generator, config: PullTabDataConfig, first_pose: int = 0
) -> tuple[list[dict], dict]:
    """Render one parametric scene from ``config.poses_per_scene`` poses and cut its samples.

    Parameters
    ----------
    scene_seed : int
    rng : numpy.random.Generator
        Draws the poses and appearances (all drawn before each render).
    config : PullTabDataConfig
    first_pose : int
        ``pose_index`` of this scene's first pose.

    Returns
    -------
    samples : list of dict
        Per-sample arrays (every field of :data:`FIELDS`).
    counts : dict
        ``views`` rendered and ``rejected`` candidate (tab, view) pairs.
    """
    from ..sim import SceneConfig, gantry_pose, make_scene, random_appearance

    scene = make_scene(scene_seed, SceneConfig(tab_model="parametric"))
    rig = config.rig()
    n_tabs = scene.n_cables
    tab_rgb = np.array([tab.rgb for tab in scene.tab_params])
    hinges = [port_hinge(scene, column) for column in scene.occupied_ports]
    samples: list[dict] = []
    counts = {"views": 0, "rejected": 0}
    for pose_offset in range(config.poses_per_scene):
        centre_tab = int(rng.integers(scene.n_cables))  # the tab this pose is in front of
        distance = rng.uniform(*config.distance_range)
        offset = (rng.uniform(*config.offset_x_range), rng.uniform(*config.offset_z_range))
        appearance_seed = int(rng.integers(2**31))
        pose = gantry_pose(scene.keypoints[centre_tab, 4], distance, offset)
        appearance = dataclasses.replace(
            random_appearance(appearance_seed, n_tabs, keep_target_red=False), tab_rgb=tab_rgb
        )
        views = scene.render(pose, rig, appearance)
        for camera_index, view in enumerate(views):
            counts["views"] += 1
            for tab in range(n_tabs):
                sample = view_sample(view, scene.keypoints[tab], hinges[tab], tab, config)
                if sample is None:
                    counts["rejected"] += 1
                    continue
                sample.update(
                    hinge=hinges[tab],
                    params=scene.tab_params[tab].to_vector(),
                    droop_deg=_droop_deg(scene.tab_poses[tab]),
                    scene_seed=np.int64(scene_seed),
                    tab_index=np.int16(tab),
                    port=np.int16(scene.occupied_ports[tab]),
                    camera_index=np.int8(camera_index),
                    pose_index=np.int32(first_pose + pose_offset),
                    centred=np.bool_(tab == centre_tab),
                )
                samples.append(sample)
    return samples, counts


def _scene_job(seed: int, scene_index: int, config: PullTabDataConfig) -> tuple[list, dict]:
    """:func:`scene_samples` of the data set's scene ``scene_index``: its seed, its pose
    stream and its first pose index follow from the index alone (so any worker can run it)."""
    rng = np.random.default_rng([PULLTAB_TAG, seed, scene_index])
    return scene_samples(
        training_scene_seed(seed, scene_index), rng, config, scene_index * config.poses_per_scene
    )


def _scenes_in_order(seed: int, first: int, stop: int, config, workers: int, backend):
    """``(scene_index, samples, counts)`` for scenes ``first, first + 1, ...`` (< ``stop``),
    in that order however the workers finish; close it to stop the workers."""
    jobs = ((index, (seed, index, config)) for index in range(first, stop))
    finished: dict[int, tuple] = {}
    following = first
    for index, status, payload in stream_jobs(jobs, _scene_job, workers, backend):
        if status != "ok":
            detail = f":\n{payload}" if status == "error" else ": see its output above"
            raise RuntimeError(f"scene {index} of the data set {status} in a worker{detail}")
        finished[index] = payload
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
        Scenes rendered at once (1 with the local backend: in this process).
    backend : tabgrasp.execution.Backend or str, optional
        Local worker processes (the default) or Ray tasks.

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
    counts = {"scenes": 0, "poses": 0, "views": 0, "rejected": 0}
    first_scene, skip = 0, 0  # where a resumed run goes on: a scene, samples already written
    identity = {"n": n, "seed": seed, "config": json.loads(json.dumps(dataclasses.asdict(config)))}
    if resume:
        state = _read_progress(out, identity)
        writer.restore(state["writer"])
        first_scene, skip = state["scene_index"], state["skip"]
        counts, scene_seeds = state["counts"], state["scene_seeds"]
    start = time.perf_counter()
    max_scenes = n + 10  # bound: a scene that yields no sample at all is already odd
    scenes = _scenes_in_order(seed, first_scene, max_scenes, config, workers, backend)
    # closed on the way out: the workers stop, and scenes rendered ahead are dropped
    bar = tqdm(total=n, desc="pull tabs", unit="sample", disable=not progress)
    with contextlib.closing(scenes), bar:
        bar.update(writer.count)
        for scene_index, samples, scene_counts in scenes:
            before = {"counts": dict(counts), "scene_seeds": list(scene_seeds)}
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
            raise ValueError(
                f"only {writer.count} of {n} samples after {max_scenes} scenes: "
                "the crop rule rejects (nearly) every tab; check the config"
            )
    writer.flush()
    elapsed = time.perf_counter() - start
    counts.update(samples=n, **writer.tallies)
    manifest = _manifest(n, seed, config, writer.shards, scene_seeds, counts)
    (out / MANIFEST_NAME).write_text(json.dumps(manifest, indent=1) + "\n")
    (out / PROGRESS_NAME).unlink(missing_ok=True)  # complete: nothing to resume
    return {**manifest, "wall_time_s": elapsed, "samples_per_second": n / elapsed}


def _write_progress(out: Path, identity: dict, writer, scene_index: int, skip: int, before) -> None:
    """The state after a written shard: go on at ``scene_index``, its first ``skip`` samples
    written, with the counts and scene seeds from before that scene."""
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
    }
