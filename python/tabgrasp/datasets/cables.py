"""Synthetic cable segmentation data: gantry renders of random scenes, cached on disk.

The simulator is imported lazily, in :func:`render_scene_samples`: the networks
(:mod:`tabgrasp.models`) and their training loop (:mod:`tabgrasp.training`) take a
:class:`SegmentationData` (arrays), never a scene (``docs/design.md``).

Scene seeds
-----------
* Training scenes: ``training_scene_seed(seed, i)``, from
  ``numpy.random.SeedSequence([CABLE_SEG_TAG, TRAIN_SPLIT, seed, i])``.
* Held-out scenes: ``heldout_scene_seed(i)``, from
  ``numpy.random.SeedSequence([CABLE_SEG_TAG, HELDOUT_SPLIT, i])``; the same for every
  training seed, so held-out numbers of different runs compare.
* Validation scenes: ``validation_scene_seed(i)``, from
  ``numpy.random.SeedSequence([CABLE_SEG_TAG, VALIDATION_SPLIT, i])``, rendered like the
  held-out ones: the set on which recipes, thresholds and test-time options are chosen, so
  that the held-out set stays an unbiased final score.

Both are 63-bit draws from keyed seed sequences; the planning / perception benchmarks
draw theirs from two-word keys ``SeedSequence([seed, i])`` (:func:`tabgrasp.bench.scene_seed`).
Distinct keys give independent streams, so a training scene coincides with a held-out or
benchmark scene with probability about n^2 / 2^63 (nil for any data set we render);
:func:`scene_seeds` still checks that training and held-out seeds are disjoint.

Camera poses
------------
Per scene, ``poses_per_scene`` rig poses (both cameras of each are used), mixing the two
kinds of views perception sees:

* local views (60 %): ``gantry_pose(k5 + (dx, 0, 0), distance, offset=(0, dz))`` around the
  target tab tip k5, dx ~ U[-0.1, 0.1] m, dz ~ U[-0.06, 0.06] m;
* scan views (40 %): centred on x ~ U[-0.2, 0.2] m at the height of k5, same dz;

distance ~ U[0.17, 0.3] m for both. Held-out scenes add the perception benchmark's exact
poses (``gantry_pose(k5, 0.2, (0, dz))``, dz in {0, +0.05, -0.05}) before their random ones.
Every rig pose gets its own :func:`tabgrasp.sim.random_appearance` (colours and light); the
target tab keeps its protocol red in half of them.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "BACKGROUND",
    "CABLE",
    "CABLE_SEG_TAG",
    "OTHER",
    "SegmentationData",
    "heldout_scene_seed",
    "render_dataset",
    "render_scene_samples",
    "scene_seeds",
    "training_scene_seed",
    "validation_scene_seed",
]

# Per-pixel labels stored in the cache (one uint8 image instead of two masks):
OTHER = 0  # something rendered that is not a cable (panel, module, tab)
CABLE = 1  # a cable or its boot: the segmentation target
BACKGROUND = 2  # nothing rendered: augmentation may paste a background here

CABLE_SEG_TAG = 0x63616253  # "cabS": keys every seed sequence of this data set
TRAIN_SPLIT, HELDOUT_SPLIT, VALIDATION_SPLIT = 1, 2, 3
# Bump when the rendering or the pose sampling changes: old cache files are then ignored.
DATA_VERSION = 1

_BENCHMARK_DZ = (0.0, 0.05, -0.05)
_SCAN_FRACTION = 0.4


def _seed_from(key: Sequence[int]) -> int:
    return int(np.random.SeedSequence(list(key)).generate_state(1, np.uint64)[0] >> np.uint64(1))


def training_scene_seed(seed: int, index: int) -> int:
    """Scene seed of the ``index``-th training scene of a training run with ``seed``."""
    return _seed_from([CABLE_SEG_TAG, TRAIN_SPLIT, int(seed), int(index)])


def heldout_scene_seed(index: int) -> int:
    """Scene seed of the ``index``-th held-out (evaluation) scene; never used in training."""
    return _seed_from([CABLE_SEG_TAG, HELDOUT_SPLIT, int(index)])


def validation_scene_seed(index: int) -> int:
    """Scene seed of the ``index``-th validation (selection) scene; never used in training."""
    return _seed_from([CABLE_SEG_TAG, VALIDATION_SPLIT, int(index)])


def scene_seeds(split: str, seed: int, count: int) -> list[int]:
    """``count`` scene seeds of a split ("train", "validation" or "heldout").

    Raises ValueError if a training or validation seed is also one of the first 10 000
    held-out seeds, or a training seed one of the first 10 000 validation seeds (which would
    take astronomically bad luck, but is cheap to rule out).
    """
    if split not in ("train", "validation", "heldout"):
        raise ValueError(f"split must be 'train', 'validation' or 'heldout', got {split!r}")
    if count < 0:
        raise ValueError("count must be non-negative")
    if split == "heldout":
        return [heldout_scene_seed(i) for i in range(count)]
    heldout = {heldout_scene_seed(i) for i in range(10_000)}
    if split == "validation":
        seeds = [validation_scene_seed(i) for i in range(count)]
        if heldout.intersection(seeds):
            raise ValueError("a validation scene seed coincides with a held-out one")
        return seeds
    seeds = [training_scene_seed(seed, i) for i in range(count)]
    if heldout.intersection(seeds):
        raise ValueError("a training scene seed coincides with a held-out one")
    if {validation_scene_seed(i) for i in range(10_000)}.intersection(seeds):
        raise ValueError("a training scene seed coincides with a validation one")
    return seeds


@dataclass
class SegmentationData:
    """Images with per-pixel labels.

    Attributes
    ----------
    images : (N, H, W, 3) uint8 array
        RGB renders.
    labels : (N, H, W) uint8 array
        :data:`OTHER`, :data:`CABLE` or :data:`BACKGROUND` per pixel.
    scene_seeds : (N,) int64 array
        Scene each image was rendered from.
    """

    images: np.ndarray
    labels: np.ndarray
    scene_seeds: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.images)
        if self.images.ndim != 4 or self.images.shape[-1] != 3 or self.images.dtype != np.uint8:
            raise ValueError("images must be an (N, H, W, 3) uint8 array")
        if self.labels.shape != self.images.shape[:3] or self.labels.dtype != np.uint8:
            raise ValueError("labels must be an (N, H, W) uint8 array matching images")
        if len(self.scene_seeds) != n:
            raise ValueError("scene_seeds must have one entry per image")

    def __len__(self) -> int:
        return len(self.images)

    @property
    def cable_masks(self) -> np.ndarray:
        """(N, H, W) bool ground-truth cable masks."""
        return self.labels == CABLE

    @staticmethod
    def concatenate(parts: Sequence[SegmentationData]) -> SegmentationData:
        if not parts:
            raise ValueError("nothing to concatenate")
        return SegmentationData(
            np.concatenate([p.images for p in parts]),
            np.concatenate([p.labels for p in parts]),
            np.concatenate([p.scene_seeds for p in parts]),
        )


def _sample_pose_params(
    rng: np.random.Generator, k5: np.ndarray
) -> tuple[np.ndarray, float, float]:
    """(target, distance, dz) of one random rig pose, see the module docstring."""
    target = k5.copy()
    if rng.random() < _SCAN_FRACTION:
        target[0] = rng.uniform(-0.2, 0.2)
    else:
        target[0] += rng.uniform(-0.1, 0.1)
    return target, float(rng.uniform(0.17, 0.3)), float(rng.uniform(-0.06, 0.06))


def _labels_of(view) -> np.ndarray:
    labels = np.full(view.geom_ids.shape, OTHER, dtype=np.uint8)
    labels[view.geom_ids < 0] = BACKGROUND
    labels[view.cable_mask] = CABLE
    return labels


def render_scene_samples(
    scene_seed: int, poses_per_scene: int, benchmark_poses: bool = False
) -> SegmentationData:
    """Render one scene from several rig poses, both cameras (640 x 480).

    Parameters
    ----------
    scene_seed : int
        Passed to :func:`tabgrasp.sim.make_scene`.
    poses_per_scene : int
        Random rig poses (module docstring).
    benchmark_poses : bool
        Render the perception benchmark's three poses first (held-out data).

    Returns
    -------
    SegmentationData
        ``2 * (poses_per_scene + 3 * benchmark_poses)`` images.
    """
    from ..sim import gantry_pose, make_scene, random_appearance

    scene = make_scene(scene_seed)
    rng = np.random.default_rng([CABLE_SEG_TAG, scene_seed, DATA_VERSION])
    k5 = scene.keypoints[scene.target_cable][4]
    poses = [gantry_pose(k5, 0.2, (0.0, dz)) for dz in _BENCHMARK_DZ] if benchmark_poses else []
    for _ in range(poses_per_scene):
        target, distance, dz = _sample_pose_params(rng, k5)
        poses.append(gantry_pose(target, distance, (0.0, dz)))
    images, labels = [], []
    for pose in poses:
        appearance = random_appearance(
            int(rng.integers(2**31)), scene.n_cables, keep_target_red=bool(rng.random() < 0.5)
        )
        for view in scene.render(pose, appearance=appearance):
            images.append(view.rgb)
            labels.append(_labels_of(view))
    return SegmentationData(
        np.stack(images), np.stack(labels), np.full(len(images), scene_seed, dtype=np.int64)
    )


def _cache_path(cache_dir: Path, scene_seed: int, poses: int, benchmark_poses: bool) -> Path:
    key = json.dumps([DATA_VERSION, scene_seed, poses, benchmark_poses]).encode()
    return cache_dir / f"scene-{scene_seed:016x}-{hashlib.sha1(key).hexdigest()[:10]}.npz"


def _load_cached(path: Path) -> SegmentationData | None:
    try:
        with np.load(path) as archive:
            return SegmentationData(archive["images"], archive["labels"], archive["scene_seeds"])
    except (OSError, KeyError, ValueError):  # a missing, partial or stale file: render again
        return None


def render_dataset(
    scene_seeds: Sequence[int],
    poses_per_scene: int,
    cache_dir: str | Path | None = None,
    benchmark_poses: bool = False,
    progress: bool = True,
    description: str = "rendering",
) -> SegmentationData:
    """Render (or load from the cache) every scene of a split.

    Parameters
    ----------
    scene_seeds : sequence of int
        See :func:`scene_seeds`.
    poses_per_scene : int
        Random rig poses per scene.
    cache_dir : path, optional
        One compressed ``.npz`` per scene is written here and reused by later runs (the file
        name hashes the data version, seed and pose settings). None disables the cache.
    benchmark_poses : bool
        See :func:`render_scene_samples`.
    progress : bool
        Show a tqdm bar.

    Returns
    -------
    SegmentationData
    """
    if poses_per_scene < 0 or (poses_per_scene == 0 and not benchmark_poses):
        raise ValueError("poses_per_scene must be positive")
    if len(scene_seeds) == 0:
        raise ValueError("scene_seeds is empty")
    cache = None if cache_dir is None else Path(cache_dir)
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
    from tqdm import tqdm

    parts = []
    for seed in tqdm(scene_seeds, desc=description, disable=not progress, unit="scene"):
        path = None if cache is None else _cache_path(cache, seed, poses_per_scene, benchmark_poses)
        part = None if path is None or not path.exists() else _load_cached(path)
        if part is None:
            part = render_scene_samples(seed, poses_per_scene, benchmark_poses)
            if path is not None:
                temporary = path.with_suffix(".tmp.npz")
                np.savez_compressed(
                    temporary, images=part.images, labels=part.labels, scene_seeds=part.scene_seeds
                )
                temporary.replace(path)  # atomic: an interrupted run leaves no partial file
        parts.append(part)
    return SegmentationData.concatenate(parts)
