"""MuJoCo scene of the paper's simulation study: a switch, nine transceivers, nine cables.

Built with ``mujoco.MjSpec`` (no XML). See DESIGN.md section 4 and paper.txt section IV-B.

Model
-----
* Panel: a static plate behind y = 0 with 36 dark (visual only) port openings.
* Modules: static boxes for the occupied top-row ports, 15 mm out of the panel.
* Pull tabs: static loops of four boxes (two side strips, a cross bar, a tapered tip)
  hinged at the module's top front edge and tilted down by 1-4 degrees; the target's is red.
  With ``SceneConfig(tab_model="parametric")`` each tab is instead drawn from the seed
  (:mod:`tabgrasp.sim.pulltab`: loop or solid, size, bend, twist, palette colour, the target
  included - no red) and hinged and tilted the same way. Its closed mesh is visual only
  (contype = conaffinity = 0): MuJoCo collides meshes through their convex hull, which
  would fill the loop's opening and the hollow under a bent tab. Contacts use a chain of
  six full-width boxes along the bent, twisted centre line (hidden, geom group 4), which
  follow the real shape to about 0.05 mm and block the opening (no cable starts inside a
  loop, so none can thread through it). The four protocol boxes are not reused: a tab
  30-45 mm long and bent by up to 30 degrees is not where they are. A downward bend that
  would bring the tab within 0.25 mm of its own cable's boot line is turned up in 2 degree
  steps until it clears (a real tab rests on its connector; here the cable would be
  squeezed at build). Over 900 tabs (100 seeds) that changed 43 % of the bends: downward
  bends end at most 8.4 degrees, upward ones keep their full range (18 % beyond -20).
* Cables: a rigid 2 cm connector boot (two fixed 1 cm capsules) along -y from the module
  front centre, then a chain of 1 cm / 1 mm-radius capsules, each a body nested in the
  previous one with a ball joint at its start, spring k = EI / L towards the spline shape it
  was built in. The chain follows a cubic Hermite spline from the boot end to a random point
  in the nearest bundle cylinder; the spline is lengthened by ``cable_slack`` and then
  reshaped so a whole number of 1 cm chords spans it exactly (no stretch at build). The last
  capsule's end is held at the bundle point by an equality 'connect' to the world.
* Bundles: cylinders of radius 1.5 cm at x = -/+ 18 * pitch / 2, y = -8 cm, z = top row
  + U[-1, 1] cm. Their axis is along x: a tie at the switch edge is passed by the cables
  travelling sideways along the rows, so the cable's end tangent is +-x. y = -8 cm (the
  brief suggested -6 cm) because with -6 cm the edge-port cables would end closer than
  two capsules to their boot (their bundle lies 1 cm to the side and 1-4 cm ahead).
  Cable ends in a bundle are kept 2.5 mm apart (rejection sampling) so two held ends
  never overlap.
* Gripper: a 10 x 30 x 6 mm box whose body origin is the tip (centre of the +y face),
  on three world-aligned slide joints with stiff, critically damped position servos and
  gravity compensation. A servo (rather than a mocap teleport) is used because the tip then
  moves continuously - 0.1 mm per 2 ms step at 5 cm/s, a tenth of a cable radius, so
  nothing tunnels - and the cables push back through a finite stiffness (4000 N/m; cable
  forces stay below about 1 N, i.e. < 0.25 mm of servo error while pushing, and the
  error vanishes during the hold), while the damping term is handled implicitly by
  ``implicitfast``. The gripper does not collide with panel, modules or tabs (the
  planner's goals are below the tabs and in front of the modules).
* Contacts (collision bits): gripper-cable always; cable-cable and cable-static (panel,
  modules, tabs) switchable in the config, both on by default. Adjacent capsules are
  excluded by MuJoCo's parent filter; the boot and the first capsule by an explicit
  exclude (the parent filter does not apply to bodies welded to the world).

Physics settings and what they cost (one core of this 2-core machine, MuJoCo 4.0.1,
Python stepping loop included; 9 cables, ~20 capsules each on average):

Chosen: implicitfast, Newton (20 iterations, 10 line-search), pyramidal cones, 1 ms step
(the table below was measured at 2 ms; 1 ms with a 2 ms gripper contact was chosen later,
see SceneConfig.timestep),
ball-joint armature giving a 14-step spring period (2e-7 kg m^2 at EI = 1e-4), damping
20 ms * k, gripper contacts with a 2 ms solref, cable-cable and cable-static contacts on.

Measured on 10 seeds, each executing two pushing paths (p0 -> above pp -> pp, and a 2.5 cm
straight push down onto pp), 10.7 k steps per setting; "sane" counts runs without NaN,
instability or a capsule sinking more than its radius into the gripper:

======================================  =========  ======  ==============================
setting                                 ms/step    sane    note
======================================  =========  ======  ==============================
default (above)                         0.70       20/20   build + settle 0.20 s
no cable-cable contacts                 0.49       20/20   cables then pass through
                                                           each other
no cable-cable, no cable-static         0.53       20/20   (noise: same as above)
PGS solver                              0.44       20/20   same outcomes as Newton here
CG solver                               0.60       16/20   unstable, not used
armature for a 4.5-step period (2e-8)   0.66        5/20   chains explode
no armature (natural inertia only)      0.84        0/20   explodes at once
1 ms step, same armature                0.57       20/20   2x the steps for the same path
1 ms step, 14-step period               0.58       20/20
4 ms step, 14-step period               0.64        8/20   contacts too coarse
======================================  =========  ======  ==============================

Timeconst 20 ms (MuJoCo's default) on the gripper contacts let a pressed capsule sink
3.3 mm into the box; 4 ms keeps it below the radius. EI = 3e-5 and 5e-4 (the table's
range) are stable with the armature rule (20/20 and 12/12 sane in the sweeps), a fixed
2e-7 armature was not at 5e-4 (6/12).

Wall time per scene with the defaults (50 seeds, one core): build + compile + settle
0.18 s mean (0.27 s max; settling 106 steps = 0.21 s simulated, mean), p0 search 3 ms;
executing a 5.4 cm path plus the 0.25 s hold 0.48 s mean (0.67 s max, 667 steps), so
about 0.7 s per scene for a 6-8 cm path - inside the 1.5 s budget. Cables after settling
creep by a median 0.06 mm (max 0.4 mm) over the next 0.5 s.
"""

from __future__ import annotations

import dataclasses
import numbers
from dataclasses import dataclass, field

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from ..rig import StereoRig
from ..switch import hinge_point
from .config import SceneConfig
from .geometry import (
    fit_chain_to_length,
    resample_polyline,
    segments_above_box_top,
    segments_inside_box,
)
from .pulltab import (
    BEND_DEG_RANGE,
    PullTabParams,
    deform_sheet_points,
    hinge_pose,
    pulltab_collision_boxes,
    pulltab_keypoints,
    pulltab_mesh,
    sample_pulltab_params,
    transform_points,
)
from .render import Appearance, View, mujoco_camera_quat, new_renderer

__all__ = ["Scene", "Outcome", "make_scene", "RIG_CAMERA_NAMES"]

RIG_CAMERA_NAMES = ("rig_left", "rig_right")

# Collision bits: a pair collides when (contype1 & conaffinity2) or (contype2 & conaffinity1).
_BIT_STATIC = 1
_BIT_GRIPPER = 2
_BIT_CABLE = 4

_SUCCESS_TOLERANCE = 1e-3  # paper: ||p_t - p_p|| < 1 mm
_PARK_POSITION = np.array([0.0, -0.35, 0.15])  # gripper far from everything while settling
_BUNDLE_MIN_END_GAP = 0.0025  # 2 r + 0.5 mm between cable ends in one bundle
_MIN_SETTLE_TIME = 0.2  # s; settling never stops earlier (slow chain modes)
_SETTLE_CHECK_EVERY = 10  # steps between settle-velocity checks
_P0_SEARCH_STEP = 0.0005
_UNSTABLE_SPEED = 50.0  # m/s or rad/s: no cable dof moves this fast in a sane pushing run

_CABLE_COLORS = (
    (0.95, 0.75, 0.10, 1.0),
    (0.10, 0.55, 0.95, 1.0),
    (0.20, 0.75, 0.30, 1.0),
    (0.85, 0.45, 0.95, 1.0),
    (0.95, 0.55, 0.20, 1.0),
    (0.30, 0.85, 0.85, 1.0),
    (0.75, 0.75, 0.75, 1.0),
    (0.55, 0.35, 0.20, 1.0),
    (0.95, 0.95, 0.50, 1.0),
)
_GRIPPER_GROUP = 3
_OFFSCREEN_SIZE = (1280, 960)  # largest render (width, height) the model allows
_TARGET_TAB_COLOR = (0.9, 0.05, 0.05, 1.0)
_TAB_COLOR = (0.10, 0.25, 0.80, 1.0)
# Parametric tabs (tab_model="parametric"):
_TAB_STREAM = 0x70746162  # "ptab": keys the tabs' own random stream, apart from the layout's
_TAB_COLLISION_BOXES = 6  # chord sag under 0.06 mm for a 30 degree bend
_TAB_COLLISION_GROUP = 4  # MjvOption draws groups 0-2 only: contact boxes stay unseen
_TAB_CABLE_CLEARANCE = 0.00025  # lower surface at least this far above the boot's top
_TAB_BEND_STEP_DEG = 2.0


# ====================================================================== results
@dataclass
class Outcome:
    """Result of executing a gripper path in the simulated scene.

    Attributes
    ----------
    success : bool
        ``reason == 'success'``.
    reason : str
        'success' | 'tip_error' | 'obstacle_above' | 'unstable' (checked in this order of
        precedence: unstable, tip_error, obstacle_above).
    tip_error : float
        ||p_t - goal|| in metres (goal = p_p unless given).
    obstacles_above : list of int
        Obstacle cables (indices into the scene's cable lists) with a capsule above the
        gripper's top face inside its footprint.
    peak_contact_force : float
        Largest total normal force (N) of the gripper-obstacle-cable contacts at any step
        since the last reset.
    max_obstacle_displacement : float
        Largest distance (m) of an obstacle-cable joint from its settled position, now.
    max_end_drift : float
        Largest distance (m) of any cable's held end from its bundle point, now: how far the
        pushes dragged the ends through their (soft, see ``bundle_hold_timeconst``) hold.
    physically_sane : bool
        No NaN, no MuJoCo instability warning, no cable dof speed above 50 (m|rad)/s, and no
        capsule ever penetrating the gripper by more than its radius (contacts during the
        motion, and the centre lines in the final state).
    sim_steps : int
        Physics steps since the last reset.
    sim_time_s : float
        Simulated seconds since the last reset.
    """

    success: bool
    reason: str
    tip_error: float
    obstacles_above: list[int]
    peak_contact_force: float
    max_obstacle_displacement: float
    max_end_drift: float
    physically_sane: bool
    sim_steps: int
    sim_time_s: float

    def to_dict(self) -> dict:
        """Plain-python dict (JSON serialisable)."""
        return {
            "success": bool(self.success),
            "reason": str(self.reason),
            "tip_error": float(self.tip_error),
            "obstacles_above": [int(i) for i in self.obstacles_above],
            "peak_contact_force": float(self.peak_contact_force),
            "max_obstacle_displacement": float(self.max_obstacle_displacement),
            "max_end_drift": float(self.max_end_drift),
            "physically_sane": bool(self.physically_sane),
            "sim_steps": int(self.sim_steps),
            "sim_time_s": float(self.sim_time_s),
        }


# ====================================================================== layout
@dataclass(frozen=True)
class _Layout:
    """Everything random about a scene, drawn once from the seed."""

    target_port: int
    occupied_ports: list[int]
    tab_droop: np.ndarray  # (n_cables,) radians
    bundle_centers: np.ndarray  # (2, 3) left, right
    cable_ends: np.ndarray  # (n_cables, 3)
    cable_side: np.ndarray  # (n_cables,) -1 left bundle, +1 right bundle
    tab_params: tuple[PullTabParams, ...] | None = None  # parametric tabs only


def _check_seed(seed: object) -> int:
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    if int(seed) < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    return int(seed)


def _sample_occupied(rng: np.random.Generator, config: SceneConfig) -> tuple[int, list[int]]:
    """Target uniform over the top row, then a uniform valid run of n_occupied around it."""
    target = int(rng.integers(config.n_columns))
    first_start = max(0, target - config.n_occupied + 1)
    last_start = min(target, config.n_columns - config.n_occupied)
    start = int(rng.integers(first_start, last_start + 1))
    return target, list(range(start, start + config.n_occupied))


def _sample_bundle_point(
    rng: np.random.Generator, center: np.ndarray, config: SceneConfig, taken: list[np.ndarray]
) -> np.ndarray:
    """Uniform point in a bundle cylinder (axis x), kept apart from the ends already there."""
    point = center
    for _ in range(100):  # bounded rejection sampling; falls back to the last draw
        radius = config.bundle_radius * np.sqrt(rng.uniform())
        angle = rng.uniform(0.0, 2.0 * np.pi)
        axial = rng.uniform(-config.bundle_half_length, config.bundle_half_length)
        point = center + np.array([axial, radius * np.cos(angle), radius * np.sin(angle)])
        if all(np.linalg.norm(point - other) >= _BUNDLE_MIN_END_GAP for other in taken):
            break
    return point


def _sample_layout(seed: int, config: SceneConfig) -> _Layout:
    rng = np.random.default_rng(seed)
    target, occupied = _sample_occupied(rng, config)
    droop = np.deg2rad(rng.uniform(*config.tab_droop_deg_range, size=len(occupied)))
    offsets = rng.uniform(-config.bundle_height_offset, config.bundle_height_offset, size=2)
    centers = np.array(
        [
            [side * config.bundle_x, config.bundle_center_y, config.top_row_z + offset]
            for side, offset in zip((-1.0, 1.0), offsets)
        ]
    )
    sides = np.array([-1 if config.column_x(c) < 0.0 else 1 for c in occupied])
    ends: list[np.ndarray] = []
    for side in sides:
        center = centers[0 if side < 0 else 1]
        same_bundle = [e for e, s in zip(ends, sides) if s == side]
        ends.append(_sample_bundle_point(rng, center, config, same_bundle))
    tabs = _sample_tab_params(seed, droop, config) if config.tab_model == "parametric" else None
    return _Layout(target, occupied, droop, centers, np.array(ends), sides, tabs)


def _sample_tab_params(
    seed: int, droops: np.ndarray, config: SceneConfig
) -> tuple[PullTabParams, ...]:
    """One random tab per transceiver, from a stream of its own (the layout's is untouched)."""
    rng = np.random.default_rng([seed, _TAB_STREAM])
    return tuple(_clear_own_cable(sample_pulltab_params(rng), d, config) for d in droops)


def _lowest_over_cable(params: PullTabParams, droop: float, config: SceneConfig) -> float:
    """Lowest z (relative to the hinge) of the tab's lower surface in the band over its cable.

    The band is the centre strip |x| <= cable radius + 0.5 mm of the flat tab, sampled
    every 0.75 mm along a 45 mm tab; the contact boxes cover the opening, so the band is
    checked over the full length.
    """
    half = min(config.cable_radius + 0.0005, 0.5 * params.width)
    across, along = np.meshgrid(np.linspace(-half, half, 5), np.linspace(0.0, params.length, 61))
    sheet = np.column_stack([across.ravel(), along.ravel(), np.zeros(across.size)])
    points = transform_points(hinge_pose(np.zeros(3), droop), deform_sheet_points(params, sheet))
    return float(points[:, 2].min())


def _clear_own_cable(params: PullTabParams, droop: float, config: SceneConfig) -> PullTabParams:
    """Turn the bend up in small steps until the tab clears its cable's boot line."""
    floor = config.cable_radius + _TAB_CABLE_CLEARANCE - 0.5 * config.module_height
    lowest_bend = BEND_DEG_RANGE[0]
    max_steps = int(np.ceil((params.bend_deg - lowest_bend) / _TAB_BEND_STEP_DEG)) + 1
    for _ in range(max(max_steps, 1)):  # bounded: ends at the most upward bend sampled
        if _lowest_over_cable(params, droop, config) >= floor or params.bend_deg <= lowest_bend:
            break
        bend = max(params.bend_deg - _TAB_BEND_STEP_DEG, lowest_bend)
        params = dataclasses.replace(params, bend_deg=bend)
    return params


# ====================================================================== geometry of parts
def tab_keypoints(column_x: float, config: SceneConfig, droop: float) -> np.ndarray:
    """Key points k1..k5 of a pull tab, on the tab's lower surface.

    k1, k2 (x = centre -/+ half width) where the tab leaves the module, exactly on the
    module's top front edge; k3, k4 the outer far corners of the loop (where the tapered
    tip begins, tab_length - tab_tip_length along the tab); k5 the tip, tab_length along.

    Returns
    -------
    (5, 3) array
    """
    pivot, along, _ = _tab_frame(column_x, config, droop)
    side = np.array([0.5 * config.tab_width, 0.0, 0.0])
    mid = pivot
    loop_end = (config.tab_length - config.tab_tip_length) * along
    return np.array(
        [
            mid - side,
            mid + side,
            mid - side + loop_end,
            mid + side + loop_end,
            mid + config.tab_length * along,
        ]
    )


def _tab_frame(
    column_x: float, config: SceneConfig, droop: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pivot (module top front edge centre), unit direction along the tab, unit normal."""
    pivot = hinge_point(config, column_x)
    along = np.array([0.0, -np.cos(droop), -np.sin(droop)])
    normal = np.array([0.0, -np.sin(droop), np.cos(droop)])
    return pivot, along, normal


def _parametric_tab_pose(column_x: float, config: SceneConfig, droop: float) -> np.ndarray:
    """T_world_tab (4, 4) of a parametric tab (see :func:`tabgrasp.sim.pulltab.hinge_pose`)."""
    pivot, _, _ = _tab_frame(column_x, config, droop)
    return hinge_pose(pivot, droop)


def _frames_along(points: np.ndarray, first_direction: np.ndarray) -> list[np.ndarray]:
    """Rotation matrices whose x axis follows each segment, parallel-transported (no twist).

    Parameters
    ----------
    points : (n + 1, 3) array
    first_direction : (3,) unit vector the frame before the first segment points along

    Returns
    -------
    list of n (3, 3) arrays
    """
    frame = _rotation_x_to(first_direction)
    previous = first_direction
    frames = []
    for direction in np.diff(points, axis=0):
        direction = direction / np.linalg.norm(direction)
        frame = _minimal_rotation(previous, direction) @ frame
        frames.append(frame)
        previous = direction
    return frames


def _rotation_x_to(direction: np.ndarray) -> np.ndarray:
    return _minimal_rotation(np.array([1.0, 0.0, 0.0]), direction)


def _minimal_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation taking unit vector a to unit vector b."""
    axis = np.cross(a, b)
    sine, cosine = np.linalg.norm(axis), float(a @ b)
    if sine < 1e-12:
        if cosine > 0.0:
            return np.eye(3)
        # opposite: turn half a turn about any axis normal to a
        normal = np.cross(a, [0.0, 0.0, 1.0])
        if np.linalg.norm(normal) < 1e-6:
            normal = np.cross(a, [0.0, 1.0, 0.0])
        return Rotation.from_rotvec(np.pi * normal / np.linalg.norm(normal)).as_matrix()
    return Rotation.from_rotvec(axis / sine * np.arctan2(sine, cosine)).as_matrix()


def _quat(matrix: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a rotation matrix."""
    x, y, z, w = Rotation.from_matrix(matrix).as_quat()
    return np.array([w, x, y, z])


# ====================================================================== model building
@dataclass
class _CableBuild:
    """Names and static geometry of one cable, recorded while building the spec."""

    boot_points: np.ndarray  # (2, 3) module front, boot middle
    body_names: list[str] = field(default_factory=list)


def _add_box(
    body: mujoco.MjsBody, pos, half, rgba, quat=None, contype=0, conaffinity=0, name: str = ""
) -> mujoco.MjsGeom:
    geom = body.add_geom()
    geom.type = mujoco.mjtGeom.mjGEOM_BOX
    geom.pos = pos
    geom.size = half
    geom.rgba = rgba
    geom.contype = contype
    geom.conaffinity = conaffinity
    if quat is not None:
        geom.quat = quat
    if name:
        geom.name = name
    return geom


def _add_panel(spec: mujoco.MjSpec, config: SceneConfig) -> None:
    world = spec.worldbody
    half_x = config.bundle_x + 0.03
    half_z = 0.5 * config.n_rows * config.row_spacing_z + 0.008
    _add_box(
        world,
        [0.0, 0.0015, 0.0],
        [half_x, 0.0015, half_z],
        [0.25, 0.25, 0.27, 1.0],
        contype=_BIT_STATIC,
        name="panel",
    )
    # Port openings: visual only (cables never reach the panel plane).
    for row in range(config.n_rows):
        for column in range(config.n_columns):
            _add_box(
                world,
                [config.column_x(column), -0.0002, config.row_z(row)],
                [0.5 * config.module_width + 0.0005, 0.0002, 0.5 * config.module_height + 0.0005],
                [0.05, 0.05, 0.05, 1.0],
                name=f"port_r{row}_c{column}",
            )


def _add_transceiver(
    spec: mujoco.MjSpec,
    index: int,
    column: int,
    droop: float,
    is_target: bool,
    config: SceneConfig,
    tab: PullTabParams | None = None,
) -> None:
    world = spec.worldbody
    x = config.column_x(column)
    _add_box(
        world,
        [x, -0.5 * config.module_standout, config.top_row_z],
        [0.5 * config.module_width, 0.5 * config.module_standout, 0.5 * config.module_height],
        [0.72, 0.72, 0.75, 1.0],
        contype=_BIT_STATIC,
        name=f"module{index}",
    )
    if tab is not None:
        _add_parametric_tab(spec, index, _parametric_tab_pose(x, config, droop), tab)
        return
    pivot, along, normal = _tab_frame(x, config, droop)
    quat = [np.cos(0.5 * droop), np.sin(0.5 * droop), 0.0, 0.0]  # rotation about +x
    rgba = _TARGET_TAB_COLOR if is_target else _TAB_COLOR
    t = config.tab_thickness
    loop_length = config.tab_length - config.tab_tip_length
    bar_length = min(0.002, 0.5 * loop_length)
    centre = pivot + 0.5 * t * normal
    strip_offset = 0.5 * (config.tab_width - config.tab_side_width)
    pieces = [  # (name, centre along the tab, x offset, half width, half length)
        (
            "side_left",
            0.5 * loop_length,
            -strip_offset,
            0.5 * config.tab_side_width,
            0.5 * loop_length,
        ),
        (
            "side_right",
            0.5 * loop_length,
            strip_offset,
            0.5 * config.tab_side_width,
            0.5 * loop_length,
        ),
        ("bar", loop_length - 0.5 * bar_length, 0.0, 0.5 * config.tab_width, 0.5 * bar_length),
        (
            "tip",
            loop_length + 0.5 * config.tab_tip_length,
            0.0,
            0.5 * config.tab_tip_width,
            0.5 * config.tab_tip_length,
        ),
    ]
    for name, distance, x_offset, half_width, half_length in pieces:
        _add_box(
            world,
            centre + distance * along + [x_offset, 0.0, 0.0],
            [half_width, half_length, 0.5 * t],
            rgba,
            quat=quat,
            contype=_BIT_STATIC,
            name=f"tab{index}_{name}",
        )


def _add_parametric_tab(
    spec: mujoco.MjSpec, index: int, pose: np.ndarray, tab: PullTabParams
) -> None:
    """Visual mesh + hidden contact boxes of one parametric tab, all named ``tab{index}_*``."""
    vertices, faces = pulltab_mesh(tab)
    mesh = spec.add_mesh()
    mesh.name = f"tab{index}_mesh"
    mesh.uservert = vertices.ravel()
    mesh.userface = faces.ravel()
    rgba = [*tab.rgb, 1.0]
    geom = spec.worldbody.add_geom()
    geom.name = f"tab{index}_mesh"
    geom.type = mujoco.mjtGeom.mjGEOM_MESH
    geom.meshname = mesh.name
    geom.pos = pose[:3, 3]
    geom.quat = _quat(pose[:3, :3])
    geom.rgba = rgba
    geom.contype = 0  # visual only: MuJoCo would collide with the convex hull
    geom.conaffinity = 0
    for k, (centre, rotation, half) in enumerate(
        pulltab_collision_boxes(tab, _TAB_COLLISION_BOXES)
    ):
        box = _add_box(
            spec.worldbody,
            transform_points(pose, centre[None])[0],
            half,
            rgba,
            quat=_quat(pose[:3, :3] @ rotation),
            contype=_BIT_STATIC,
            name=f"tab{index}_contact{k}",
        )
        box.group = _TAB_COLLISION_GROUP


def _cable_geom(
    body: mujoco.MjsBody, start: list[float], end: list[float], rgba, config: SceneConfig, name: str
) -> None:
    geom = body.add_geom()
    geom.name = name
    geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
    geom.fromto = [*start, *end]
    geom.size = [config.cable_radius, 0.0, 0.0]
    geom.mass = config.cable_mass_per_length * config.cable_segment_length
    geom.rgba = rgba
    geom.friction = [config.cable_friction, 0.005, 0.0001]
    geom.condim = 3
    geom.contype = _BIT_CABLE
    geom.conaffinity = (
        _BIT_GRIPPER
        | (_BIT_CABLE if config.cable_cable_contacts else 0)
        | (_BIT_STATIC if config.cable_static_contacts else 0)
    )


def _add_cable(
    spec: mujoco.MjSpec, index: int, column: int, end: np.ndarray, side: int, config: SceneConfig
) -> tuple[_CableBuild, np.ndarray]:
    """Boot + capsule chain of one cable; returns its names and the built joint points."""
    seg = config.cable_segment_length
    boot_dir = np.array([0.0, -1.0, 0.0])
    module_front = np.array([config.column_x(column), -config.module_standout, config.top_row_z])
    boot_end = module_front + config.cable_boot_length * boot_dir
    points = fit_chain_to_length(
        boot_end, end, boot_dir, np.array([float(side), 0.0, 0.0]), seg, config.cable_slack
    )
    rgba = _CABLE_COLORS[index % len(_CABLE_COLORS)]

    # Boot: a static body at the boot end, x axis along -y; capsules of 1 cm behind it.
    boot = spec.worldbody.add_body()
    boot.name = f"cable{index}_boot"
    boot.pos = boot_end
    boot_frame = _rotation_x_to(boot_dir)
    boot.quat = _quat(boot_frame)
    n_boot = max(1, int(round(config.cable_boot_length / seg)))
    boot_step = config.cable_boot_length / n_boot
    for k in range(n_boot):
        _cable_geom(
            boot,
            [-(k + 1) * boot_step, 0, 0],
            [-k * boot_step, 0, 0],
            rgba,
            config,
            f"cable{index}_boot{k}",
        )
    boot_points = np.array([boot_end - (n_boot - k) * boot_step * boot_dir for k in range(n_boot)])

    build = _CableBuild(boot_points=boot_points)
    parent, parent_frame, parent_pos = boot, boot_frame, boot_end
    damping = config.cable_joint_stiffness * config.cable_damping_time
    for k, frame in enumerate(_frames_along(points, boot_dir)):
        body = parent.add_body()
        body.name = f"cable{index}_seg{k}"
        body.pos = parent_frame.T @ (points[k] - parent_pos)
        body.quat = _quat(parent_frame.T @ frame)
        joint = body.add_joint()
        joint.type = mujoco.mjtJoint.mjJNT_BALL
        joint.name = f"cable{index}_joint{k}"
        # MuJoCo 4 takes [linear, polynomial terms...]; we use the linear spring only.
        joint.stiffness = [config.cable_joint_stiffness, 0.0, 0.0]
        joint.damping = [damping, 0.0, 0.0]
        joint.armature = config.cable_armature
        _cable_geom(body, [0, 0, 0], [seg, 0, 0], rgba, config, f"cable{index}_cap{k}")
        build.body_names.append(body.name)
        parent, parent_frame, parent_pos = body, frame, points[k]

    spec.add_exclude(bodyname1=boot.name, bodyname2=build.body_names[0])
    hold = spec.add_equality()
    hold.name = f"cable{index}_bundle"
    hold.type = mujoco.mjtEq.mjEQ_CONNECT
    hold.objtype = mujoco.mjtObj.mjOBJ_BODY
    hold.name1 = build.body_names[-1]
    hold.name2 = "world"
    hold.data[0:3] = [seg, 0.0, 0.0]
    # MuJoCo's default 20 ms (our default too) is a soft hold on a chain this light; see
    # SceneConfig.bundle_hold_timeconst for what stiffer holds do.
    hold.solref = [config.bundle_hold_timeconst, 1.0]
    return build, points


def _add_gripper(spec: mujoco.MjSpec, config: SceneConfig) -> None:
    body = spec.worldbody.add_body()
    body.name = "gripper"
    body.gravcomp = 1.0
    for axis_name, axis in zip("xyz", np.eye(3)):
        joint = body.add_joint()
        joint.name = f"gripper_{axis_name}"
        joint.type = mujoco.mjtJoint.mjJNT_SLIDE
        joint.axis = axis
        actuator = spec.add_actuator()
        actuator.name = f"gripper_servo_{axis_name}"
        actuator.target = joint.name
        actuator.trntype = mujoco.mjtTrn.mjTRN_JOINT
        kv = 2.0 * np.sqrt(config.gripper_kp * config.gripper_mass)  # critical damping
        actuator.set_to_position(kp=config.gripper_kp, kv=kv)
    width, length, height = config.gripper_size
    geom = _add_box(
        body,
        [0.0, -0.5 * length, 0.0],
        [0.5 * width, 0.5 * length, 0.5 * height],
        [0.2, 0.9, 0.3, 0.6],
        contype=_BIT_GRIPPER,
        conaffinity=_BIT_CABLE,
        name="gripper_box",
    )
    geom.mass = config.gripper_mass
    geom.group = _GRIPPER_GROUP  # hidden in perception renders (the robot looks first)
    geom.friction = [config.cable_friction, 0.005, 0.0001]
    geom.condim = 3
    # The gripper's contact parameters win (priority) in its contacts: a stiffer contact
    # (time constant contact_timeconst instead of MuJoCo's 20 ms) keeps the 1 mm capsules
    # from sinking into the box when the servo presses a taut cable.
    geom.priority = 1
    geom.solref = [config.contact_timeconst, 1.0]


def _set_options(spec: mujoco.MjSpec, config: SceneConfig) -> None:
    option = spec.option
    option.timestep = config.timestep
    option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    option.solver = {
        "newton": mujoco.mjtSolver.mjSOL_NEWTON,
        "cg": mujoco.mjtSolver.mjSOL_CG,
        "pgs": mujoco.mjtSolver.mjSOL_PGS,
    }[config.solver]
    option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    option.iterations = config.solver_iterations
    option.ls_iterations = config.solver_ls_iterations
    spec.modelname = "tabgrasp_switch"


def _build_spec(layout: _Layout, config: SceneConfig) -> tuple[mujoco.MjSpec, list[_CableBuild]]:
    spec = mujoco.MjSpec()
    _set_options(spec, config)
    light = spec.worldbody.add_light()
    light.pos = [0.0, -0.4, 0.4]
    light.dir = [0.0, 0.7, -0.7]
    _add_panel(spec, config)
    builds = []
    for index, column in enumerate(layout.occupied_ports):
        is_target = column == layout.target_port
        tab = None if layout.tab_params is None else layout.tab_params[index]
        _add_transceiver(spec, index, column, layout.tab_droop[index], is_target, config, tab)
        build, _ = _add_cable(
            spec, index, column, layout.cable_ends[index], int(layout.cable_side[index]), config
        )
        builds.append(build)
    _add_gripper(spec, config)
    _add_render_cameras(spec)
    return spec, builds


def _add_render_cameras(spec: mujoco.MjSpec) -> None:
    """The gantry's two cameras; render() moves them (model.cam_pos / cam_quat)."""
    for name in RIG_CAMERA_NAMES:
        camera = spec.worldbody.add_camera()
        camera.name = name
        camera.pos = _PARK_POSITION
    spec.visual.global_.offwidth, spec.visual.global_.offheight = _OFFSCREEN_SIZE
    # Depth is read back as float32 between znear and zfar (fractions of the model extent):
    # a near plane of a few mm and a far plane of a few metres keep mm resolution at 0.2 m.
    spec.visual.map.znear = 0.005
    spec.visual.map.zfar = 5.0


# ====================================================================== the scene
class Scene:
    """A built, settled scene plus the gripper interface the benchmark drives.

    Create it with :func:`make_scene`. Cables are indexed like ``occupied_ports``.

    Attributes
    ----------
    seed : int
    config : SceneConfig
    model : mujoco.MjModel
    data : mujoco.MjData
    target_port : int
        Top-row column of the target transceiver.
    occupied_ports : list of int
        Populated top-row columns, ascending.
    target_cable : int
        Index of the target's cable.
    keypoints : (n_cables, 5, 3) array
        k1..k5 of every pull tab: :func:`tab_keypoints` for the box tabs (lower surface),
        :func:`tabgrasp.sim.pulltab.pulltab_keypoints` placed by the hinge pose for
        parametric tabs (mid-surface).
    tab_params : tuple of PullTabParams or None
        The parametric tabs, indexed like the cables; None for the box tabs.
    tab_poses : (n_cables, 4, 4) array or None
        T_world_tab of each parametric tab (its hinge frame); None for the box tabs.
    pp, pf, p0 : (3,) arrays
        Pre-grasp goal k5 - (0, 0, pregrasp_drop); final grasp (midpoint of k1, k2 in x, y,
        with z = pp.z); start. p0 = (pp.x, y0, pp.z + start_height), where y0 is the
        largest y (0.5 mm steps) between the crop's front bound + 2 mm and pp.y such that
        the gripper box at p0 overlaps no capsule and every cable centre-line point (1 mm
        resampled) inside the crop, with |x - pp.x| < width / 2 + start_clearance_x and z
        between the box bottom at pp and the box top at p0, lies more than a cable radius
        beyond y0 (the gripper starts in front of every cable it could meet on its way
        down and in to pp). If no y0 works, the same search is repeated 4, 8, ... mm
        higher while the box stays inside the crop, then without the lane rule (only no
        overlap), first at x = pp.x and then shifted sideways by up to 1 cm; if that fails
        too, p0 = (pp.x, crop front + 2 mm, pp.z + start_height) and ``p0_is_free`` is
        False.
    p0_is_free : bool
        Whether p0 was found free of cables.
    crop_center, crop_size : (3,) arrays
        The planner's crop box (centre pp + crop_center_offset).
    gripper_size : (3,) array
        Full box extents (width x, length y, height z).
    bundle_centers : (2, 3) array
        Left and right bundle cylinder centres (axis along x).
    cable_ends : (n_cables, 3) array
        Bundle points the cable ends are held at.
    settle_steps : int
        Steps the settling took.
    """

    def __init__(
        self,
        seed: int,
        config: SceneConfig,
        layout: _Layout,
        model: mujoco.MjModel,
        builds: list[_CableBuild],
    ) -> None:
        self.seed = seed
        self.config = config
        self.model = model
        self.data = mujoco.MjData(model)
        self.target_port = layout.target_port
        self.occupied_ports = list(layout.occupied_ports)
        self.target_cable = self.occupied_ports.index(layout.target_port)
        self.bundle_centers = layout.bundle_centers.copy()
        self.cable_ends = layout.cable_ends.copy()
        self.gripper_size = np.array(config.gripper_size, dtype=float)
        self.tab_params = layout.tab_params
        if layout.tab_params is None:
            self.tab_poses = None
            self.keypoints = np.array(
                [
                    tab_keypoints(config.column_x(c), config, d)
                    for c, d in zip(self.occupied_ports, layout.tab_droop)
                ]
            )
        else:
            self.tab_poses = np.array(
                [
                    _parametric_tab_pose(config.column_x(c), config, d)
                    for c, d in zip(self.occupied_ports, layout.tab_droop)
                ]
            )
            self.keypoints = np.array(
                [
                    transform_points(pose, pulltab_keypoints(tab))
                    for pose, tab in zip(self.tab_poses, layout.tab_params)
                ]
            )
        self._index_model(builds)
        self._compute_goals()
        self.settle_steps = self._settle()
        self._settled_state = self._get_state()
        self._settled_points = [p.copy() for p in self.cable_points()]
        self.p0 = self._choose_start()
        self.reset()

    # ------------------------------------------------------------------ indexing
    def _index_model(self, builds: list[_CableBuild]) -> None:
        model = self.model
        self._boot_points = [b.boot_points for b in builds]
        self._cable_bodies = [np.array([model.body(n).id for n in b.body_names]) for b in builds]
        self._gripper_body = model.body("gripper").id
        self._gripper_geom = model.geom("gripper_box").id
        self._gripper_qpos = np.array([model.joint(f"gripper_{a}").qposadr[0] for a in "xyz"])
        self._gripper_qvel = np.array([model.joint(f"gripper_{a}").dofadr[0] for a in "xyz"])
        self._gripper_ctrl = np.array([model.actuator(f"gripper_servo_{a}").id for a in "xyz"])
        self._cable_dofs = np.setdiff1d(np.arange(model.nv), self._gripper_qvel)
        # geom id -> cable index (-1 for geoms that are not part of a cable)
        self._geom_cable = np.full(model.ngeom, -1, dtype=int)
        # geom id -> transceiver index of a pull tab piece (-1 otherwise)
        self._geom_tab = np.full(model.ngeom, -1, dtype=int)
        for geom_id in range(model.ngeom):
            name = model.geom(geom_id).name
            for prefix, table in (("cable", self._geom_cable), ("tab", self._geom_tab)):
                if name.startswith(prefix) and "_" in name:
                    table[geom_id] = int(name[len(prefix) : name.index("_")])

    def _compute_goals(self) -> None:
        config = self.config
        k = self.keypoints[self.target_cable]
        self.pp = k[4] - np.array([0.0, 0.0, config.pregrasp_drop])
        self.pf = np.array([0.5 * (k[0, 0] + k[1, 0]), 0.5 * (k[0, 1] + k[1, 1]), self.pp[2]])
        self.crop_size = np.array(config.crop_size, dtype=float)
        self.crop_center = self.pp + np.array(config.crop_center_offset, dtype=float)

    # ------------------------------------------------------------------ state
    _STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION

    def _get_state(self) -> np.ndarray:
        state = np.empty(mujoco.mj_stateSize(self.model, self._STATE_SPEC))
        mujoco.mj_getState(self.model, self.data, state, self._STATE_SPEC)
        return state

    def _reset_statistics(self) -> None:
        self._steps = 0
        self._peak_force = 0.0
        self._min_gripper_contact_dist = np.inf
        self._unstable = False

    def _settle(self) -> int:
        """Run gravity settling with the gripper parked; returns the steps taken."""
        self._teleport_gripper(_PARK_POSITION)
        model, data = self.model, self.data
        max_steps = int(np.ceil(self.config.settle_time / model.opt.timestep))
        min_steps = int(np.ceil(_MIN_SETTLE_TIME / model.opt.timestep))
        for step in range(1, max_steps + 1):
            mujoco.mj_step(model, data)
            if step >= min_steps and step % _SETTLE_CHECK_EVERY == 0:
                speed = np.abs(data.qvel[self._cable_dofs]).max(initial=0.0)
                if speed < self.config.settle_velocity_tol:
                    break
        data.time = 0.0
        return step

    def reset(self) -> None:
        """Restore the settled state and put the gripper (at rest) at p0."""
        mujoco.mj_setState(self.model, self.data, self._settled_state, self._STATE_SPEC)
        # mj_setState keeps the warning counters; a warning of an earlier run must not make
        # this one look unstable.
        self.data.warning.number[:] = 0
        self.data.warning.lastinfo[:] = 0
        self._teleport_gripper(self.p0)
        self._reset_statistics()

    def _teleport_gripper(self, tip: np.ndarray) -> None:
        self.data.qpos[self._gripper_qpos] = tip
        self.data.qvel[self._gripper_qvel] = 0.0
        self.data.ctrl[self._gripper_ctrl] = tip
        mujoco.mj_forward(self.model, self.data)

    def place_gripper(self, tip: np.ndarray) -> None:
        """Teleport the gripper tip (no physics step; cables stay where they are).

        For tests and for constructing states for :meth:`evaluate`.

        Parameters
        ----------
        tip : (3,) array
        """
        self._teleport_gripper(_check_point(tip, "tip"))

    # ------------------------------------------------------------------ queries
    @property
    def n_cables(self) -> int:
        return len(self.occupied_ports)

    @property
    def gripper_tip(self) -> np.ndarray:
        """(3,) current simulated tip position."""
        return self.data.qpos[self._gripper_qpos].copy()

    def cable_points(self) -> list[np.ndarray]:
        """Current joint positions of every cable chain, both ends included.

        Returns
        -------
        list of (M_i, 3) arrays
            Module front, boot joints, every ball joint, and the held end, 1 cm apart.
        """
        xpos, xmat = self.data.xpos, self.data.xmat
        seg = self.config.cable_segment_length
        result = []
        for boot, bodies in zip(self._boot_points, self._cable_bodies):
            last = bodies[-1]
            end = xpos[last] + seg * xmat[last].reshape(3, 3)[:, 0]
            result.append(np.vstack([boot, xpos[bodies], end]))
        return result

    def gripper_box(self, tip: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Corners (min, max), each (3,), of the gripper box with its tip at ``tip``."""
        tip = self.gripper_tip if tip is None else tip
        width, length, height = self.gripper_size
        low = tip + np.array([-0.5 * width, -length, -0.5 * height])
        high = tip + np.array([0.5 * width, 0.0, 0.5 * height])
        return low, high

    # ------------------------------------------------------------------ start pose
    def _choose_start(self) -> np.ndarray:
        """p0 by the rule in the class docstring, with bounded fallbacks.

        Heights pp.z + start_height, then 4 mm higher steps while the box stays in the
        crop. First pass: the lane rule and no overlap; then no overlap only, at x = pp.x
        and then shifted sideways by 2, 4, ... 10 mm (nearest first); last resort:
        (pp.x, crop front + 2 mm, pp.z + start_height), flagged by ``p0_is_free = False``.
        """
        config = self.config
        height = self.gripper_size[2]
        crop_top = (self.crop_center + 0.5 * self.crop_size)[2]
        heights = np.arange(self.pp[2] + config.start_height, crop_top - 0.5 * height + 1e-9, 0.004)
        heights = heights if heights.size else np.array([self.pp[2] + config.start_height])
        points = np.vstack([resample_polyline(p, 0.001) for p in self.cable_points()])
        starts, ends = self._all_segments()
        shifts = [0.0]
        for shift in np.arange(0.002, 0.0101, 0.002):  # sideways, nearest first
            shifts += [shift, -shift]
        passes = [(True, 0.0)] + [(False, shift) for shift in shifts]
        for use_lane, shift in passes:
            for z0 in heights:
                tip = self._start_at_height(z0, shift, points, starts, ends, use_lane)
                if tip is not None:
                    self.p0_is_free = True
                    return tip
        self.p0_is_free = False
        y_front = (self.crop_center - 0.5 * self.crop_size)[1] + 0.002
        return np.array([self.pp[0], y_front, self.pp[2] + config.start_height])

    def _start_at_height(
        self,
        z0: float,
        shift: float,
        points: np.ndarray,
        starts: np.ndarray,
        ends: np.ndarray,
        use_lane: bool,
    ) -> np.ndarray | None:
        """Largest free y0 at x = pp.x + shift, height z0 (0.5 mm steps, pp.y to front)."""
        config = self.config
        width, _, height = self.gripper_size
        r = config.cable_radius
        crop_low = self.crop_center - 0.5 * self.crop_size
        crop_high = self.crop_center + 0.5 * self.crop_size
        # The lane: cable points the gripper could meet on its way from p0 down and in to
        # pp (x within the widened footprint, z between the box bottom at pp and the box
        # top at p0); the gripper must start in front of all of them.
        in_lane = (
            np.all((points >= crop_low) & (points <= crop_high), axis=1)
            & (np.abs(points[:, 0] - self.pp[0]) < 0.5 * width + config.start_clearance_x)
            & (points[:, 2] >= self.pp[2] - 0.5 * height)
            & (points[:, 2] <= z0 + 0.5 * height)
        )
        lane_front = points[in_lane, 1].min() if use_lane and in_lane.any() else np.inf
        y_front = crop_low[1] + 0.002
        n_candidates = int(np.floor((self.pp[1] - y_front) / _P0_SEARCH_STEP)) + 1
        for k in range(max(n_candidates, 0)):
            tip = np.array([self.pp[0] + shift, self.pp[1] - k * _P0_SEARCH_STEP, z0])
            if lane_front <= tip[1] + r:
                continue
            low, high = self.gripper_box(tip)
            if not segments_inside_box(starts, ends, low - r, high + r).any():
                return tip
        return None

    def _all_segments(self) -> tuple[np.ndarray, np.ndarray]:
        """(S, 3) start and end points of every capsule of every cable."""
        polylines = self.cable_points()
        starts = np.vstack([p[:-1] for p in polylines])
        ends = np.vstack([p[1:] for p in polylines])
        return starts, ends

    # ------------------------------------------------------------------ motion
    def move_gripper(self, path: np.ndarray) -> None:
        """Drive the tip along a polyline at ``config.gripper_speed``, physics running.

        The servo target starts at the current target (p0 after :meth:`reset`), goes to
        ``path[0]`` and then along the path, resampled by arc length (one sample per
        step), then holds the last point for ``config.hold_time``. Contact statistics
        accumulate until the next :meth:`reset`, so the method can be called repeatedly.

        Parameters
        ----------
        path : (T, 3) array
            Tip positions, T >= 1, finite; total length <= ``config.max_path_length``.
        """
        path = _check_path(path)
        polyline = np.vstack([self.data.ctrl[self._gripper_ctrl], path])
        keep = np.concatenate([[True], np.linalg.norm(np.diff(polyline, axis=0), axis=1) > 0])
        polyline = polyline[keep]
        length = float(np.linalg.norm(np.diff(polyline, axis=0), axis=1).sum())
        if length > self.config.max_path_length:
            raise ValueError(
                f"path length {length:.3f} m exceeds "
                f"config.max_path_length = {self.config.max_path_length} m"
            )
        step = self.config.gripper_speed * self.model.opt.timestep
        targets = resample_polyline(polyline, step)[1:]
        hold = int(np.ceil(self.config.hold_time / self.model.opt.timestep))
        for target in targets:
            self._step_towards(target)
        for _ in range(hold):
            self._step_towards(polyline[-1])

    def _step_towards(self, target: np.ndarray) -> None:
        self.data.ctrl[self._gripper_ctrl] = target
        mujoco.mj_step(self.model, self.data)
        self._steps += 1
        self._record_contacts()

    def _record_contacts(self) -> None:
        """Update peak gripper-obstacle force and deepest gripper contact of this step."""
        data = self.data
        if data.ncon == 0:
            return
        contact = data.contact
        geoms = contact.geom
        with_gripper = (geoms == self._gripper_geom).any(axis=1)
        if not with_gripper.any():
            return
        others = geoms[with_gripper].sum(axis=1) - self._gripper_geom
        cable = self._geom_cable[others]
        dist = contact.dist[with_gripper]
        self._min_gripper_contact_dist = min(self._min_gripper_contact_dist, float(dist.min()))
        obstacle = (cable >= 0) & (cable != self.target_cable)
        address = contact.efc_address[with_gripper][obstacle]
        address = address[address >= 0]
        if address.size:
            # Pyramidal cone, condim 3: the normal force is the sum of the 4 facet forces.
            rows = address[:, None] + np.arange(4)
            force = float(data.efc_force[rows].sum())
            self._peak_force = max(self._peak_force, force)

    def execute(self, trajectory: np.ndarray) -> Outcome:
        """reset(), move_gripper(trajectory), evaluate()."""
        trajectory = _check_path(trajectory)
        self.reset()
        self.move_gripper(trajectory)
        return self.evaluate()

    # ------------------------------------------------------------------ evaluation
    def obstacles_above(self, tip: np.ndarray | None = None) -> list[int]:
        """Obstacle cables with a capsule above the gripper's top face in its footprint."""
        low, high = self.gripper_box(tip)
        above = []
        for index, points in enumerate(self.cable_points()):
            if index == self.target_cable:
                continue
            if segments_above_box_top(
                points[:-1], points[1:], self.config.cable_radius, low, high
            ).any():
                above.append(index)
        return above

    def is_physically_sane(self) -> bool:
        """See :class:`Outcome` ``physically_sane``."""
        data = self.data
        if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
            return False
        if data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:
            return False
        if np.abs(data.qvel[self._cable_dofs]).max(initial=0.0) > _UNSTABLE_SPEED:
            return False
        if self._min_gripper_contact_dist < -self.config.cable_radius:
            return False
        starts, ends = self._all_segments()
        low, high = self.gripper_box()
        return not segments_inside_box(starts, ends, low, high, tolerance=1e-6).any()

    def evaluate(self, goal: np.ndarray | None = None) -> Outcome:
        """Success check of the paper on the current simulated state.

        Parameters
        ----------
        goal : (3,) array, optional
            Goal for the tip-error test; p_p by default.
        """
        goal = self.pp if goal is None else _check_point(goal, "goal")
        sane = self.is_physically_sane()
        finite = bool(np.isfinite(self.data.qpos).all())
        tip = self.gripper_tip
        tip_error = float(np.linalg.norm(tip - goal)) if finite else float("nan")
        above = self.obstacles_above(tip) if finite else []
        if not sane:
            reason = "unstable"
        elif tip_error >= _SUCCESS_TOLERANCE:
            reason = "tip_error"
        elif above:
            reason = "obstacle_above"
        else:
            reason = "success"
        return Outcome(
            success=reason == "success",
            reason=reason,
            tip_error=tip_error,
            obstacles_above=above,
            peak_contact_force=self._peak_force,
            max_obstacle_displacement=(
                self._max_obstacle_displacement() if finite else float("nan")
            ),
            max_end_drift=self._max_end_drift() if finite else float("nan"),
            physically_sane=sane,
            sim_steps=self._steps,
            sim_time_s=self._steps * float(self.model.opt.timestep),
        )

    # ------------------------------------------------------------------ rendering
    def render(
        self,
        pose: np.ndarray,
        rig: StereoRig | None = None,
        appearance: Appearance | None = None,
        show_gripper: bool = False,
    ) -> list[View]:
        """Render both gantry cameras at a rig pose, offscreen on the CPU.

        Parameters
        ----------
        pose : (4, 4) array
            T_world_rig (see :func:`tabgrasp.rig.gantry_pose`).
        rig : StereoRig, optional
            Camera geometry and image size; defaults to ``StereoRig()``.
        appearance : Appearance, optional
            Colours and light for this render; None renders the protocol's colours.
        show_gripper : bool
            The gripper is hidden by default: the robot looks before it reaches in.

        Returns
        -------
        list of View
            Left and right camera: RGB, depth, geom / cable / tab ids and the Camera.
        """
        rig = StereoRig() if rig is None else rig
        if not isinstance(rig, StereoRig):
            raise ValueError("rig must be a StereoRig")
        width, height = _OFFSCREEN_SIZE
        if rig.width > width or rig.height > height:
            raise ValueError(f"rig images must be at most {width} x {height} pixels")
        cameras = rig.cameras(pose)  # validates the pose
        self._apply_appearance(Appearance() if appearance is None else appearance)
        renderer = self._renderer(rig.width, rig.height)
        option = mujoco.MjvOption()
        option.geomgroup[_GRIPPER_GROUP] = 1 if show_gripper else 0
        views = []
        for name, camera in zip(RIG_CAMERA_NAMES, cameras):
            camera_id = self.model.camera(name).id
            self.model.cam_pos[camera_id] = camera.center
            self.model.cam_quat[camera_id] = mujoco_camera_quat(camera.T_world_camera[:3, :3])
            self.model.cam_fovy[camera_id] = rig.fovy_deg
            mujoco.mj_camlight(self.model, self.data)
            views.append(self._render_view(renderer, camera_id, option, camera))
        return views

    def _renderer(self, width: int, height: int) -> mujoco.Renderer:
        cached = getattr(self, "_cached_renderer", None)
        if cached is not None and (cached.width, cached.height) == (width, height):
            return cached
        if cached is not None:
            cached.close()
        self._cached_renderer = new_renderer(self.model, height, width)
        return self._cached_renderer

    def _render_view(self, renderer, camera_id: int, option, camera) -> View:
        renderer.update_scene(self.data, camera=camera_id, scene_option=option)
        rgb = renderer.render().copy()
        renderer.enable_depth_rendering()
        depth = renderer.render().astype(np.float32)
        renderer.disable_depth_rendering()
        renderer.enable_segmentation_rendering()
        segmentation = renderer.render()
        renderer.disable_segmentation_rendering()
        is_geom = segmentation[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
        geom_ids = np.where(is_geom, segmentation[..., 0], -1).astype(np.int32)
        depth[geom_ids < 0] = 0.0
        lookup = np.append(self._geom_cable, -1).astype(np.int16)  # index -1 -> -1
        tab_lookup = np.append(self._geom_tab, -1).astype(np.int16)
        return View(
            camera=camera,
            rgb=rgb,
            depth=depth,
            geom_ids=geom_ids,
            cable_ids=lookup[geom_ids],
            tab_ids=tab_lookup[geom_ids],
        )

    def _apply_appearance(self, appearance: Appearance) -> None:
        model = self.model
        if not hasattr(self, "_default_rgba"):
            self._default_rgba = model.geom_rgba.copy()
            self._default_light = (
                model.light_dir.copy(),
                model.light_diffuse.copy(),
                model.vis.headlight.ambient.copy(),
            )
        model.geom_rgba[:] = self._default_rgba
        model.light_dir[:], model.light_diffuse[:], model.vis.headlight.ambient[:] = (
            a.copy() for a in self._default_light
        )
        n = self.n_cables
        for name, colours, ids in (
            ("cable_rgb", appearance.cable_rgb, self._geom_cable),
            ("tab_rgb", appearance.tab_rgb, self._geom_tab),
        ):
            if colours is None:
                continue
            colours = np.asarray(colours, dtype=float)
            if colours.shape != (n, 3):
                raise ValueError(f"appearance.{name} must have shape ({n}, 3)")
            for geom_id in np.flatnonzero(ids >= 0):
                if (
                    name == "tab_rgb"
                    and appearance.keep_target_red
                    and (ids[geom_id] == self.target_cable)
                ):
                    continue
                model.geom_rgba[geom_id, :3] = colours[ids[geom_id]]
        if appearance.panel_rgb is not None:
            model.geom_rgba[model.geom("panel").id, :3] = appearance.panel_rgb
        if appearance.light_dir is not None:
            model.light_dir[0] = appearance.light_dir
            model.light_diffuse[0] = appearance.light_diffuse
            model.vis.headlight.ambient[:] = appearance.ambient

    def _max_end_drift(self) -> float:
        ends = np.array([points[-1] for points in self.cable_points()])
        return float(np.linalg.norm(ends - self.cable_ends, axis=1).max())

    def _max_obstacle_displacement(self) -> float:
        largest = 0.0
        for index, (now, settled) in enumerate(zip(self.cable_points(), self._settled_points)):
            if index != self.target_cable:
                largest = max(largest, float(np.linalg.norm(now - settled, axis=1).max()))
        return largest


# ====================================================================== input checks
def _check_point(point: object, name: str) -> np.ndarray:
    array = np.asarray(point, dtype=float)
    if array.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite")
    return array.copy()


def _check_path(path: object) -> np.ndarray:
    try:
        array = np.asarray(path, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"path must be a (T, 3) float array: {error}") from None
    if array.ndim != 2 or array.shape[1] != 3 or array.shape[0] < 1:
        raise ValueError(f"path must have shape (T, 3) with T >= 1, got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError("path must be finite (no NaN or inf)")
    return np.ascontiguousarray(array)


# ====================================================================== factory
def make_scene(seed: int, config: SceneConfig | None = None) -> Scene:
    """Build, compile and settle a random scene.

    Parameters
    ----------
    seed : int
        Non-negative; the same seed and config give a bit-identical model and settled state.
    config : SceneConfig, optional
        Defaults to ``SceneConfig()``.

    Returns
    -------
    Scene
        Settled, with the gripper at rest at p0.
    """
    seed = _check_seed(seed)
    if config is None:
        config = SceneConfig()
    elif not isinstance(config, SceneConfig):
        raise ValueError(f"config must be a SceneConfig, got {type(config).__name__}")
    layout = _sample_layout(seed, config)
    spec, builds = _build_spec(layout, config)
    model = spec.compile()
    return Scene(seed, config, layout, model, builds)
