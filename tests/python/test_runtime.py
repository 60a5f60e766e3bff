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


def test_triton_is_kept_out_once_mesa_llvm_is_mapped_without_it(monkeypatch):
    # Whatever this process has loaded, sys.modules["triton"] is restored afterwards.
    monkeypatch.setitem(sys.modules, "triton", "placeholder")
    monkeypatch.delitem(sys.modules, "triton")
    monkeypatch.setattr(_runtime, "_mesa_llvm_without_triton", lambda: False)
    assert not _runtime.keep_triton_out_after_mesa_llvm() and "triton" not in sys.modules
    monkeypatch.setattr(_runtime, "_mesa_llvm_without_triton", lambda: True)
    _runtime.check_models_before_render()  # no longer refuses: it keeps Triton out
    assert sys.modules["triton"] is None
    with pytest.raises(ImportError):
        import triton  # noqa: F401
    monkeypatch.setattr(_runtime, "_mesa_llvm_without_triton", lambda: False)
    assert _runtime.keep_triton_out_after_mesa_llvm()  # stays out for the process's life


def _child_env(backend: str) -> dict:
    """This environment with ``backend`` as the GL backend. MuJoCo sets PYOPENGL_PLATFORM
    from MUJOCO_GL when it is imported, so a child of a process that has imported it inherits
    the parent's platform, which blocks another backend: it is dropped."""
    env = dict(os.environ, MUJOCO_GL=backend)
    env.pop("PYOPENGL_PLATFORM", None)
    return env


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["egl", "osmesa"])
def test_models_load_after_a_render_under_either_backend(backend):
    # Mesa's LLVM is mapped by the render (EGL) or by importing MuJoCo (OSMesa); Triton
    # loaded after it killed the process with SIGSEGV (tabgrasp._runtime, rule 2).
    pytest.importorskip("torchvision")
    code = (
        "import sys\n"
        "from tabgrasp.sim import gantry_pose, make_scene\n"
        "scene = make_scene(1)\n"
        "scene.render(gantry_pose(scene.keypoints[0, 4], 0.2, (0.0, 0.03)))\n"
        "from tabgrasp.models import CableSegmenter\n"
        "CableSegmenter.load()\n"
        "print('libLLVM' in open('/proc/self/maps').read(), sys.modules['triton'] is None)\n"
        "scene.render(gantry_pose(scene.keypoints[0, 4], 0.2, (0.0, 0.03)))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=240,
        env=_child_env(backend),
    )
    assert result.returncode == 0, f"exit {result.returncode}: {result.stderr[-2000:]}"
    assert result.stdout.split() == ["True", "True"]
    assert "Traceback" not in result.stderr, result.stderr[-2000:]
