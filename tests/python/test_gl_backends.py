"""Every CLI command that renders or loads a model runs under both offscreen GL backends.

Each command runs at its smallest size in a fresh interpreter (``python -m tabgrasp.cli``)
under ``MUJOCO_GL=egl`` and ``MUJOCO_GL=osmesa``: it must exit with 0 (never a signal: under
OSMesa, Mesa's LLVM is mapped as soon as MuJoCo is imported, and Triton loaded after it
crashed the process; see :mod:`tabgrasp._runtime`, rule 2) and write its outputs. The ten
runs start together in a module fixture, two at a time, and each test reads its result.
"""

from __future__ import annotations

import ctypes.util
import importlib.util
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

# Looked up, not imported: the commands import them in their own interpreters.
_MISSING = [m for m in ("mujoco", "torch", "torchvision") if importlib.util.find_spec(m) is None]
pytestmark = [
    pytest.mark.skipif(bool(_MISSING), reason=f"needs {', '.join(_MISSING)}"),
    pytest.mark.slow,  # ten CLI runs in subprocesses
]

BACKENDS = ("egl", "osmesa")
_AVAILABLE = {"egl": ctypes.util.find_library("EGL"), "osmesa": ctypes.util.find_library("OSMesa")}

# name: (arguments after `tabgrasp`, with {out} the run's folder; outputs under {out})
COMMANDS = {
    "bench-planning": (
        "bench planning --scenes 1 --seed 0 --planner tabgrasp --goals detected "
        "--tabs parametric --workers 1 --quiet --out {out}/run",
        ["run/scenes.jsonl", "run/summary.json", "run/summary.png"],
    ),
    "bench-perception": (
        "bench perception --scenes 1 --seed 0 --masks learned --quiet --out {out}/run",
        ["run/scenes.jsonl", "run/summary.json"],
    ),
    "bench-pulltabs": (
        "bench pulltabs --scenes 1 --seed 0 --max-tabs-per-scene 1 --quiet --out {out}/run",
        ["run/tabs.jsonl", "run/summary.json", "run/detections.png"],
    ),
    "show": ("show --seed 1 --planner tabgrasp --out {out}/scene.png", ["scene.png"]),
    "data-pulltabs": (
        "data pulltabs --n 2 --seed 0 --quiet --out {out}/data",
        ["data/manifest.json", "data/shard_00000.npz"],
    ),
}
CASES = [(backend, name) for backend in BACKENDS for name in COMMANDS]


def _run(backend: str, name: str, root: Path) -> dict:
    out = root / f"{backend}-{name}"
    out.mkdir()
    env = dict(os.environ, MUJOCO_GL=backend, OMP_NUM_THREADS="1")  # two runs, two cores
    env.pop("PYOPENGL_PLATFORM", None)  # MuJoCo sets it from MUJOCO_GL
    args = COMMANDS[name][0].format(out=out).split()
    start = time.perf_counter()
    try:
        result = subprocess.run(
            [sys.executable, "-m", "tabgrasp.cli", *args],
            capture_output=True,
            text=True,
            timeout=300,
            env=env,
        )
        returncode, stderr = result.returncode, result.stderr
    except subprocess.TimeoutExpired as error:
        returncode, stderr = "timeout", str(error.stderr or "")
    return {
        "out": out,
        "returncode": returncode,
        "stderr": stderr,
        "seconds": time.perf_counter() - start,
    }


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("gl_backends")
    cases = [case for case in CASES if _AVAILABLE[case[0]]]
    with ThreadPoolExecutor(max_workers=2) as pool:  # the machine has two cores
        futures = {case: pool.submit(_run, *case, root) for case in cases}
        return {case: future.result() for case, future in futures.items()}


@pytest.mark.parametrize(("backend", "name"), CASES, ids=[f"{b}-{n}" for b, n in CASES])
def test_command_exits_cleanly_and_writes_its_outputs(runs, backend, name):
    if not _AVAILABLE[backend]:
        pytest.skip(f"no lib{'EGL' if backend == 'egl' else 'OSMesa'} on this machine")
    run = runs[(backend, name)]
    code = run["returncode"]
    assert code == 0, (
        f"MUJOCO_GL={backend} tabgrasp {name}: exit {code}"
        f"{' (killed by a signal)' if isinstance(code, int) and code < 0 else ''}\n"
        f"{run['stderr'][-3000:]}"
    )
    assert "Traceback" not in run["stderr"], run["stderr"][-3000:]  # nor one ignored at exit
    for output in COMMANDS[name][1]:
        path = run["out"] / output
        assert path.is_file() and path.stat().st_size > 0, f"{output} missing"
