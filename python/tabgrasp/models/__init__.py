"""Learned models of tabgrasp (PyTorch): the cable segmenter and the pull tab models.

Needs the optional ``ml`` dependencies (``pip install 'tabgrasp[ml]'``: torch, torchvision);
the rest of tabgrasp imports without them. Networks, inference runtimes and weights only:
the training loops are :mod:`tabgrasp.training`, their data :mod:`tabgrasp.datasets`.

Example::

    from tabgrasp.models import CableSegmenter
    segmenter = CableSegmenter.load()          # the weights shipped with tabgrasp
    mask = segmenter.predict(view.rgb)         # (H, W) bool

A process forked after this package is imported starts with one torch thread
(``torch.set_num_threads(1)``): with more, a child forked after the parent ran torch on
several threads hangs at its first network call. Set more threads in the child if needed.

Pull tabs (:mod:`.pulltab_seg`, :mod:`.keypoints`, trained by
:mod:`tabgrasp.training.pulltab_runs` on :mod:`tabgrasp.datasets`' synthetic tabs;
:func:`tabgrasp.perception.detect_pulltab` joins them)::

    from tabgrasp.models import KeypointEnsemble, PullTabSegmenter
    mask = PullTabSegmenter.load().segment(crop, box, points, labels)   # SAM's interface
    keypoints, spread = KeypointEnsemble.load().predict(crops, masks, boxes)  # the shipped pair
"""

from .._runtime import keep_triton_out_after_mesa_llvm

keep_triton_out_after_mesa_llvm()  # before torchvision imports Triton (tabgrasp._runtime, 2)

try:
    import torch  # noqa: F401,E402
    import torchvision  # noqa: F401,E402
except ImportError as error:  # pragma: no cover - exercised only without torch
    raise ImportError(
        "tabgrasp.models needs PyTorch and torchvision, which are optional: "
        "pip install 'tabgrasp[ml]' (or pip install torch torchvision)"
    ) from error

from .._runtime import one_torch_thread_after_fork  # noqa: E402

one_torch_thread_after_fork()  # tabgrasp._runtime, rule 4

from .cable_seg import ARCHITECTURES, SHIPPED_WEIGHTS, CableSegmenter, build_network  # noqa: E402
from .keypoints import (  # noqa: E402
    SHIPPED_KEYPOINT_ENSEMBLE,
    SHIPPED_KEYPOINT_WEIGHTS,
    KeypointDetector,
    KeypointEnsemble,
)
from .pulltab_seg import SHIPPED_SEGMENTER_WEIGHTS, PullTabSegmenter  # noqa: E402

__all__ = [
    "ARCHITECTURES",
    "SHIPPED_KEYPOINT_ENSEMBLE",
    "SHIPPED_KEYPOINT_WEIGHTS",
    "SHIPPED_SEGMENTER_WEIGHTS",
    "SHIPPED_WEIGHTS",
    "CableSegmenter",
    "KeypointDetector",
    "KeypointEnsemble",
    "PullTabSegmenter",
    "build_network",
]
