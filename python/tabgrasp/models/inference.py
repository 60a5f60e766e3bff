"""CPU inference of the pull tab networks: ONNX Runtime where installed, else TorchScript.

:class:`CompiledForward` stands in for ``network.forward`` at inference. On its first input
it compiles the network for the fastest runtime it can get, checks that the compiled
network gives the eager network's numbers on that input, and keeps it:

* ``"onnxruntime"``: the network exported to ONNX in memory (``torch.onnx.export``, needs
  the ``onnx`` package) and run by ONNX Runtime's CPU provider. On a 2-core AMD EPYC (one
  thread, batches of two 128 px ROIs) it took the segmenter from 12.0 to 4.7 ms a call and
  each key point network from 8.6-10.0 to 2.6-2.9 ms (``benchmarks/RESULTS.md``, section 4).
* ``"torchscript"``: traced, frozen (batch norms folded into the convolutions) and
  ``torch.jit.optimize_for_inference`` (oneDNN kernels); about half eager mode's time.
* ``"eager"``: the network itself.

``"auto"`` (the default) tries them in that order. Compilation is an optimisation only:
a runtime that is missing, fails to export or disagrees with eager mode beyond
:data:`AGREEMENT_TOLERANCE` falls through to the next. The compiled graph keeps the input's
spatial size (the interpolation sizes are baked in); the batch size may change.
"""

from __future__ import annotations

import inspect
import io
import warnings

import numpy as np
import torch
from torch import nn

__all__ = ["AGREEMENT_TOLERANCE", "RUNTIMES", "CompiledForward", "frozen_for_inference"]

RUNTIMES = ("auto", "onnxruntime", "torchscript", "eager")
#: Largest difference from eager mode, relative to the output's largest magnitude, that a
#: compiled network may show on its first input (float32 reorderings give about 1e-6).
AGREEMENT_TOLERANCE = 1e-4
_ONNX_OPSET = 17


def frozen_for_inference(network: nn.Module, example: torch.Tensor):
    """``network.forward`` traced, frozen and optimised for CPU inference (or None).

    Freezing folds the batch norms into the convolutions and ``optimize_for_inference``
    picks oneDNN kernels: about half the time per call on a batch of two ROIs.
    """
    try:
        # TorchScript is deprecated in favour of torch.compile, which needs a C++ compiler at
        # run time; until then the warning is noise and a failure falls back to eager mode.
        with warnings.catch_warnings(), torch.inference_mode(False), torch.no_grad():
            warnings.simplefilter("ignore", FutureWarning)
            traced = torch.jit.trace(network.eval(), example, check_trace=False)
            return torch.jit.optimize_for_inference(torch.jit.freeze(traced))
    except Exception:  # tracing is an optimisation only; eager mode gives the same numbers
        return None


def onnxruntime_for_inference(network: nn.Module, example: torch.Tensor):
    """``network.forward`` as an ONNX Runtime session (tensor in, tensor out), or None.

    The session runs on as many threads as torch does when it is made
    (``torch.get_num_threads()``); with one, ONNX Runtime starts no thread pool, so a
    process that forks workers afterwards is safe.
    """
    try:
        import onnxruntime
    except ImportError:
        return None
    try:
        graph = io.BytesIO()
        # The TorchScript-based exporter needs only the onnx package; torch.export's needs
        # onnxscript as well and has not been checked on these networks.
        exporter = inspect.signature(torch.onnx.export).parameters
        legacy = {"dynamo": False} if "dynamo" in exporter else {}
        with warnings.catch_warnings(), torch.inference_mode(False), torch.no_grad():
            warnings.simplefilter("ignore")
            torch.onnx.export(
                network.eval(),
                (example,),
                graph,
                input_names=["x"],
                output_names=["y"],
                dynamic_axes={"x": {0: "batch"}, "y": {0: "batch"}},
                opset_version=_ONNX_OPSET,
                **legacy,
            )
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = max(1, torch.get_num_threads())
        options.inter_op_num_threads = 1
        session = onnxruntime.InferenceSession(
            graph.getvalue(), options, providers=["CPUExecutionProvider"]
        )
    except Exception:  # the export is an optimisation only; TorchScript or eager is next
        return None

    def forward(x: torch.Tensor) -> torch.Tensor:
        array = np.ascontiguousarray(x.detach().numpy(), dtype=np.float32)
        return torch.from_numpy(session.run(None, {"x": array})[0])

    return forward


_COMPILERS = {"onnxruntime": onnxruntime_for_inference, "torchscript": frozen_for_inference}


def _agrees(compiled, network: nn.Module, example: torch.Tensor) -> bool:
    try:
        with torch.inference_mode():
            got, want = compiled(example), network(example)
    except Exception:
        return False
    if got.shape != want.shape or not torch.isfinite(got).all():
        return False
    scale = max(float(want.abs().max()), 1e-6)
    return float((got - want).abs().max()) <= AGREEMENT_TOLERANCE * scale


class CompiledForward:
    """A network's forward pass, compiled on first use for the fastest runtime available.

    Parameters
    ----------
    network : torch.nn.Module
        In evaluation mode; its weights must not change afterwards (the compiled copy
        would not follow).
    runtime : str
        One of :data:`RUNTIMES`. A named runtime that cannot be had falls back as
        ``"auto"`` does, through the runtimes after it; see :attr:`runtime_used`.

    Attributes
    ----------
    runtime_used : str or None
        The runtime that serves the calls, once the first call has chosen it.
    """

    def __init__(self, network: nn.Module, runtime: str = "auto") -> None:
        if runtime not in RUNTIMES:
            raise ValueError(f"runtime must be one of {RUNTIMES}, got {runtime!r}")
        self.network = network
        self.runtime = runtime
        self.runtime_used: str | None = None
        self._compiled = None

    def _compile(self, example: torch.Tensor) -> None:
        order = list(_COMPILERS)
        if self.runtime in _COMPILERS:
            order = order[order.index(self.runtime) :]
        elif self.runtime == "eager":
            order = []
        for name in order:
            compiled = _COMPILERS[name](self.network, example)
            if compiled is not None and _agrees(compiled, self.network, example):
                self._compiled, self.runtime_used = compiled, name
                return
        self._compiled, self.runtime_used = self.network, "eager"

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        """``network(x)``; x: (B, C, R, R) float32, the first call's C and R."""
        if self._compiled is None:
            self._compile(x)
        return self._compiled(x)
