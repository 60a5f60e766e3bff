"""The pull tab benchmark's settings (:class:`PullTabBenchConfig`) and its truth segmenter
(``masks="truth"``: the simulator's tab masks in place of the network's)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..perception.pulltab import DetectionConfig
from ..perception.pulltab.look import LookConfig
from ..sim import StereoRig

__all__ = ["PullTabBenchConfig", "TruthSegmenter"]


@dataclass(frozen=True)
class PullTabBenchConfig:
    """How the benchmark looks at the tabs.

    Attributes
    ----------
    distance : float
        Working distance of the rig from the nominal tip, m.
    height : float
        Rig above the nominal tip, m (the rig looks straight in; from above it sees the
        tab's upper face).
    extra_heights : tuple of float
        More rig poses at the same distance and these heights (m); each pose's stereo pair is
        detected on its own and merged with the first (4 views for one extra pose): a
        vertical baseline next to the rig's horizontal one, at the cost of one more render
        and detection.
    second_look_below : float or None
        Take the ``extra_heights`` poses only when the first pose's detection is unsure: no
        tab, or a confidence of k1, k2 or k5 below this (None: always take them).
    masks : str
        ``"learned"`` (the segmenter) or ``"truth"`` (the simulator's tab mask as the
        segmentation: isolates the key point error).
    max_tabs_per_scene : int or None
        Look at only the first tabs of each scene (None: all; for quick checks).
    ports : str
        ``"all"`` (every tab of each scene) or ``"target"`` (only the scene's target tab, the
        one the planning loop reaches for: the protocol routes neighbouring cables over it,
        so it is seen worse than the average tab). A target is seen exactly as in the
        ``"all"`` run of the same seed (the same appearance), so the two pair up tab by tab.
    flip_average : bool
        The key point model averages each crop with its mirror image (the shipped default;
        False halves its work).
    detection : DetectionConfig
    rig : StereoRig
    """

    distance: float = 0.2
    height: float = 0.03
    extra_heights: tuple[float, ...] = ()
    second_look_below: float | None = None
    masks: str = "learned"
    max_tabs_per_scene: int | None = None
    ports: str = "all"
    flip_average: bool = True
    detection: DetectionConfig = dataclasses.field(default_factory=DetectionConfig)
    rig: StereoRig = dataclasses.field(default_factory=StereoRig)

    def __post_init__(self) -> None:
        object.__setattr__(self, "extra_heights", self.look.extra_heights)  # checks the look
        if self.masks not in ("learned", "truth"):
            raise ValueError("PullTabBenchConfig.masks must be 'learned' or 'truth'")
        tabs = self.max_tabs_per_scene
        if tabs is not None and (isinstance(tabs, bool) or not isinstance(tabs, int) or tabs < 1):
            raise ValueError("PullTabBenchConfig.max_tabs_per_scene must be an int >= 1 or None")
        if self.ports not in ("all", "target"):
            raise ValueError("PullTabBenchConfig.ports must be 'all' or 'target'")
        if self.ports == "target" and tabs is not None:
            raise ValueError(
                "PullTabBenchConfig: max_tabs_per_scene has no use with ports='target'"
            )

    @property
    def look(self) -> LookConfig:
        """The robot's side of these settings."""
        return LookConfig(
            self.distance, self.height, self.extra_heights, self.second_look_below, self.detection
        )


class TruthSegmenter:
    """A 'segmenter' that answers every prompt with the true tab masks of the current crops.

    The benchmark sets the crop masks (:meth:`set_crops`, in view order) before each
    detection; the key points then see a perfect segmentation.
    """

    def __init__(self) -> None:
        self.crop_masks: np.ndarray | None = None

    def set_crops(self, crop_masks: np.ndarray) -> None:
        self.crop_masks = crop_masks

    def segment_batch(self, images, boxes, points, labels) -> np.ndarray:
        if self.crop_masks is None or len(self.crop_masks) != len(images):
            raise ValueError("TruthSegmenter: set_crops() first, one mask per crop")
        return self.crop_masks.copy()
