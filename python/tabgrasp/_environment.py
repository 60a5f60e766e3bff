"""What a run record says about the machine it ran on.

Torch and OpenCV choose their CPU kernels by the instruction sets they find, so the same seed
on another CPU can differ in the last bits of a float, and a value near a threshold (a
detection's confidence against ``second_look_below``) can fall the other way. Runs that are to
be compared bit for bit must come from the same machine; the record says which it was.
"""

from __future__ import annotations

import importlib.metadata
import platform
import subprocess
import sys
from pathlib import Path

#: The instruction set flags that change which float kernels the libraries pick.
SIMD_FLAGS = ("avx", "avx2", "fma", "avx512f", "avx512_vnni", "avx512_bf16", "amx_tile")


def cpu_description(cpuinfo: str | Path = "/proc/cpuinfo") -> dict:
    """The CPU's model name and which of :data:`SIMD_FLAGS` it has.

    Parameters
    ----------
    cpuinfo : str or Path
        Linux's CPU description; where it cannot be read, ``platform.processor()`` names the
        CPU and the flags are unknown (``None``).

    Returns
    -------
    dict
        ``{"model": str, "simd": list[str] | None}``.
    """
    try:
        text = Path(cpuinfo).read_text()
    except OSError:
        return {"model": platform.processor() or platform.machine(), "simd": None}
    fields: dict[str, str] = {}
    for line in text.splitlines():
        key, sep, value = line.partition(":")
        if sep and key.strip() not in fields:  # the first CPU's entry
            fields[key.strip()] = value.strip()
    model = fields.get("model name", platform.processor() or platform.machine())
    if "flags" not in fields:  # not an x86 entry (ARM says "Features"): unknown, not none
        return {"model": model, "simd": None}
    flags = set(fields["flags"].split())
    return {"model": model, "simd": [flag for flag in SIMD_FLAGS if flag in flags]}


def code_description(source: str | Path | None = None) -> dict:
    """Which code ran: the git commit of the source tree and whether it had local changes.

    Parameters
    ----------
    source : str or Path, optional
        A directory inside the checkout (default: this package's own directory).

    Returns
    -------
    dict
        ``{"commit": str | None, "dirty": bool | None}``; None where the package is not in a
        git checkout (an installed wheel) or git is missing.
    """
    source = Path(__file__).parent if source is None else Path(source)

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(
                ["git", "-C", str(source), *args], capture_output=True, text=True, timeout=10
            )
        except (OSError, subprocess.TimeoutExpired):
            return None
        return done.stdout if done.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    if commit is None:
        return {"commit": None, "dirty": None}
    status = git("status", "--porcelain")  # new, unignored files are changes too
    return {"commit": commit.strip(), "dirty": None if status is None else bool(status.strip())}


def describe_environment(threads: int | None = None) -> dict:
    """Versions and CPU of this run, for a result or weights record.

    Parameters
    ----------
    threads : int, optional
        The torch threads the run used.

    Returns
    -------
    dict
        ``python``, ``machine``, ``cpu`` (see :func:`cpu_description`), ``code`` (see
        :func:`code_description`), ``numpy``, and ``torch`` and ``onnxruntime`` where
        installed, ``threads`` where given.
    """
    import numpy

    environment = {
        "code": code_description(),
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpu": cpu_description(),
        "numpy": numpy.__version__,
    }
    torch = sys.modules.get("torch")
    if torch is not None:  # its own version names the build ("+cpu", "+cu130")
        environment["torch"] = torch.__version__
    else:  # the installed one, without importing torch into a process that needs none
        try:
            environment["torch"] = importlib.metadata.version("torch")
        except importlib.metadata.PackageNotFoundError:
            pass
    onnxruntime = _onnxruntime_version()  # the pull tab networks' runtime where installed
    if onnxruntime is not None:
        environment["onnxruntime"] = onnxruntime
    if threads is not None:
        environment["threads"] = threads
    return environment


def torch_threads() -> int | None:
    """Torch's CPU thread count, or None in a process that has not imported torch (which
    then ran no network)."""
    torch = sys.modules.get("torch")
    return None if torch is None else torch.get_num_threads()


def _onnxruntime_version() -> str | None:
    module = sys.modules.get("onnxruntime")
    if module is not None:
        return module.__version__
    for distribution in ("onnxruntime", "onnxruntime-gpu"):
        try:
            return importlib.metadata.version(distribution)
        except importlib.metadata.PackageNotFoundError:
            continue
    return None
