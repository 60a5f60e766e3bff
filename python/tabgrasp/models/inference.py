"""CPU inference of the learned networks: ONNX Runtime where installed, else TorchScript.

The pull tab segmenter and key point networks and the cable segmenter run through it once
loaded from weights files (``load``); networks still in training stay in eager mode.

:class:`CompiledForward` stands in for ``network.forward`` at inference. On the first input
of each size (or :meth:`CompiledForward.compile`) it compiles the network for the fastest
runtime it can get, checks that the compiled network gives the eager network's numbers on
a fixed random input of that shape, and keeps it:

* ``"onnxruntime"``: the network exported to ONNX in memory (``torch.onnx.export``, needs
  the ``onnx`` package) and run by ONNX Runtime's CPU provider. About twice as fast as
  TorchScript for one detection on a 2-core AMD EPYC, one thread
  (``benchmarks/bench_pulltab_detection.py``; ``benchmarks/RESULTS.md``, section 4).
* ``"torchscript"``: traced, frozen (batch norms folded into the convolutions) and
  ``torch.jit.optimize_for_inference`` (oneDNN kernels); about half eager mode's time.
* ``"eager"``: the network itself.

``"auto"`` (the default) tries them in that order. Compilation is an optimisation only:
a runtime that is missing, fails or disagrees with eager mode beyond
:data:`AGREEMENT_TOLERANCE` falls through to the next, with a warning unless the runtime
is simply not installed under ``"auto"``. A compiled graph keeps its input's channels and
spatial size (the interpolation sizes are baked in), so each new size is compiled on its
first call; the batch size may change.
"""

from __future__ import annotations

import inspect
import io
import warnings

import numpy as np
import torch
from torch import nn

__all__ = [
    "AGREEMENT_TOLERANCE",
    "RUNTIMES",
    "CompiledForward",
    "RuntimeUnavailable",
    "check_runtime",
    "frozen_for_inference",
    "onnxruntime_for_inference",
]

RUNTIMES = ("auto", "onnxruntime", "torchscript", "eager")
#: Largest difference from eager mode, relative to the output's largest magnitude, that a
#: compiled network may show on the check input (float32 reorderings give about 1e-6).
AGREEMENT_TOLERANCE = 1e-4
_ONNX_OPSET = 17
_CHECK_SEED = 0


class RuntimeUnavailable(Exception):
    """The runtime's package is not installed (not an error under ``"auto"``)."""


def check_runtime(runtime: str) -> str:
    """``runtime`` if it is one of :data:`RUNTIMES`; else ValueError."""
    if runtime not in RUNTIMES:
        raise ValueError(f"runtime must be one of {RUNTIMES}, got {runtime!r}")
    return runtime


def frozen_for_inference(network: nn.Module, example: torch.Tensor):
    """``network.forward`` traced, frozen and optimised for CPU inference.

    Freezing folds the batch norms into the convolutions and ``optimize_for_inference``
    picks oneDNN kernels: about half the time per call on a batch of two ROIs.
    """
    # TorchScript is deprecated in favour of torch.compile, which needs a C++ compiler at
    # run time; until then the warning is noise.
    with warnings.catch_warnings(), torch.inference_mode(False), torch.no_grad():
        warnings.simplefilter("ignore", FutureWarning)
        traced = torch.jit.trace(network.eval(), example, check_trace=False)
        return torch.jit.optimize_for_inference(torch.jit.freeze(traced))


def onnxruntime_for_inference(network: nn.Module, example: torch.Tensor):
    """``network.forward`` as an ONNX Runtime session (tensor in, tensor out).

    The session runs on as many threads as torch does when it is made
    (``torch.get_num_threads()``), without spinning between calls; with one thread ONNX
    Runtime starts no thread pool.

    Raises
    ------
    RuntimeUnavailable
        ``onnxruntime`` or ``onnx`` (which the exporter needs) is not installed.
    """
    try:
        import onnx  # noqa: F401
        import onnxruntime
    except ImportError as error:
        raise RuntimeUnavailable(str(error)) from error
    graph = io.BytesIO()
    # The TorchScript-based exporter needs only the onnx package; torch.export's needs
    # onnxscript as well and has not been checked on these networks.
    exporter = inspect.signature(torch.onnx.export).parameters
    legacy = {"dynamo": False} if "dynamo" in exporter else {}
    with warnings.catch_warnings(), torch.inference_mode(False), torch.no_grad():
        warnings.simplefilter("ignore")  # the legacy exporter's deprecation notices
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
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    session = onnxruntime.InferenceSession(
        graph.getvalue(), options, providers=["CPUExecutionProvider"]
    )

    def forward(x: torch.Tensor) -> torch.Tensor:
        array = np.ascontiguousarray(x.detach().numpy(), dtype=np.float32)
        return torch.from_numpy(session.run(None, {"x": array})[0])

    return forward


_COMPILERS = {"onnxruntime": onnxruntime_for_inference, "torchscript": frozen_for_inference}


def _disagreement(compiled, network: nn.Module, example: torch.Tensor) -> str | None:
    """Why ``compiled`` cannot stand in for ``network`` on ``example`` (None: it can)."""
    with torch.inference_mode():
        got, want = compiled(example), network(example)
    if got.shape != want.shape:
        return f"output shape {tuple(got.shape)} instead of {tuple(want.shape)}"
    if not torch.isfinite(got).all():
        return "non-finite outputs"
    scale = max(float(want.abs().max()), 1e-6)
    difference = float((got - want).abs().max()) / scale
    if difference > AGREEMENT_TOLERANCE:
        return f"outputs off eager mode's by {difference:.1e} of their scale"
    return None


class CompiledForward:
    """A network's forward pass, compiled on first use for the fastest runtime available.

    A compiled graph keeps its input's channels and spatial size, so each new (C, H, W)
    is compiled on its first call, up to :attr:`max_shapes` of them; calls of further
    shapes run in eager mode. The batch size may change freely.

    Parameters
    ----------
    network : torch.nn.Module
        In evaluation mode; its weights must not change afterwards (the compiled copy
        would not follow).
    runtime : str
        One of :data:`RUNTIMES`. A named runtime that cannot be had falls back as
        ``"auto"`` does, through the runtimes after it, with a warning; see
        :attr:`runtime_used`.
    max_shapes : int
        How many input shapes to compile (each export takes a second or two).

    Attributes
    ----------
    runtime_used : str or None
        The runtime chosen by the latest compilation (None before the first).
    """

    def __init__(self, network: nn.Module, runtime: str = "auto", max_shapes: int = 4) -> None:
        if isinstance(max_shapes, bool) or int(max_shapes) != max_shapes or max_shapes < 1:
            raise ValueError(f"max_shapes must be a positive integer, got {max_shapes!r}")
        self.network = network
        self.runtime = check_runtime(runtime)
        self.max_shapes = int(max_shapes)
        self.runtime_used: str | None = None
        self._compiled: dict[tuple[int, ...], object] = {}

    def _candidates(self) -> list[str]:
        order = list(_COMPILERS)
        if self.runtime in _COMPILERS:
            return order[order.index(self.runtime) :]
        return [] if self.runtime == "eager" else order

    def compile(self, shape: tuple[int, ...]) -> str:
        """Choose and build the runtime for inputs of ``shape`` (B, C, H, W); returns its
        name. The check input is fixed (seeded), so the choice repeats."""
        generator = torch.Generator().manual_seed(_CHECK_SEED)
        example = torch.rand((max(1, shape[0]), *shape[1:]), generator=generator)
        chosen, name = self.network, "eager"
        for candidate in self._candidates():
            try:
                compiled = _COMPILERS[candidate](self.network, example)
                reason = _disagreement(compiled, self.network, example)
            except RuntimeUnavailable as error:
                if self.runtime != "auto":
                    warnings.warn(f"{candidate} is not available ({error})", stacklevel=2)
                continue
            except Exception as error:  # an optimisation only: the next runtime serves
                reason = f"{type(error).__name__}: {error}"
            if reason is None:
                chosen, name = compiled, candidate
                break
            warnings.warn(f"{candidate} not used for this network: {reason}", stacklevel=2)
        self._compiled[tuple(shape[1:])] = chosen
        self.runtime_used = name
        return name

    def prepare(self, size: int, batch: int = 2) -> str:
        """The runtime for (batch, C, size, size) inputs, compiled now if not yet (C: the
        network's first convolution's input channels); returns its name."""
        if self.runtime_used is None:
            first = next(m for m in self.network.modules() if isinstance(m, nn.Conv2d))
            self.compile((batch, first.in_channels, size, size))
        return self.runtime_used

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        """``network(x)``; x: (B, C, H, W) float32."""
        compiled = self._compiled.get(tuple(x.shape[1:]))
        if compiled is None:
            if len(self._compiled) >= self.max_shapes:
                return self.network(x)
            self.compile(tuple(x.shape))
            compiled = self._compiled[tuple(x.shape[1:])]
        return compiled(x)
