"""Cable perception: scan, masks, multi-view ray casting, tracing; what the planner sees.

Scans
-----
* ``local``: three gantry poses 0.2 m in front of the target tab tip k5, at heights 0 and
  +-5 cm (6 views). The stereo baseline is horizontal, parallel to most cables; the height
  steps give the vertical parallax that fixes their depth. Four views are cast in turn as the
  reference, each confirmed by the five others, and a 1 mm voxel found by two of them is
  kept (``local_min_references``).
* ``global``: a grid of 10 columns (x from -0.2 to 0.2 m) by 5 heights (-6 to +6 cm), 50
  poses, 100 views of the whole switch front. Every pose's left camera is a reference once,
  confirmed by the four cameras of the two poses 6 cm above / below it (3 cm at the top and
  bottom rows); the union is reduced on a 1 mm voxel grid and a voxel is kept when several
  references found it (``global_min_references``). This is CPU multi-view ray casting, not
  the paper's 2D Gaussian Splatting on a GPU (docs/decisions).

Masks come from the capture's own cable masks (``truth``: the renderer's segmentation) or
from the learned segmenter (``learned``, :class:`tabgrasp.models.CableSegmenter`). The robot's
cameras are a ``capture(T_world_rig) -> views`` callable; this module never imports the
simulator.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..rig import StereoRig, gantry_pose
from .local import reconstruct_local

SCAN_MODES = ("local", "global")
MASK_SOURCES = ("truth", "learned")
#: The planner's perception modes: a scan, with ``-learned`` for the learned masks.
PERCEPTION_MODES = tuple(
    scan + ("" if masks == "truth" else f"-{masks}")
    for masks in MASK_SOURCES
    for scan in SCAN_MODES
)


@dataclass(frozen=True)
class PerceptionConfig:
    """One perception pipeline.

    Attributes
    ----------
    scan : str
        ``local`` or ``global`` (module docstring).
    masks : str
        ``truth`` or ``learned``.
    rig : StereoRig
    distance : float
        Gantry working distance to the tab tip plane, m.
    local_heights : tuple of float
        Rig heights (m, relative to k5) of the local scan; the first is the reference pose.
    global_columns : int
    global_heights : tuple of float
    colour_tolerance : float
        RGB distance of the photo-consistency vote (see :func:`reconstruct_local`).
    local_references : tuple of int
        Views cast as references in the local scan (each confirmed by all the others): both
        cameras of the middle pose and the left camera above and below.
    local_min_references : int
        A voxel is kept when this many references found it (phantom points move with the
        viewpoint; default 2).
    reference_stride : int
        Cast every n-th pixel of a reference mask in both directions (default 3: at 0.2 m a
        pixel is 0.35 mm, so about one ray still passes through each 1 mm voxel).
    global_min_references : int
        Global scan: a voxel is kept when this many reference poses found it (a point of the
        switch is seen by about 25 of the 50; default 6).
    learned_mask_misses : int
        With learned masks, this many of the other views may miss a sample (their masks have
        holes), so one missed pixel does not carve the cable away; truth masks: none may.
    voxel : float
        Grid (m) the reconstruction is reduced on (the points the metrics and the planner see).
    trace_voxel : float
        Coarser grid for the tracing input, m: a 2 mm cable is then about one point per mm of
        length, plenty for a 15 mm PCA ball.
    trace_radius, trace_ratio : float
        Local PCA radius (m) and the tube threshold lambda1 / lambda2 (paper: 15 mm, 2.5; ours
        4.0: ray-cast clouds carry fringes of phantom points where cables come close, and the
        stricter test leaves them to the obstacles instead of letting a traced cable jump).
    Each default's measurement: docs/decisions/0018-cable-perception-settings.md.
    randomize_appearance : bool
        Cable, tab and panel colours and the light drawn from the scene seed.
    """

    scan: str = "local"
    masks: str = "truth"
    rig: StereoRig = field(default_factory=StereoRig)
    distance: float = 0.2
    local_heights: tuple[float, ...] = (0.0, 0.05, -0.05)
    global_columns: int = 10
    global_heights: tuple[float, ...] = (-0.06, -0.03, 0.0, 0.03, 0.06)
    colour_tolerance: float = 60.0
    local_references: tuple[int, ...] = (0, 1, 2, 4)
    local_min_references: int = 2
    reference_stride: int = 3
    global_min_references: int = 6
    learned_mask_misses: int = 1
    voxel: float = 0.001
    trace_voxel: float = 0.002
    trace_radius: float = 0.015
    trace_ratio: float = 4.0
    randomize_appearance: bool = True

    def __post_init__(self) -> None:
        if self.scan not in SCAN_MODES:
            raise ValueError(f"scan must be one of {SCAN_MODES}, got {self.scan!r}")
        if self.masks not in MASK_SOURCES:
            raise ValueError(f"masks must be one of {MASK_SOURCES}, got {self.masks!r}")
        if len(self.local_heights) < 2 or self.global_columns < 2 or len(self.global_heights) < 3:
            raise ValueError("a scan needs at least two local poses and a 2 x 3 global grid")
        if not (self.voxel > 0 and self.distance > 0):
            raise ValueError("voxel and distance must be positive")

    @property
    def name(self) -> str:
        return f"{self.scan}-{self.masks}"


@dataclass
class Perceived:
    """What perception hands to the planner, with its timings.

    Attributes
    ----------
    points : (N, 3) array
        Reconstructed cable points after the voxel reduction.
    tracing : tabgrasp.Tracing
        Traced cables (ordered points + spline each) and the non-tube obstacle points.
    masks : list of (H, W) bool arrays
        The masks used (one per view).
    views : list of View
    timings_s : dict
        ``render``, ``segment``, ``ray_casting`` (the C++ casting alone), ``reconstruct``
        (casting plus the voxel reductions), ``trace`` (seconds, this machine).
    workspace : ((3,), (3,)) arrays
    """

    points: np.ndarray
    tracing: object
    masks: list
    views: list
    timings_s: dict
    workspace: tuple

    def cable_clouds(self) -> tuple[list[np.ndarray], np.ndarray]:
        """Planner input: one (M_i, 3) cloud per traced cable, plus the other points (K, 3)."""
        clouds = [cable.points for cable in self.tracing.cables]
        return clouds, self.tracing.obstacles


# ---------------------------------------------------------------------------- scanning
def local_workspace(k5: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Box in front of the panel around the target (m): 16 x 12 x 9 cm."""
    lower = k5 + np.array([-0.08, -0.12, -0.05])
    upper = k5 + np.array([0.08, 0.0, 0.04])
    upper[1] = -0.0005  # the panel plane y = 0 is not a cable
    return lower, upper


def global_workspace(switch) -> tuple[np.ndarray, np.ndarray]:
    """The whole switch front up to the bundles (m); ``switch`` has ``bundle_x``, ``top_row_z``."""
    half_x = switch.bundle_x + 0.03
    z = switch.top_row_z
    return np.array([-half_x, -0.15, z - 0.06]), np.array([half_x, -0.0005, z + 0.06])


def scan_poses(k5: np.ndarray, switch, config: PerceptionConfig) -> list[np.ndarray]:
    """Rig poses (4, 4) ``T_world_rig`` of the scan, in the order their views are returned.

    Parameters
    ----------
    k5 : (3,) array
        The target tab's tip, m (the local scan's centre).
    switch : SceneConfig-like
        The switch geometry: ``top_row_z`` and ``bundle_x``, m (the global scan's extent).
    config : PerceptionConfig
    """
    if config.scan == "local":
        return [gantry_pose(k5, config.distance, (0.0, dz)) for dz in config.local_heights]
    centre = np.array([0.0, k5[1], switch.top_row_z])
    half_x = switch.bundle_x + 0.01
    return [
        gantry_pose(centre, config.distance, (x, dz))
        for x in np.linspace(-half_x, half_x, config.global_columns)
        for dz in config.global_heights
    ]


def segment_views(views: list, config: PerceptionConfig, segmenter=None) -> list[np.ndarray]:
    if config.masks == "truth":
        return [view.cable_mask for view in views]
    if segmenter is None:
        from ..models import CableSegmenter

        segmenter = CableSegmenter.load()
    return [segmenter.predict(view.rgb) for view in views]


def reconstruct_scan(views, masks, config: PerceptionConfig, workspace) -> tuple[np.ndarray, float]:
    """Cable points (N, 3) of a scan reduced on the voxel grid, and the ray casting time (s)."""
    cameras = [view.camera for view in views]
    colours = [view.rgb for view in views]
    if config.scan == "local":
        others = range(len(views))
        groups = [[ref] + [i for i in others if i != ref] for ref in config.local_references]
        min_references = config.local_min_references
    else:
        groups = global_view_groups(config.global_heights, config.global_columns)
        min_references = config.global_min_references
    pieces, casting = [], 0.0
    for group in groups:
        reference_mask = thin_mask(masks[group[0]], config.reference_stride)
        started = time.perf_counter()
        result = reconstruct_local(
            [cameras[i] for i in group],
            [reference_mask] + [masks[i] for i in group[1:]],
            ref=0,
            depth_range=(0.05, 0.6),
            min_views=min_views(config, len(group)),
            workspace=workspace,
            colours=[colours[i] for i in group],
            colour_tolerance=config.colour_tolerance,
        )
        casting += time.perf_counter() - started
        pieces.append(voxel_reduce(result.points, config.voxel))
    merged = voxel_reduce(np.vstack(pieces), config.voxel, min_count=min_references)
    return merged, casting


def min_views(config: PerceptionConfig, n_views: int) -> int | None:
    """Other views that must see a sample in their mask (None: all of them)."""
    if config.masks == "truth" or config.learned_mask_misses == 0:
        return None
    return max(1, n_views - 1 - config.learned_mask_misses)


def thin_mask(mask: np.ndarray, stride: int) -> np.ndarray:
    """Keep every ``stride``-th pixel in both directions: rays that close together (0.35 mm
    at 0.2 m) land in the same 1 mm voxel anyway."""
    if stride == 1:
        return mask
    grid = np.zeros(mask.shape, dtype=bool)
    grid[::stride, ::stride] = True
    return np.logical_and(mask, grid)


def global_view_groups(heights: Sequence[float], n_columns: int, reach: float = 0.06) -> list:
    """View indices per reference pose, reference camera first.

    A pose is confirmed by the two cameras of two other poses in its column: the farthest
    height within ``reach`` (most vertical parallax), then the farthest on the other side
    of the reference if there is one (so both occlusion directions are seen), else the next
    farthest.
    """
    heights = np.asarray(heights, dtype=float)
    groups = []
    for column in range(n_columns):
        for level, height in enumerate(heights):
            offset = heights - height
            candidates = [i for i in np.argsort(-np.abs(offset), kind="stable") if i != level]
            candidates = [i for i in candidates if abs(offset[i]) <= reach + 1e-12]
            if not candidates:
                raise ValueError("global scan: no other height within reach of a pose")
            first = candidates[0]
            opposite = [i for i in candidates[1:] if np.sign(offset[i]) != np.sign(offset[first])]
            rest = opposite or candidates[1:]
            poses = [level, first] + rest[:1]
            indices = [column * len(heights) + int(p) for p in poses]
            groups.append([view for pose in indices for view in (2 * pose, 2 * pose + 1)])
    return groups


def voxel_reduce(points: np.ndarray, voxel: float, min_count: int = 1) -> np.ndarray:
    """Mean point (K, 3) of every voxel holding at least ``min_count`` points, voxel order."""
    if len(points) == 0:
        return np.zeros((0, 3))
    cells = np.floor(points / voxel).astype(np.int64)
    cells -= cells.min(axis=0)
    extent = cells.max(axis=0) + 1
    if np.prod(extent.astype(float)) >= 2.0**62:
        raise ValueError("voxel_reduce: the points span too many voxels for one integer key")
    # One integer per voxel (row-major over the cell grid): a 1-D unique is ~10x faster
    # than np.unique(axis=0) and gives the same lexicographic voxel order.
    keys = (cells[:, 0] * extent[1] + cells[:, 1]) * extent[2] + cells[:, 2]
    _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    sums = np.zeros((len(counts), 3))
    for axis in range(3):
        sums[:, axis] = np.bincount(inverse, weights=points[:, axis], minlength=len(counts))
    means = sums / counts[:, None]
    return means[counts >= min_count]


def perceive(
    capture: Callable[[np.ndarray], list],
    k5: np.ndarray,
    switch,
    config: PerceptionConfig | None = None,
    segmenter=None,
) -> Perceived:
    """Scan, segment, reconstruct and trace the cables around a target.

    Parameters
    ----------
    capture : callable
        ``capture(T_world_rig) -> views`` (each with ``rgb``, ``camera`` and, for
        ``masks="truth"``, the renderer's ``cable_mask``).
    k5 : (3,) array
        The target tab's tip, m (what the robot believes).
    switch : SceneConfig-like
        The switch geometry (``top_row_z``, ``bundle_x``) for the global scan.
    config : PerceptionConfig, optional
    segmenter : CableSegmenter, optional
        Learned masks (None: the shipped segmenter, loaded now).
    """
    from ..tracing import trace_cables

    config = PerceptionConfig() if config is None else config
    k5 = np.asarray(k5, dtype=float)
    workspace = local_workspace(k5) if config.scan == "local" else global_workspace(switch)
    timings = {}
    started = time.perf_counter()
    views = [view for pose in scan_poses(k5, switch, config) for view in capture(pose)]
    timings["render"] = time.perf_counter() - started
    started = time.perf_counter()
    masks = segment_views(views, config, segmenter)
    timings["segment"] = time.perf_counter() - started
    started = time.perf_counter()
    points, timings["ray_casting"] = reconstruct_scan(views, masks, config, workspace)
    timings["reconstruct"] = time.perf_counter() - started
    started = time.perf_counter()
    coarse = voxel_reduce(points, config.trace_voxel)
    if len(coarse) >= 10:
        tracing = trace_cables(coarse, radius=config.trace_radius, ratio=config.trace_ratio)
    else:
        tracing = None
    timings["trace"] = time.perf_counter() - started
    return Perceived(points, tracing, masks, views, timings, workspace)


class PerceptionObserver:
    """The planner's eyes in perception mode: traced cables from rendered views.

    Called with the scene the loop plans on (its ``target_tip``, the scan's centre, and
    ``config`` are what the robot believes), it scans with the cameras ``capture_for(scene)``
    gives. The same state (the scene's ``observation_key()`` where it has one, else
    ``scene.seed`` and ``scene.data.qpos``) is perceived once (planners that start from the
    same reset scene share it); a state the gripper has changed is perceived again.

    Parameters
    ----------
    config : PerceptionConfig
    capture_for : callable
        ``capture_for(scene) -> capture``, the cameras at that scene.
    segmenter : CableSegmenter, optional
        For ``masks="learned"``.
    """

    def __init__(self, config: PerceptionConfig, capture_for, segmenter=None) -> None:
        self.config = config
        self.capture_for = capture_for
        self.segmenter = segmenter
        self._cache: dict[tuple[int, bytes], Perceived] = {}
        self.last: Perceived | None = None

    def perceived(self, scene) -> Perceived:
        if hasattr(scene, "observation_key"):  # a robot's scene has no simulator state
            key = scene.observation_key()
        else:
            key = (scene.seed, scene.data.qpos.tobytes())  # observers serve many scenes
        if key not in self._cache:
            if len(self._cache) > 8:  # bounded: closed-loop runs perceive many states
                self._cache.clear()
            k5 = scene.target_tip
            capture = self.capture_for(scene)
            self._cache[key] = perceive(capture, k5, scene.config, self.config, self.segmenter)
        self.last = self._cache[key]
        return self.last

    def __call__(self, scene) -> tuple[list[np.ndarray], np.ndarray]:
        perceived = self.perceived(scene)
        if perceived.tracing is None:
            return [], np.zeros((0, 3))
        return perceived.cable_clouds()


def perception_config(perception: str | None) -> PerceptionConfig | None:
    """The pipeline a perception mode names, loading nothing (``None`` for ground truth).

    Parameters
    ----------
    perception : str or None
        ``None`` or ``truth``; ``local``, ``global``, ``local-learned``, ``global-learned``.

    Raises
    ------
    ValueError
        For any other name.
    """
    if perception is None or perception == "truth":
        return None
    if not isinstance(perception, str):
        raise ValueError(f"perception must be a mode name, got {perception!r}")
    scan, dash, masks = perception.partition("-")
    return PerceptionConfig(scan=scan, masks=masks if dash else "truth")  # "local-": an error
