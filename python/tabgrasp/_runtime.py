"""The process rules that MuJoCo's offscreen GL, torch and process pools impose, in one place.

Four hazards, each met here and nowhere else:

1. **GL backend.** MuJoCo picks its offscreen backend from ``MUJOCO_GL`` when it is first
   imported; without a display tabgrasp defaults it to Mesa's EGL (llvmpipe).
   :func:`configure_gl` is called by :mod:`tabgrasp.sim` before it imports MuJoCo; a value the
   user set is kept.
2. **Triton after Mesa's LLVM.** torchvision imports torch._dynamo, which imports Triton;
   Triton's ``libtriton.so`` carries its own LLVM, and its static initialisers
   (``_GLOBAL__sub_I_PassBuilder.cpp``) free a bad pointer, a SIGSEGV with nothing printed,
   when Mesa's ``libLLVM`` is already mapped. Mesa maps it when MuJoCo is imported under
   ``MUJOCO_GL=osmesa`` (libOSMesa links it) and at the first render under EGL (llvmpipe).
   Triton loaded first, both live side by side. :func:`keep_triton_out_after_mesa_llvm`
   marks Triton unimportable in a process that has mapped Mesa's LLVM without it, so torch
   runs as on a machine without Triton (which compiles GPU kernels for ``torch.compile``;
   tabgrasp never uses it) and ``import triton`` raises ImportError instead of the crash.
   :mod:`tabgrasp.sim.render` calls it once MuJoCo is imported and after each renderer it
   makes, :mod:`tabgrasp.models` before it imports torch: models load before or after
   renders, under either backend.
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
    "keep_triton_out_after_mesa_llvm",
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
    """True if Mesa's LLVM (libOSMesa, or an llvmpipe render) is mapped and Triton is not
    loaded yet."""
    if "triton" in sys.modules or not sys.platform.startswith("linux"):
        return False
    try:
        return "libLLVM" in Path("/proc/self/maps").read_text()
    except OSError:
        return False


def keep_triton_out_after_mesa_llvm() -> bool:
    """Make ``import triton`` raise ImportError, not crash, once Mesa's LLVM is mapped (rule 2).

    Where Mesa's LLVM is mapped and Triton is not loaded, ``sys.modules["triton"]`` is set to
    None for the rest of the process: torch and torchvision then see no Triton. Elsewhere
    nothing changes. Idempotent; cheap (one read of ``/proc/self/maps``).

    Returns
    -------
    bool
        Whether Triton is kept out of this process.
    """
    if sys.modules.get("triton", ...) is None:
        return True
    if _mesa_llvm_without_triton():
        sys.modules["triton"] = None
        return True
    return False


def check_models_before_render() -> None:
    """Make loading the models safe now (rule 2); the model loaders call it.

    Kept by that name for its callers: models load before or after a render, and this
    only calls :func:`keep_triton_out_after_mesa_llvm`.
    """
    keep_triton_out_after_mesa_llvm()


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
