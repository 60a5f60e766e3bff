"""CPU inference of the learned networks: ONNX Runtime where installed, else TorchScript.

The pull tab segmenter and key point networks and the cable segmenter run through it once
loaded from weights files (``load``); networks still in training stay in eager mode.

:class:`CompiledForward` stands in for ``network.forward`` at inference. On the first input
of each size (or :meth:`CompiledForward.compile`) it compiles the network for the fastest
runtime it can get, checks that the compiled network gives the eager network's numbers on
a fixed random input of that shape, and keeps it:

* ``"onnxruntime"``: the network exported to ONNX in memory (``torch.onnx.export``, needs
  the ``onnx`` package) and run by ONNX Runtime's CPU provider. About twice as fast as
  TorchScript for one detection on one CPU thread (``benchmarks/bench_pulltab_detection.py``;
  docs/decisions/0015).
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
from typing import Callable

import numpy as np
import torch
from torch import nn

__all__ = [
    "AGREEMENT_TOLERANCE",
    "RUNTIMES",
    "CompiledForward",
    "CompiledModel",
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
Forward = Callable[[torch.Tensor], torch.Tensor]


class RuntimeUnavailable(Exception):
    """The runtime's package is not installed (not an error under ``"auto"``)."""


def spatial_size(size: int | tuple[int, int]) -> tuple[int, int]:
    """(H, W) of ``size``: one int for square inputs, or a pair."""
    height, width = (size, size) if np.isscalar(size) else size
    return int(height), int(width)


def check_runtime(runtime: str) -> str:
    """The runtime name, checked.

    Parameters
    ----------
    runtime : str

    Returns
    -------
    str
        ``runtime`` itself.

    Raises
    ------
    ValueError
        It is not one of :data:`RUNTIMES`.
    """
    if runtime not in RUNTIMES:
        raise ValueError(f"runtime must be one of {RUNTIMES}, got {runtime!r}")
    return runtime


def frozen_for_inference(network: nn.Module, example: torch.Tensor) -> Forward:
    """``network.forward`` traced, frozen and optimised for CPU inference.

    Freezing folds the batch norms into the convolutions and ``optimize_for_inference``
    picks oneDNN kernels: about half the time per call on a batch of two ROIs.

    Parameters
    ----------
    network : torch.nn.Module
    example : (B, C, H, W) float32 tensor
        An input of the size the graph will take.

    Returns
    -------
    callable
        Tensor in, tensor out.

    Raises
    ------
    Exception
        Whatever tracing raises for a network it cannot trace.
    """
    # TorchScript is deprecated in favour of torch.compile, which needs a C++ compiler at
    # run time; until then the warning is noise.
    with warnings.catch_warnings(), torch.inference_mode(False), torch.no_grad():
        warnings.simplefilter("ignore", FutureWarning)
        traced = torch.jit.trace(network.eval(), example, check_trace=False)
        return torch.jit.optimize_for_inference(torch.jit.freeze(traced))


def onnxruntime_for_inference(network: nn.Module, example: torch.Tensor) -> Forward:
    """``network.forward`` as an ONNX Runtime session.

    The session runs on as many threads as torch does when it is made
    (``torch.get_num_threads()``), without spinning between calls; with one thread ONNX
    Runtime starts no thread pool.

    Parameters
    ----------
    network : torch.nn.Module
    example : (B, C, H, W) float32 tensor
        An input of the size the graph will take (any batch size works afterwards).

    Returns
    -------
    callable
        Tensor in, tensor out (float32).

    Raises
    ------
    RuntimeUnavailable
        ``onnxruntime`` or ``onnx`` (which the exporter needs) is not installed.
    Exception
        Whatever the export or the session raises for a network they cannot take.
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
    is compiled on its first call, up to ``max_shapes`` of them; calls of further sizes
    run in eager mode (with one warning). The batch size may change freely. A change of the
    network's weights after compilation (an in-place edit or ``load_state_dict``) is
    noticed at the next call and the graphs are compiled again; a parameter replaced by a
    new tensor object is not.

    Parameters
    ----------
    network : torch.nn.Module
        In evaluation mode.
    runtime : str
        One of :data:`RUNTIMES`. A named runtime that cannot be had falls back as
        ``"auto"`` does, through the runtimes after it, with a warning; see
        :attr:`runtime_used`.
    max_shapes : int
        How many input sizes to compile (each export takes a second or two).

    Attributes
    ----------
    runtime_used : str or None
        The runtime chosen by the latest compilation (None before the first).
    compiled_shapes : list of tuple
        The (C, H, W) sizes compiled so far.
    """

    def __init__(self, network: nn.Module, runtime: str = "auto", max_shapes: int = 4) -> None:
        if isinstance(max_shapes, bool) or int(max_shapes) != max_shapes or max_shapes < 1:
            raise ValueError(f"max_shapes must be a positive integer, got {max_shapes!r}")
        self.network = network
        self.runtime = check_runtime(runtime)
        self.max_shapes = int(max_shapes)
        self.runtime_used: str | None = None
        # (C, H, W) -> the compiled graph and its runtime's name
        self._compiled: dict[tuple[int, ...], tuple[Forward, str]] = {}
        # the tensors themselves: load_state_dict and in-place edits keep them (a module
        # given a new Parameter object would not be noticed)
        self._weights = [*network.parameters(), *network.buffers()]
        self._weights_version = self._current_weights_version()
        self._warned_full = False

    @property
    def compiled_shapes(self) -> list[tuple[int, ...]]:
        return list(self._compiled)

    def _current_weights_version(self) -> int:
        # torch counts in-place writes per tensor: a sum that moves means new weights
        return sum(t._version for t in self._weights)

    def _candidates(self) -> list[str]:
        order = list(_COMPILERS)
        if self.runtime in _COMPILERS:
            return order[order.index(self.runtime) :]
        return [] if self.runtime == "eager" else order

    def compile(self, shape: tuple[int, ...]) -> str:
        """Choose and build the runtime for inputs of one size.

        The check input is random but seeded, so the choice repeats.

        Parameters
        ----------
        shape : tuple of int
            (B, C, H, W) of the inputs to come.

        Returns
        -------
        str
            The runtime chosen (:attr:`runtime_used`).
        """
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
        self._compiled[tuple(shape[1:])] = chosen, name
        self.runtime_used = name
        return name

    def prepare(self, size: int | tuple[int, int], batch: int = 2) -> str:
        """Compile for inputs of one spatial size now, if not yet.

        Parameters
        ----------
        size : int or (int, int)
            H = W of square inputs, or (H, W).
        batch : int
            B of the check input (any batch size works afterwards).

        Returns
        -------
        str
            The runtime chosen for that size.
        """
        first = next(m for m in self.network.modules() if isinstance(m, nn.Conv2d))
        shape = (first.in_channels, *spatial_size(size))
        if shape not in self._compiled:
            return self.compile((batch, *shape))
        return self._compiled[shape][1]

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        """``network(x)``; x: (B, C, H, W) float32."""
        version = self._current_weights_version()
        if version != self._weights_version:  # the weights changed: the graphs are stale
            self._compiled.clear()
            self._weights_version = version
        shape = tuple(x.shape[1:])
        if shape not in self._compiled:
            if len(self._compiled) >= self.max_shapes:
                if not self._warned_full:
                    warnings.warn(
                        f"more than {self.max_shapes} input sizes: the others run in eager mode",
                        stacklevel=2,
                    )
                    self._warned_full = True
                return self.network(x)
            self.compile(tuple(x.shape))
        return self._compiled[shape][0](x)


class CompiledModel:
    """What a model class whose ``network`` runs through :class:`CompiledForward` shares:
    the requested ``runtime`` and :attr:`runtime_used`. Subclasses call
    :meth:`_compile_network` once ``self.network`` is set."""

    #: The ROI side the network reads (None: inputs of the caller's size).
    input_size: int | None = None

    def _compile_network(self, optimize: bool, runtime: str) -> None:
        check_runtime(runtime)  # even when not compiling: a typo fails at once
        self.runtime = runtime if optimize else "eager"  # requested; see runtime_used
        self._forward = CompiledForward(self.network, self.runtime)

    @property
    def runtime_used(self) -> str | None:
        """The inference runtime of the latest compilation (None before the first call)."""
        return self._forward.runtime_used

    def compile_for_inference(self, size: int | tuple[int, int] | None = None) -> str:
        """Compile the network now rather than on the first call; returns the runtime that
        serves the calls.

        Parameters
        ----------
        size : int or (int, int), optional
            Input H = W or (H, W); None: the model's :attr:`input_size`.

        Raises
        ------
        ValueError
            No size given and the model reads inputs of the caller's size (``input_size``
            None).
        """
        size = self.input_size if size is None else size
        if size is None:
            raise ValueError(
                f"{type(self).__name__} reads images of any size: pass the size to compile for"
            )
        return self._forward.prepare(size)
