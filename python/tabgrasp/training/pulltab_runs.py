"""A whole pull tab training run: data sets, training, held-out scores, record, weights.

``tabgrasp train keypoints`` (:func:`train_keypoint_model`) and ``tabgrasp train pulltab-seg``
(:func:`train_pulltab_segmenter`) read two data sets written by
:func:`tabgrasp.datasets.generate_pulltab_dataset` (generated into a cache directory when
missing): a training set (``n`` samples, seed ``S``) and a held-out set (``n_heldout``
samples, seed ``S + 1``: other scenes). Batches: :mod:`.pulltab_data`; the loop:
:mod:`.pulltab_fit`; scores: :mod:`.pulltab_eval`.
"""

from __future__ import annotations

import functools
import json
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from .._environment import describe_environment
from ..datasets.pulltab_format import DATASET_VERSION
from ..models.keypoints import KeypointDetector
from ..models.pulltab_nets import (
    build_keypoint_network,
    build_segmenter_network,
)
from ..models.pulltab_seg import PullTabSegmenter
from .common import deterministic_torch
from .config import SEGMENTER_DEFAULTS, PullTabTrainConfig
from .pulltab_data import PullTabArrays, default_data_dir, ensure_dataset
from .pulltab_eval import evaluate_keypoints, evaluate_segmenter
from .pulltab_fit import fit_keypoints, fit_segmenter

__all__ = ["default_data_dirs", "train_keypoint_model", "train_pulltab_segmenter"]


def default_data_dirs(n_samples: int, n_heldout: int, seed: int) -> tuple[Path, Path]:
    """Training and held-out data set directories under :func:`default_data_dir`.

    The names carry the data set format version, so that a cache written by an older
    version is left alone and a new data set is generated beside it.
    """
    base, version = default_data_dir(), f"v{DATASET_VERSION}"
    return (
        base / f"train_n{n_samples}_s{seed}_{version}",
        base / f"heldout_n{n_heldout}_s{seed + 1}_{version}",
    )


def _load_data(seed: int, config: PullTabTrainConfig, data_dir, heldout_dir, progress):
    default_train, default_heldout = default_data_dirs(config.n_samples, config.n_heldout, seed)
    data_dir = Path(data_dir) if data_dir else default_train
    heldout_dir = Path(heldout_dir) if heldout_dir else default_heldout
    ensure_dataset(data_dir, config.n_samples, seed, progress)
    ensure_dataset(heldout_dir, config.n_heldout, seed + 1, progress)
    return PullTabArrays.load(data_dir), PullTabArrays.load(heldout_dir), data_dir, heldout_dir


def _data_record(data: PullTabArrays, heldout: PullTabArrays, data_dir, heldout_dir) -> dict:
    return {
        "train": {
            "dir": str(data_dir),
            "seed": data.manifest["seed"],
            "samples": len(data),
            "centred": int(data.centred.sum()),
            "scene_seeds": data.manifest["scene_seeds"],
        },
        "heldout": {
            "dir": str(heldout_dir),
            "seed": heldout.manifest["seed"],
            "samples": len(heldout),
            "scene_seeds": heldout.manifest["scene_seeds"],
        },
    }


def _check_seed(seed: object) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    return int(seed)


def train_keypoint_model(
    seed: int = 0,
    config: PullTabTrainConfig | None = None,
    out: str | Path = "results/pulltab_models/pulltab_keypoints.pt",
    data_dir: str | Path | None = None,
    heldout_dir: str | Path | None = None,
    progress: bool = True,
    checkpoint: str | Path | None = None,
    stop_after_s: float | None = None,
) -> dict:
    """Generate (if needed) the data, train the key point network, score it, write weights.

    Parameters
    ----------
    seed : int
        Data set seed (held-out: ``seed + 1``), initialisation and batch draws.
    config : PullTabTrainConfig, optional
    out : path
        Weights file; the JSON record goes next to it (suffix ``.json``).
    data_dir, heldout_dir : path, optional
        Data set directories (default: under :func:`default_data_dir`).
    progress : bool
    checkpoint, stop_after_s : optional
        Resume from / write the run's state, stop after some seconds: see
        :func:`fit_keypoints`. A stopped run writes no weights.

    Returns
    -------
    dict
        The record: command, config, data, timings, curve, held-out errors (px); a stopped
        run's is only ``paused``, ``steps_done`` and ``checkpoint``.
    """
    config = PullTabTrainConfig() if config is None else config
    if not config.is_keypoints:
        raise ValueError(f"{config.architecture!r} is not a key point architecture")
    segmenter = PullTabSegmenter.load(config.segmenter_weights)
    return _train(
        "keypoints",
        seed,
        config,
        out,
        data_dir,
        heldout_dir,
        progress,
        build=build_keypoint_network,
        fit=functools.partial(
            fit_keypoints, segmenter=segmenter if config.segmenter_mask_fraction > 0 else None
        ),
        wrap=KeypointDetector,
        evaluate=functools.partial(evaluate_keypoints, segmenter=segmenter),
        extra={"segmenter": _weights_identity(segmenter)},
        checkpoint=checkpoint,
        stop_after_s=stop_after_s,
    )


def _weights_identity(model) -> dict:
    """Enough of a weights header to tell which file a run used."""
    header = model.header
    return {
        "architecture": header.get("architecture"),
        "payload_sha256": header.get("payload_sha256"),
        "command": header.get("metadata", {}).get("command"),
    }


def train_pulltab_segmenter(
    seed: int = 0,
    config: PullTabTrainConfig | None = None,
    out: str | Path = "results/pulltab_models/pulltab_seg.pt",
    data_dir: str | Path | None = None,
    heldout_dir: str | Path | None = None,
    progress: bool = True,
    checkpoint: str | Path | None = None,
    stop_after_s: float | None = None,
) -> dict:
    """Like :func:`train_keypoint_model`, for the promptable tab segmenter (IoU scores)."""
    config = PullTabTrainConfig(**SEGMENTER_DEFAULTS) if config is None else config
    if config.is_keypoints:
        raise ValueError(f"{config.architecture!r} is not a segmenter architecture")
    return _train(
        "pulltab-seg",
        seed,
        config,
        out,
        data_dir,
        heldout_dir,
        progress,
        build=build_segmenter_network,
        fit=fit_segmenter,
        wrap=PullTabSegmenter,
        evaluate=evaluate_segmenter,
        checkpoint=checkpoint,
        stop_after_s=stop_after_s,
    )


def _train(
    command: str,
    seed: int,
    config: PullTabTrainConfig,
    out,
    data_dir,
    heldout_dir,
    progress: bool,
    *,
    build,
    fit,
    wrap,
    evaluate,
    extra: dict | None = None,
    checkpoint: str | Path | None = None,
    stop_after_s: float | None = None,
) -> dict:
    """The run both entry points share: data, training, held-out scores, record, weights.

    ``build(architecture)`` makes the network, ``fit(network, data, config, seed, heldout,
    progress)`` trains it, ``wrap(network, architecture)`` makes the model that ``evaluate``
    scores and that is written to ``out``; ``command`` names the CLI subcommand.
    """
    seed = _check_seed(seed)
    base = _base_model(wrap, config)  # before the data: a wrong file fails at once
    # the file a path names can change between a stop and the resume: know it by its hash
    init = {} if base is None else {"init_weights": _weights_identity(base)}
    started = time.perf_counter()
    data, heldout, data_dir, heldout_dir = _load_data(seed, config, data_dir, heldout_dir, progress)
    data_seconds = time.perf_counter() - started
    with deterministic_torch(config.threads):
        torch.manual_seed(seed)
        network = build(config.architecture)
        if base is not None:
            network.load_state_dict(base.network.state_dict())
        history = fit(
            network,
            data,
            config,
            seed,
            heldout,
            progress,
            checkpoint=checkpoint,
            stop_after_s=stop_after_s,
            run_identity=init,
        )
        if history["paused"]:
            return {
                "paused": True,
                "steps_done": history["steps_done"],
                "checkpoint": str(checkpoint),
            }
        model = wrap(network, config.architecture)
        evaluation_start = time.perf_counter()
        scores = evaluate(model, heldout)
        evaluation_seconds = time.perf_counter() - evaluation_start
    line = (
        f"tabgrasp train {command} --seed {seed} --architecture {config.architecture} "
        f"--n {config.n_samples} --steps {config.steps}"
    )
    if config.learning_rate != PullTabTrainConfig.learning_rate:
        line += f" --learning-rate {config.learning_rate}"
    if config.init_weights is not None:
        line += f" --init-weights {config.init_weights}"
    if config.is_keypoints:  # the masks it read are part of what made it
        line += f" --segmenter-masks {config.segmenter_mask_fraction}"
        if config.segmenter_weights is not None:
            line += f" --segmenter-weights {config.segmenter_weights}"
    record = {
        "command": f"{line} --out {out}",
        "seed": seed,
        "config": asdict(config),
        "parameters": sum(p.numel() for p in network.parameters()),
        "data": _data_record(data, heldout, data_dir, heldout_dir),
        "heldout": scores,
        "seconds": {
            "data": data_seconds,
            "training": history["seconds"],
            "training_cpu": history["cpu_seconds"],
            "evaluation": evaluation_seconds,
            "total": time.perf_counter() - started,
        },
        "curve": history["curve"],
        "heldout_curve": history["heldout_curve"],
        "environment": describe_environment(config.threads),
        **init,
        **(extra or {}),
    }
    _write(model, out, record)
    return record


def _base_model(wrap, config: PullTabTrainConfig):
    """The model of ``config.init_weights`` (None without), checked against the architecture.

    ``wrap`` is the model class (:class:`KeypointDetector` or :class:`PullTabSegmenter`);
    its loader refuses a file of the other task with a ``ValueError``.
    """
    if config.init_weights is None:
        return None
    base = wrap.load(config.init_weights)
    if base.architecture != config.architecture:
        raise ValueError(
            f"init weights {config.init_weights} are a {base.architecture!r} network, "
            f"not {config.architecture!r}: pass --architecture {base.architecture}"
        )
    return base


def _write(model, out: str | Path, record: dict) -> None:
    out = Path(out)
    metadata = {k: record[k] for k in ("command", "seed", "config", "heldout")}
    metadata["train_scene_seeds"] = record["data"]["train"]["scene_seeds"]
    metadata["heldout_scene_seeds"] = record["data"]["heldout"]["scene_seeds"]
    model.save(out, metadata=metadata)
    out.with_suffix(".json").write_text(json.dumps(record, indent=1) + "\n")
