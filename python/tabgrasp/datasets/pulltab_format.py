"""On-disk format of a pull tab data set: the fields, the shards, the manifest; writing and reading.

Reading needs only numpy (the torch ``Dataset`` is :class:`tabgrasp.datasets.PullTabDataset`);
the data sets are made by :func:`tabgrasp.datasets.generate_pulltab_dataset`.

Format (version 2)
------------------
Version 2 places a solid tab's k3, k4 on its outline (:mod:`tabgrasp.sim.pulltab`); version 1
had them at the corners of an opening no image shows. The arrays are the same; version 1
directories are refused.

A directory with ``manifest.json`` and shards ``shard_00000.npz``, ... (``numpy.savez_compressed``,
up to ``shard_size`` samples each, in generation order). Arrays in a shard, N samples, crop
size S:

==================  ================  ===================================================
name                shape, dtype      meaning
==================  ================  ===================================================
image               (N,S,S,3) uint8   RGB crop
mask                (N,S,S) bool      pixels of this tab (the segmentation target)
keypoints           (N,5,2) float32   k1..k5 projected, crop pixels (u, v)
visible             (N,5) bool        key point not hidden by another object (depth test
                                      at its pixel, 1.5 mm tolerance)
keypoints_world     (N,5,3) float64   k1..k5 in the world (m)
prompt_box          (N,4) float32     first prompt box, crop pixels (u0, v0, u1, v1)
prompt_points       (N,1,2) float32   first prompt point, crop pixels
prompt_labels       (N,1) int8        its label: 0 (background)
crop_offset         (N,2) int32       (u0, v0) of the crop in the image
K                   (N,3,3) float64   intrinsics of the full image (crop: cx - u0, cy - v0)
T_world_camera      (N,4,4) float64   camera pose (OpenCV convention)
hinge               (N,3) float64     the port's hinge (module top front edge centre)
params              (N,12) float64    the tab's parameters, columns ``param_columns``
droop_deg           (N,) float64      hinge tilt of the tab (degrees, down positive)
scene_seed          (N,) int64        the scene
tab_index           (N,) int16        transceiver index in the scene
port                (N,) int16        top-row column of the port
camera_index        (N,) int8         0 left, 1 right camera of the rig
pose_index          (N,) int32        rig pose, counted over the whole data set
centred             (N,) bool         the pose was taken in front of this tab
==================  ================  ===================================================

``manifest.json``: ``format`` ("tabgrasp-pulltabs"), ``version``, ``n_samples``, ``seed``,
``crop_size``, ``image_size`` [width, height], ``rig``, ``generator`` (the
:class:`PullTabDataConfig`), ``keypoint_names``, ``param_columns``, ``fields``, ``shards``
(file and sample count each), ``scene_seeds``, ``counts`` (scenes, poses, views, samples,
loop / solid, centred, rejected candidates), ``failed_scenes`` (scenes whose worker crashed
or timed out: ``scene_index``, ``seed``, ``reason``; none in a run without faults). The same
``n``, ``seed`` and config give the same files (renders are deterministic on one machine);
timings are returned by :func:`generate_pulltab_dataset` and never written.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = [
    "DATASET_FORMAT",
    "DATASET_VERSION",
    "FIELDS",
    "MANIFEST_NAME",
    "ShardWriter",
    "prepare_output",
    "read_manifest",
    "read_shard",
]

DATASET_FORMAT = "tabgrasp-pulltabs"
DATASET_VERSION = 2
MANIFEST_NAME = "manifest.json"
#: A generation in progress: the state after its last written shard (for ``resume``).
PROGRESS_NAME = "progress.json"

# name: (per-sample shape with S for the crop size, dtype, description)
FIELDS: dict[str, tuple[tuple, str, str]] = {
    "image": (("S", "S", 3), "uint8", "RGB crop"),
    "mask": (("S", "S"), "bool", "pixels of this tab"),
    "keypoints": ((5, 2), "float32", "k1..k5, crop pixels (u, v)"),
    "visible": ((5,), "bool", "key point not hidden by another object"),
    "keypoints_world": ((5, 3), "float64", "k1..k5 in the world, m"),
    "prompt_box": ((4,), "float32", "first prompt box, crop pixels (u0, v0, u1, v1)"),
    "prompt_points": ((1, 2), "float32", "first prompt points, crop pixels"),
    "prompt_labels": ((1,), "int8", "prompt point labels (0 background, 1 foreground)"),
    "crop_offset": ((2,), "int32", "(u0, v0) of the crop in the image"),
    "K": ((3, 3), "float64", "intrinsics of the full image"),
    "T_world_camera": ((4, 4), "float64", "camera pose"),
    "hinge": ((3,), "float64", "the port's hinge in the world, m"),
    "params": ((12,), "float64", "tab parameters, columns param_columns"),
    "droop_deg": ((), "float64", "hinge tilt, degrees (down positive)"),
    "scene_seed": ((), "int64", "scene seed"),
    "tab_index": ((), "int16", "transceiver index in the scene"),
    "port": ((), "int16", "top-row column"),
    "camera_index": ((), "int8", "0 left, 1 right"),
    "pose_index": ((), "int32", "rig pose over the data set"),
    "centred": ((), "bool", "the pose was taken in front of this tab"),
}


class ShardWriter:
    """Collects samples and writes them as numbered .npz shards of ``shard_size``."""

    def __init__(self, out: Path, shard_size: int) -> None:
        self.out = out
        self.shard_size = shard_size
        self.pending: list[dict] = []
        self.shards: list[dict] = []
        self.count = 0
        self.tallies = {"loop": 0, "solid": 0, "centred": 0}

    def add(self, sample: dict) -> bool:
        """Collect ``sample``; True when that completed a shard and wrote it."""
        self.pending.append(sample)
        self.count += 1
        self.tallies["loop" if sample["params"][0] == 0 else "solid"] += 1
        self.tallies["centred"] += int(sample["centred"])
        if len(self.pending) == self.shard_size:
            self.flush()
            return True
        return False

    def state(self) -> dict:
        """The written shards and their counts (for a resume; nothing is pending then)."""
        return {"shards": self.shards, "count": self.count, "tallies": self.tallies}

    def restore(self, state: dict) -> None:
        """Go on after the shards of ``state`` (:meth:`state`)."""
        self.shards = [dict(s) for s in state["shards"]]
        self.count = int(state["count"])
        self.tallies = dict(state["tallies"])

    def flush(self) -> None:
        if not self.pending:
            return
        name = f"shard_{len(self.shards):05d}.npz"
        arrays = {
            field: np.stack([np.asarray(s[field], dtype=dtype) for s in self.pending])
            for field, (_, dtype, _) in FIELDS.items()
        }
        np.savez_compressed(self.out / name, **arrays)
        self.shards.append({"file": name, "n_samples": len(self.pending)})
        self.pending = []


def prepare_output(out: object, overwrite: bool, resume: bool = False) -> Path:
    """``out`` as a directory, created if missing, emptied of an old data set if ``overwrite``
    (with ``resume``: kept as it is, for the generation to go on)."""
    try:
        out = Path(out)  # type: ignore[arg-type]
    except TypeError:
        raise ValueError(f"out must be a path, got {out!r}") from None
    if out.exists() and not out.is_dir():
        raise ValueError(f"out exists and is not a directory: {out}")
    out.mkdir(parents=True, exist_ok=True)
    if resume:
        return out
    old = [out / MANIFEST_NAME, out / PROGRESS_NAME, *sorted(out.glob("shard_*.npz"))]
    old = [path for path in old if path.exists()]
    if old and not overwrite:
        raise ValueError(
            f"{out} already holds a data set (pass overwrite=True to replace it, or "
            "resume=True to go on with one whose generation was interrupted)"
        )
    for path in old:  # only our own files: the manifest and the shards
        path.unlink()
    return out


def read_manifest(root: str | Path) -> dict:
    """The manifest of a data set directory, checked for format, version and shards.

    Raises
    ------
    ValueError
        Missing or unreadable manifest, another format or version, missing shards, or
        shard counts that do not add up.
    """
    root = Path(root)
    path = root / MANIFEST_NAME
    if not path.is_file():
        raise ValueError(f"no pull tab data set in {root} ({MANIFEST_NAME} missing)")
    try:
        manifest = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise ValueError(f"unreadable {path}: {error}") from None
    if manifest.get("format") != DATASET_FORMAT:
        raise ValueError(f"{path} is not a {DATASET_FORMAT} manifest")
    if manifest.get("version") != DATASET_VERSION:
        raise ValueError(
            f"{path} has version {manifest.get('version')!r}; this code reads {DATASET_VERSION}"
        )
    shards = manifest.get("shards", [])
    if sum(int(s["n_samples"]) for s in shards) != manifest.get("n_samples"):
        raise ValueError(f"{path}: shard sample counts do not add up to n_samples")
    for shard in shards:
        if not (root / shard["file"]).is_file():
            raise ValueError(f"{root}: shard {shard['file']} is missing")
    return manifest


def read_shard(root: str | Path, name: str, fields: Sequence[str] | None = None) -> dict:
    """Arrays of one shard (all of :data:`FIELDS`, or those named), loaded into memory."""
    path = Path(root) / name
    wanted = list(FIELDS) if fields is None else list(fields)
    unknown = set(wanted) - set(FIELDS)
    if unknown:
        raise ValueError(f"unknown fields {sorted(unknown)}")
    try:
        with np.load(path, allow_pickle=False) as archive:
            return {field: archive[field] for field in wanted}
    except (OSError, KeyError, ValueError) as error:
        raise ValueError(f"unreadable shard {path}: {error}") from None
