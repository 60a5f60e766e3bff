"""Learned models of tabgrasp (PyTorch): the cable segmenter, later the pull-tab models.

Needs the optional ``ml`` dependencies (``pip install 'tabgrasp[ml]'``: torch, torchvision);
the rest of tabgrasp imports without them. Training data come from :mod:`.data` (the only
module here that touches the simulator); networks and training loops take arrays.

Example::

    from tabgrasp.models import CableSegmenter
    segmenter = CableSegmenter.load()          # the weights shipped with tabgrasp
    mask = segmenter.predict(view.rgb)         # (H, W) bool
"""

try:
    import torch  # noqa: F401
    import torchvision  # noqa: F401
except ImportError as error:  # pragma: no cover - exercised only without torch
    raise ImportError(
        "tabgrasp.models needs PyTorch and torchvision, which are optional: "
        "pip install 'tabgrasp[ml]' (or pip install torch torchvision)"
    ) from error

from .cable_seg import ARCHITECTURES, SHIPPED_WEIGHTS, CableSegmenter, build_network  # noqa: E402

__all__ = ["ARCHITECTURES", "SHIPPED_WEIGHTS", "CableSegmenter", "build_network"]
