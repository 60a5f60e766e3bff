"""The process rules that MuJoCo's offscreen GL, torch and process pools impose, in one place.

Four hazards, each met here and nowhere else:

1. **GL backend.** MuJoCo picks its offscreen backend from ``MUJOCO_GL`` when it is first
   imported; without a display tabgrasp defaults it to Mesa's EGL (llvmpipe).
   :func:`configure_gl` is called by :mod:`tabgrasp.sim` before it imports MuJoCo; a value the
   user set is kept.
2. **Model load order.** torchvision imports Triton, whose bundled LLVM crashes the process in
   its static initialisers when Mesa's LLVM (loaded by an llvmpipe render) is already mapped.
   Loaded first, both live side by side. :func:`check_models_before_render` raises a clear
   error instead of the crash; the model loaders call it.
3. **Fork after a render.** A child forked from a process that has opened a GL context
   inherits the context without Mesa's driver threads, and its first render hangs.
   :func:`worker_context` spawns fresh interpreters in such a process and forks otherwise.
4. **Fork after multi-threaded torch.** A child forked after the parent ran torch on several
   OpenMP threads hangs at its first parallel call; with one thread it runs.
   :func:`one_torch_thread_after_fork` installs that rule (``tabgrasp.models`` does on import),
   and :func:`one_torch_thread` is the pool initializer that gives every benchmark worker one
   torch and BLAS thread (the workers share the cores).
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from pathlib import Path

__all__ = [
    "check_models_before_render",
    "configure_gl",
    "has_rendered",
    "note_renderer_made",
    "one_torch_thread",
    "one_torch_thread_after_fork",
    "worker_context",
]

_renderers_made = 0  # MuJoCo renderers made in this process (tabgrasp.sim.render counts them)
_fork_rule_installed = False


def configure_gl(default: str = "egl") -> str:
    """Set ``MUJOCO_GL`` to ``default`` unless the user chose a backend; returns the backend.

    Must run before MuJoCo is imported (it reads the variable once).
    """
    return os.environ.setdefault("MUJOCO_GL", default)


def note_renderer_made() -> None:
    """Count an offscreen renderer made in this process (for :func:`has_rendered`)."""
    global _renderers_made
    _renderers_made += 1


def has_rendered() -> bool:
    """Whether this process has opened an OpenGL context: a renderer made through
    :func:`tabgrasp.sim.render.new_renderer` (as every tabgrasp render is), or an EGL display
    MuJoCo opened. An OSMesa or GLFW context opened some other way is not seen."""
    egl = sys.modules.get("mujoco.egl")
    return _renderers_made > 0 or getattr(egl, "EGL_DISPLAY", None) is not None


def _mesa_llvm_without_triton() -> bool:
    """True if Mesa's LLVM (an offscreen render) is mapped and Triton is not loaded yet."""
    if "triton" in sys.modules or not sys.platform.startswith("linux"):
        return False
    try:
        return "libLLVM" in Path("/proc/self/maps").read_text()
    except OSError:
        return False


def check_models_before_render() -> None:
    """Raise if loading torchvision now would crash the process (see the module's rule 2).

    Raises
    ------
    RuntimeError
        Mesa's LLVM is loaded and Triton is not.
    """
    if _mesa_llvm_without_triton():
        raise RuntimeError(
            "load the models (tabgrasp.perception.load_pulltab_models(), "
            "tabgrasp.models.CableSegmenter.load(), or import tabgrasp.models) before the "
            "first MuJoCo render: importing torchvision after Mesa's LLVM is loaded crashes "
            "the process"
        )


def worker_context():
    """The multiprocessing context for worker pools: spawn once this process has rendered
    (rule 3), fork otherwise where the platform can (fast), else the platform's default."""
    if has_rendered():
        return multiprocessing.get_context("spawn")
    if "fork" in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context()


def one_torch_thread() -> None:
    """Pool initializer: one torch and OpenMP thread in this worker, set before torch starts
    its thread pool."""
    os.environ["OMP_NUM_THREADS"] = "1"
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


def one_torch_thread_after_fork() -> None:
    """Give every child forked from now on one torch thread (rule 4); idempotent."""
    global _fork_rule_installed
    if _fork_rule_installed or not hasattr(os, "register_at_fork"):
        return

    def _in_child() -> None:
        torch = sys.modules.get("torch")
        if torch is not None:
            torch.set_num_threads(1)

    os.register_at_fork(after_in_child=_in_child)
    _fork_rule_installed = True
