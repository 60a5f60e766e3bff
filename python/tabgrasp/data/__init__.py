"""Synthetic data sets rendered from the simulator, and their loaders.

* :func:`generate_pulltab_dataset` / ``tabgrasp data pulltabs``: pull tab crops with key
  points, masks, prompts and cameras (format in :mod:`tabgrasp.data.pulltabs`).
* :class:`PullTabDataset`: the torch ``Dataset`` over such a directory, with augmentation
  (:mod:`tabgrasp.data.dataset`; the only module here that imports torch, on first use).
"""

from __future__ import annotations

from .pulltabs import (
    PullTabDataConfig,
    generate_pulltab_dataset,
    read_manifest,
    read_shard,
    training_scene_seed,
)

__all__ = [
    "Augmentation",
    "PullTabDataConfig",
    "PullTabDataset",
    "generate_pulltab_dataset",
    "read_manifest",
    "read_shard",
    "training_scene_seed",
]


def __getattr__(name: str):
    # torch is imported only when the Dataset is asked for.
    if name in ("PullTabDataset", "Augmentation"):
        from . import dataset

        return getattr(dataset, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
