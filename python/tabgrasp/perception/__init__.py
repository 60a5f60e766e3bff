"""Perception: from calibrated images and masks to cable points (and, later, pull tabs).

It never imports the simulator, so it runs unchanged on a real robot.
"""

from .local import LocalReconstruction, reconstruct_local

__all__ = ["LocalReconstruction", "reconstruct_local"]
