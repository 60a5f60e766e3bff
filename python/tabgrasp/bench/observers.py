"""The planner's eyes in the benchmark: the simulator's cable clouds or the perceived ones,
with the simulator's answer to which traced cable is which (for the record only)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..perception.cables import PerceptionConfig, PerceptionObserver, perception_config
from ..perception.pulltab import describe_model
from ..planning.loop import SIMULATOR
from ..sim import SimulatedRobot, random_appearance

__all__ = ["BenchPerceptionObserver", "describe_cable_segmenter", "make_observer", "scan_camera"]


def scan_camera(config: PerceptionConfig):
    """``capture_for(scene)``: the scans' cameras over a simulated scene (the config's rig,
    the appearance drawn from the scene seed when ``randomize_appearance``, the gripper not
    rendered)."""

    def capture_for(scene):
        appearance = None
        if config.randomize_appearance:
            appearance = random_appearance(scene.seed, scene.n_cables)
        return SimulatedRobot(scene, config.rig, appearance, show_gripper=False).capture

    return capture_for


class BenchPerceptionObserver(PerceptionObserver):
    """:class:`~tabgrasp.perception.cables.PerceptionObserver` that also names the simulated
    cable behind a traced one (:meth:`true_cable`)."""

    def true_cable(self, scene, index: int) -> int:
        """The simulated cable most of traced cable ``index``'s points lie on."""
        points = self.perceived(scene).tracing.cables[index].points
        lines = scene.cable_points()
        owner = np.concatenate([np.full(len(line), i) for i, line in enumerate(lines)])
        nearest = cKDTree(np.vstack(lines)).query(points)[1]
        return int(np.bincount(owner[nearest]).argmax())


def make_observer(perception: str | None, segmenter=None):
    """The observer of a perception mode: ``None`` or ``truth`` -> the simulator's clouds;
    ``local``, ``global``, ``local-learned``, ``global-learned`` -> perceived cables."""
    config = perception_config(perception)
    if config is None:
        return SIMULATOR
    if config.masks == "learned" and segmenter is None:
        from ..models import CableSegmenter

        segmenter = CableSegmenter.load()
    return BenchPerceptionObserver(config, scan_camera(config), segmenter)


def describe_cable_segmenter(segmenter, image_size: tuple[int, int] | None = None) -> dict | None:
    """What the learned cable masks came from (class, training command, payload hash,
    runtime); None for the simulator's masks.

    Parameters
    ----------
    segmenter : CableSegmenter or None
    image_size : (int, int), optional
        (H, W) to compile for first, so that ``runtime`` is named even before any image was
        segmented; None: describe it as it is (``runtime`` None if it has not run yet).
    """
    if segmenter is None:
        return None
    if image_size is not None:
        segmenter.compile_for_inference(image_size)
    return describe_model(segmenter)
