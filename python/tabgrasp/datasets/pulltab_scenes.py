"""The scenes of the synthetic pull tab data set: how each is rendered and cut into samples.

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

The generation (workers, shards, resume) is :mod:`tabgrasp.datasets.pulltabs`.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass

import numpy as np

from ..perception.prompts import first_prompt
from ..rig import StereoRig
from ..switch import crop_origin, port_hinge

__all__ = [
    "PULLTAB_TAG",
    "PullTabDataConfig",
    "keypoint_visibility",
    "scene_job",
    "scene_samples",
    "training_scene_seed",
    "view_sample",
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


def scene_job(seed: int, scene_index: int, config: PullTabDataConfig) -> tuple[list, dict]:
    """:func:`scene_samples` of the data set's scene ``scene_index``: its seed, its pose
    stream and its first pose index follow from the index alone (so any worker can run it)."""
    rng = np.random.default_rng([PULLTAB_TAG, seed, scene_index])
    return scene_samples(
        training_scene_seed(seed, scene_index), rng, config, scene_index * config.poses_per_scene
    )
