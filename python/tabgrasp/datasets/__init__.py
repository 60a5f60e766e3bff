"""Synthetic data sets rendered from the simulator, and their loaders.

* :func:`generate_pulltab_dataset` / ``tabgrasp data pulltabs``: pull tab crops with key
  points, masks, prompts and cameras (:mod:`.pulltabs`; the files:
  :mod:`.pulltab_format`, read with numpy only).
* :class:`PullTabDataset`: the torch ``Dataset`` over such a directory, with augmentation
  (:mod:`.pulltab_dataset`; the only module here that imports torch, on first use).
* :mod:`.cables`: the cable segmentation data (gantry renders of random scenes, cached).

The simulator is imported only when a data set is rendered.
"""

from __future__ import annotations

from .pulltab_format import read_manifest, read_shard
from .pulltabs import PullTabDataConfig, generate_pulltab_dataset, training_scene_seed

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
        from . import pulltab_dataset

        return getattr(pulltab_dataset, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
