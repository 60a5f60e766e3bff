"""Stopping and resuming a training run (``--checkpoint PATH --stop-after-minutes M``).

A run longer than the time at hand writes its state (network, optimiser, schedule, curves,
time spent) to the checkpoint every ``CHECKPOINT_EVERY`` steps and when the time is up, and
the same command run again resumes from it. Since every batch is keyed by (seed, step), the
resumed run ends with the weights of one that never stopped. A checkpoint written with other
settings is refused, not overwritten.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch

__all__ = [
    "CHECKPOINT_EVERY",
    "CHECKPOINT_FORMAT",
    "Progress",
    "load_checkpoint",
    "save_checkpoint",
]

CHECKPOINT_FORMAT = "tabgrasp-pulltab-train-checkpoint-1"
CHECKPOINT_EVERY = 250  # steps between checkpoints (a few minutes of a 2-core run)


@dataclass
class Progress:
    """Where a training run stands: what a checkpoint keeps besides the tensors' states."""

    step: int = 0
    losses: list = field(default_factory=list)  # the last log_every (the curve's next mean)
    curve: list = field(default_factory=list)
    heldout_curve: list = field(default_factory=list)
    seconds: float = 0.0  # of the calls before this one
    cpu_seconds: float = 0.0


def save_checkpoint(
    path: Path, modules: dict, progress: Progress, config, seed: int, identity: dict
) -> None:
    """Write atomically (a temporary file renamed), so an interruption loses nothing."""
    payload = {
        "format": CHECKPOINT_FORMAT,
        "config": asdict(config),
        "seed": seed,
        "identity": identity,
        "progress": asdict(progress),
        **{name: module.state_dict() for name, module in modules.items()},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".tmp")
    torch.save(payload, temporary)
    os.replace(temporary, path)


def load_checkpoint(path: Path, modules: dict, config, seed: int, identity: dict) -> Progress:
    """The run's state from ``path``, after checking it is this run's (config, seed and the
    ``identity`` of its inputs; a checkpoint written before identities were kept has none)."""
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # truncated or not a torch file: say which file
        raise ValueError(f"checkpoint {path} cannot be read ({error})") from error
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path} is not a pull tab training checkpoint")
    same = payload["config"] == asdict(config) and payload["seed"] == seed
    if not same or payload.get("identity", {}) != identity:
        raise ValueError(
            f"checkpoint {path} was written by another run (its config, seed or initial "
            "weights differ): "
            "resume with the same settings, or give another checkpoint path"
        )
    for name, module in modules.items():
        module.load_state_dict(payload[name])
    return Progress(**payload["progress"])
