"""tabgrasp._runtime: the process rules of offscreen GL, torch and worker pools.

Each rule that depends on the process's history (a render, torch's thread pool, a fork) is
checked in a fresh interpreter.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tabgrasp import _runtime


def _run(code: str) -> list[str]:
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=240
    )
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout.split()


def test_worker_pools_fork_until_the_process_renders_then_spawn():
    code = (
        "import multiprocessing\n"
        "from tabgrasp._runtime import has_rendered, worker_context\n"
        "from tabgrasp.sim import gantry_pose, make_scene\n"
        "forks = 'fork' in multiprocessing.get_all_start_methods()\n"
        "scene = make_scene(1)\n"  # building a scene opens no GL context
        "print(has_rendered(), worker_context().get_start_method() == ('fork' if forks else "
        "multiprocessing.get_start_method()))\n"
        "scene.render(gantry_pose(scene.keypoints[0, 4], 0.2, (0.0, 0.03)))\n"
        "print(has_rendered(), worker_context().get_start_method())\n"
    )
    assert _run(code) == ["False", "True", "True", "spawn"]


def test_one_torch_thread_gives_this_process_and_forked_children_one_thread():
    pytest.importorskip("torch")
    code = (
        "import multiprocessing, os, sys\n"
        "from tabgrasp._runtime import one_torch_thread, one_torch_thread_after_fork\n"
        "one_torch_thread()\n"  # before torch: the variable alone, torch not imported
        "print(os.environ['OMP_NUM_THREADS'], 'torch' in sys.modules)\n"
        "import torch\n"
        "torch.set_num_threads(3)\n"
        "one_torch_thread()\n"
        "print(torch.get_num_threads())\n"
        "torch.set_num_threads(3)\n"
        "one_torch_thread_after_fork(); one_torch_thread_after_fork()\n"  # idempotent
        "def threads(_):\n    return torch.get_num_threads()\n"
        "if 'fork' in multiprocessing.get_all_start_methods():\n"
        "    with multiprocessing.get_context('fork').Pool(1) as pool:\n"
        "        print(pool.map(threads, [0])[0], torch.get_num_threads())\n"
        "else:\n    print(1, 3)\n"
    )
    assert _run(code) == ["1", "False", "1", "1", "3"]


def test_the_gl_backend_the_user_chose_is_kept(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    assert _runtime.configure_gl("egl") == "egl" and os.environ["MUJOCO_GL"] == "egl"
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert _runtime.configure_gl("egl") == "osmesa" and os.environ["MUJOCO_GL"] == "osmesa"


def test_loading_models_where_it_would_crash_is_refused(monkeypatch):
    monkeypatch.setattr(_runtime, "_mesa_llvm_without_triton", lambda: True)
    with pytest.raises(RuntimeError, match="before the first MuJoCo render"):
        _runtime.check_models_before_render()
    monkeypatch.setattr(_runtime, "_mesa_llvm_without_triton", lambda: False)
    _runtime.check_models_before_render()
