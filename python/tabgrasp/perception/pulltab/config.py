"""The pull tab detector's settings and its result."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: k1, k2, k5: the key points the planner's goals come from (``p_f`` and ``p_p``).
GOAL_KEYPOINTS = [0, 1, 4]
_SPREAD_SCALE_PX = 3.0
_REPROJECTION_SCALE_PX = 1.0


@dataclass(frozen=True)
class DetectionConfig:
    """Settings of :func:`detect_pulltab`.

    Attributes
    ----------
    crop_size : int
        Side of the crop around the expected tab region (the training data's, 160).
    min_mask_pixels : int
        Fewer segmented pixels in a view than this: no tab found.
    max_reprojection_px : float
        Pixels: a view agrees with a triangulated key point within this; a point no two
        views agree on is rejected.
    refine : bool
        Run the refinement pass (False stops after the first prompt; for measuring it).
    quick_first_pass : bool
        With ``refine``: the first key points from the key point model's ``predict_quick``
        where it has one (:class:`~tabgrasp.models.keypoints.KeypointEnsemble`: its first
        network once; these key points only place the refined prompt), the refined ones
        from its ``predict``. The refined pass alone decides the
        key points (docs/decisions/0008). A model
        without ``predict_quick`` (one :class:`~tabgrasp.models.KeypointDetector`) runs its
        ``predict`` on both passes.
    min_pair_angle_deg : float
        Degrees: two views whose rays meet at a key point at less than this do not propose
        it in the robust merge (:func:`tabgrasp.triangulate_robust`). The stereo pair's rays
        meet at about 30 degrees; those of one camera from two looks 2 cm apart at about 6,
        and such a pair took a second look's tip 51 mm off (a 10 px miss in one view).
    spread_weighted : bool
        After the robust merge, move each accepted point to the minimum of its inlier views'
        reprojection errors weighted by ``1 / spread`` (the key point network's heatmap
        spread in that view, at least 0.5 px): a view whose heatmap is flat counts less. A
        point whose refinement would leave one of its inlier views more than
        ``max_reprojection_px`` off keeps the robust value. On by default
        (docs/decisions/0014). False: the
        robust merge's own least squares, as before.
    """

    crop_size: int = 160
    min_mask_pixels: int = 20
    max_reprojection_px: float = 3.0
    refine: bool = True
    quick_first_pass: bool = True
    min_pair_angle_deg: float = 10.0
    spread_weighted: bool = True

    def __post_init__(self) -> None:
        if not 32 <= int(self.crop_size) <= 1024:
            raise ValueError("DetectionConfig.crop_size must be in [32, 1024]")
        if int(self.min_mask_pixels) < 1:
            raise ValueError("DetectionConfig.min_mask_pixels must be >= 1")
        if not (np.isfinite(self.max_reprojection_px) and self.max_reprojection_px > 0):
            raise ValueError("DetectionConfig.max_reprojection_px must be positive")
        if not (np.isfinite(self.min_pair_angle_deg) and 0 <= self.min_pair_angle_deg < 90):
            raise ValueError("DetectionConfig.min_pair_angle_deg must be in [0, 90) degrees")


@dataclass
class PullTab:
    """One detected pull tab.

    Attributes
    ----------
    found : bool
        False when a view had no usable crop or no tab pixels (``failure`` says which).
    keypoints : (5, 3) array
        k1..k5 in the world (m); NaN when not found.
    confidence : (5,) array
        In [0, 1]: 0 for rejected points; decreases with the reprojection error and the
        key point network's spread.
    ok : (5,) bool array
        Triangulated from at least two views that agree within ``max_reprojection_px``.
    inliers : (5, V) bool array
        The views each point was triangulated from (all of them unless some disagree:
        :func:`tabgrasp.triangulate_robust`).
    reprojection_error : (5, V) array
        Pixels, per point and view, at the returned key points (after the spread weighting,
        which keeps every inlier within ``max_reprojection_px``).
    keypoints_2d : (V, 5, 2) array
        The refined key points, image pixels.
    first_keypoints_2d : (V, 5, 2) array
        The key points of the first prompt, image pixels.
    masks, first_masks : list of V (H, W) bool arrays
        The tab masks of the refined and the first prompt.
    prompts : list of V dict
        ``first`` and ``refined`` prompts (``box``, ``points``, ``labels``), image pixels.
    crop_origins : (V, 2) int array
        ``(u0, v0)`` of each view's crop.
    spread : (V, 5) array
        Key point network spread of the refined pass, image pixels.
    failure : str or None
    seconds : dict
        Wall time of the stages.
    """

    found: bool
    keypoints: np.ndarray
    confidence: np.ndarray
    ok: np.ndarray
    reprojection_error: np.ndarray
    keypoints_2d: np.ndarray
    first_keypoints_2d: np.ndarray
    masks: list = field(default_factory=list)
    first_masks: list = field(default_factory=list)
    prompts: list = field(default_factory=list)
    crop_origins: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=int))
    spread: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))
    inliers: np.ndarray = field(default_factory=lambda: np.zeros((5, 0), dtype=bool))
    failure: str | None = None
    seconds: dict = field(default_factory=dict)

    def proxy_mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """A flat stand-in for display: the outline k1-k3-k5-k4-k2 as three triangles.

        Returns
        -------
        vertices : (5, 3) array
            The key points (NaN if not found).
        faces : (3, 3) int array
            Vertex indices: (k1, k3, k2), (k3, k4, k2), (k3, k5, k4).
        """
        faces = np.array([[0, 2, 1], [2, 3, 1], [2, 4, 3]], dtype=np.int64)
        return self.keypoints.copy(), faces


def keypoint_confidence(errors, spread, inliers, ok) -> np.ndarray:
    """The per-point confidence of :class:`PullTab`: a heuristic in [0, 1].

    Views that disagree (reprojection error, 1 px scale) or a flat heatmap (spread, 3 px
    scale) lower it; a view the robust merge left out costs through the share of views used.

    Parameters
    ----------
    errors : (5, V) array
        Reprojection error, pixels.
    spread : (V, 5) array
        Key point network spread, pixels.
    inliers : (5, V) bool array
        Views each point was triangulated from.
    ok : (5,) bool array
        Accepted points (the others get 0).

    Returns
    -------
    (5,) array
    """
    errors, spread = np.asarray(errors, dtype=float), np.asarray(spread, dtype=float)
    inliers, ok = np.asarray(inliers, dtype=bool), np.asarray(ok, dtype=bool)
    views = errors.shape[-1] if errors.ndim == 2 else -1
    if errors.shape != (5, views) or inliers.shape != (5, views) or spread.shape != (views, 5):
        raise ValueError(
            "keypoint_confidence needs errors and inliers (5, V), spread (V, 5); got "
            f"{errors.shape}, {inliers.shape}, {spread.shape}"
        )
    if ok.shape != (5,):
        raise ValueError(f"ok must be (5,), got {ok.shape}")
    worst = np.where(inliers, np.nan_to_num(errors, nan=np.inf), 0.0).max(axis=1)
    agreement = np.exp(-0.5 * (worst / _REPROJECTION_SCALE_PX) ** 2) * inliers.mean(axis=1)
    used_spread = np.where(inliers.T, spread, 0.0).sum(axis=0) / np.maximum(inliers.sum(1), 1)
    sharpness = np.exp(-0.5 * (used_spread / _SPREAD_SCALE_PX) ** 2)
    return np.where(ok, agreement * sharpness, 0.0)
