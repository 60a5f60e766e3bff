"""Weights files: a checked header, then the tensors.

Layout (all of it written by :func:`save_weights`)::

    b"TABGRASP-WEIGHTS\\n"              magic, 17 bytes
    header length                        8 bytes, little-endian unsigned
    header                               UTF-8 JSON (see below)
    payload                              torch.save() of the state dict

The header holds ``format_version``, ``task`` (e.g. ``"cable_seg"``), ``architecture``
(a name in the task's registry), ``input`` (``{"size_multiple", "nominal_size",
"channels", "dtype"}``), ``payload_bytes``, ``payload_sha256``, ``tensors`` (name -> shape)
and free-form ``metadata`` (training settings, held-out scores). :func:`load_weights`
checks every one of these before it unpickles anything (with ``weights_only=True``), so a
wrong file, a truncated download or weights of another network fail with a ValueError that
says which, instead of a pickle error or silently wrong masks.
"""

from __future__ import annotations

import hashlib
import io
import json
import struct
from pathlib import Path
from typing import Any

import torch

__all__ = ["FORMAT_VERSION", "MAGIC", "load_state_strict", "load_weights", "save_weights"]

MAGIC = b"TABGRASP-WEIGHTS\n"
FORMAT_VERSION = 1
_LENGTH = struct.Struct("<Q")
_MAX_HEADER_BYTES = 1 << 20


def save_weights(
    path: str | Path,
    state_dict: dict[str, torch.Tensor],
    *,
    task: str,
    architecture: str,
    input_spec: dict[str, Any],
    metadata: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Write a weights file; returns the header that was written.

    Parameters
    ----------
    path : path
        Destination (parent folders are created).
    state_dict : dict of str to Tensor
        ``network.state_dict()``; stored on the CPU.
    task, architecture : str
        What the tensors are: checked again by :func:`load_weights`.
    input_spec : dict
        What the network expects (e.g. ``{"size_multiple": 32, "nominal_size": [480, 640],
        "channels": "RGB", "dtype": "uint8"}``).
    metadata : dict, optional
        JSON-serialisable extras (training run, scores).
    """
    tensors = {name: t.detach().cpu() for name, t in state_dict.items()}
    buffer = io.BytesIO()
    torch.save(tensors, buffer)
    payload = buffer.getvalue()
    header = {
        "format_version": FORMAT_VERSION,
        "task": task,
        "architecture": architecture,
        "input": input_spec,
        "payload_bytes": len(payload),
        "payload_sha256": hashlib.sha256(payload).hexdigest(),
        "tensors": {name: list(t.shape) for name, t in tensors.items()},
        "metadata": metadata or {},
    }
    encoded = json.dumps(header, sort_keys=True).encode("utf-8")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".tmp")
    with open(temporary, "wb") as file:
        file.write(MAGIC + _LENGTH.pack(len(encoded)) + encoded + payload)
    temporary.replace(path)
    return header


def _read_header(blob: bytes, where: str) -> tuple[dict[str, Any], bytes]:
    if not blob.startswith(MAGIC):
        raise ValueError(
            f"{where} is not a tabgrasp weights file (it does not start with {MAGIC!r})"
        )
    start = len(MAGIC) + _LENGTH.size
    if len(blob) < start:
        raise ValueError(f"{where} is truncated: it ends inside the header length")
    (length,) = _LENGTH.unpack_from(blob, len(MAGIC))
    if length > _MAX_HEADER_BYTES:
        raise ValueError(f"{where} is damaged: header length {length} bytes is implausible")
    if len(blob) < start + length:
        raise ValueError(f"{where} is truncated: it ends inside the {length}-byte header")
    try:
        header = json.loads(blob[start : start + length].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{where} is damaged: its header is not valid JSON ({error})") from None
    return header, blob[start + length :]


def _check_header(header: dict[str, Any], payload: bytes, where: str) -> None:
    version = header.get("format_version")
    if version != FORMAT_VERSION:
        raise ValueError(
            f"{where} has weights format version {version!r}; this tabgrasp reads {FORMAT_VERSION}"
        )
    for key in ("task", "architecture", "payload_bytes", "payload_sha256", "tensors"):
        if key not in header:
            raise ValueError(f"{where} is damaged: its header has no {key!r}")
    expected = int(header["payload_bytes"])
    if len(payload) < expected:
        raise ValueError(f"{where} is truncated: {len(payload)} of {expected} tensor bytes present")
    if len(payload) > expected:
        raise ValueError(f"{where} is damaged: {len(payload) - expected} unexpected trailing bytes")
    if hashlib.sha256(payload).hexdigest() != header["payload_sha256"]:
        raise ValueError(f"{where} is corrupted: the tensor checksum (SHA-256) does not match")


def load_weights(
    path: str | Path,
    *,
    task: str,
    architectures: tuple[str, ...] | None = None,
) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """Read and check a weights file.

    Parameters
    ----------
    path : path
    task : str
        The task the caller loads for; a file of another task is refused.
    architectures : tuple of str, optional
        Architectures the caller can build; a file of another one is refused.

    Returns
    -------
    state_dict : dict of str to Tensor
    header : dict

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        Not a weights file, truncated, corrupted, of another task or architecture, or its
        tensors disagree with its own header.
    """
    path = Path(path)
    where = f"weights file {str(path)!r}"
    header, payload = _read_header(path.read_bytes(), where)
    _check_header(header, payload, where)
    if header["task"] != task:
        raise ValueError(f"{where} holds a {header['task']!r} network, not a {task!r} one")
    if architectures is not None and header["architecture"] not in architectures:
        raise ValueError(
            f"{where} holds architecture {header['architecture']!r}; "
            f"expected one of {sorted(architectures)}"
        )
    try:
        state_dict = torch.load(io.BytesIO(payload), map_location="cpu", weights_only=True)
    except Exception as error:  # the checksum matched, so this is a writer-side problem
        raise ValueError(f"{where}: its tensors cannot be read ({error})") from None
    shapes = {name: list(t.shape) for name, t in state_dict.items()}
    if shapes != header["tensors"]:
        raise ValueError(f"{where} is inconsistent: its tensors differ from its header's list")
    return state_dict, header


def load_state_strict(
    network: torch.nn.Module, state_dict: dict, path: str | Path, architecture: str
) -> None:
    """Load ``state_dict`` into ``network``, every tensor matching.

    Raises
    ------
    ValueError
        The tensors do not fit the architecture the file's header names (torch's own
        message is a RuntimeError that does not say which file).
    """
    try:
        network.load_state_dict(state_dict, strict=True)
    except RuntimeError as error:
        first_line = str(error).splitlines()[0]
        raise ValueError(
            f"weights file {str(path)!r}: its tensors do not fit architecture "
            f"{architecture!r} ({first_line} ...)"
        ) from None
