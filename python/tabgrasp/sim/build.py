"""Building a scene's MuJoCo model with ``mujoco.MjSpec`` (no XML) from its layout.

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
  squeezed at build; :mod:`.layout`).
* Cables: a rigid 2 cm connector boot (two fixed 1 cm capsules) along -y from the module
  front centre, then a chain of 1 cm / 1 mm-radius capsules, each a body nested in the
  previous one with a ball joint at its start, spring k = EI / L towards the spline shape it
  was built in. The chain follows a cubic Hermite spline from the boot end to a random point
  in the nearest bundle cylinder; the spline is lengthened by ``cable_slack`` and then
  reshaped so a whole number of 1 cm chords spans it exactly (no stretch at build). The last
  capsule's end is held at the bundle point by an equality 'connect' to the world.
  Under ``SceneConfig(physics="faithful")`` (docs/decisions/0019) each cable's slack is its
  own and exact (whole capsules and a shorter last one ending at the tie point), and the end
  is held stiffly (2 steps) to a light tie body on three slide joints: along the tie axis with
  a friction loss of ``tie_slip_force`` within +-``tie_slide_range``, across it +-``tie_play``.
* Bundles: cylinders of radius 1.5 cm at x = -/+ 18 * pitch / 2, y = -8 cm, z = top row
  + U[-1, 1] cm. Their axis is along x: a tie at the switch edge is passed by the cables
  travelling sideways along the rows, so the cable's end tangent is +-x. At y = -6 cm the
  edge-port cables would end closer than two capsules to their boot (their bundle lies 1 cm
  to the side and 1-4 cm ahead).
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

Physics (:class:`tabgrasp.sim.SceneConfig`): implicitfast, Newton (20 iterations, 10
line-search), pyramidal cones, 1 ms step, ball-joint armature giving a 14-step spring period,
damping 20 ms * k, gripper contacts with a 2 ms solref, cable-cable and cable-static contacts
on (why: ``docs/design.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from .config import SceneConfig
from .geometry import (
    fit_chain_exact,
    fit_chain_to_length,
    frames_along,
    nominal_chain_length,
    quat_wxyz,
    rotation_x_to,
)
from .layout import Layout, parametric_tab_pose, tab_frame
from .pulltab import PullTabParams, transform_points
from .pulltab_meshing import pulltab_collision_boxes, pulltab_mesh
from .render import GRIPPER_GROUP, OFFSCREEN_SIZE, RIG_CAMERA_NAMES
from .reseat_build import add_jaws, add_module_body

__all__ = ["CableBuild", "PARK_POSITION", "build_spec"]

# Collision bits: a pair collides when (contype1 & conaffinity2) or (contype2 & conaffinity1).
_BIT_STATIC = 1
_BIT_GRIPPER = 2
_BIT_CABLE = 4
PARK_POSITION = np.array([0.0, -0.35, 0.15])  # gripper far from everything while settling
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


_TARGET_TAB_COLOR = (0.9, 0.05, 0.05, 1.0)
_TAB_COLOR = (0.10, 0.25, 0.80, 1.0)
_TAB_COLLISION_BOXES = 6  # chord sag under 0.06 mm for a 30 degree bend
_TAB_COLLISION_GROUP = 4  # MjvOption draws groups 0-2 only: contact boxes stay unseen


@dataclass
class CableBuild:
    """Names and static geometry of one cable, recorded while building the spec."""

    boot_points: np.ndarray  # (2, 3) module front, boot middle
    body_names: list[str] = field(default_factory=list)
    hold_name: str = ""  # the equality holding the end (at the world or at the tie body)
    grip: float = 0.0  # distance along the last capsule's axis to the held point, m
    tie_joints: list[str] = field(default_factory=list)  # slide, play, play ('faithful')
    nominal_length: float = 0.0  # chord length of the routing spline, m
    length: float = 0.0  # chain length from the boot's end to the held point, m
    slack_requested: float = 0.0  # fraction


# 'faithful' tie: impedance of the hold and the slide limits (d0, dwidth, width): 0.99 at
# once; a pull along the cable then moves the end about 0.5 mm/N at 1 ms (measured).
_TIE_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
# The friction loss: a soft friction creeps under any load below the slip force, at
# v = f (1 - d) / (d m b) (m the slide's inertia, b = 2 / (d tie_timeconst)): 3 mm/s at
# 0.3 N with d = 0.99 and a 1 g tie; MuJoCo's hardest impedance, 0.9999, makes it 0.03 mm/s.
_TIE_FRICTION_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
_TIE_PLAY_DAMPING = 1.0  # N s/m on the sideways play (overdamped: m / b = 1 ms)
_TIE_SLIDE_DAMPING = 0.1  # N s/m along the tie (0.005 N at the gripper's 5 cm/s)
_TIE_GROUP = 4  # the tie's mass-carrying sphere stays unseen (MjvOption draws 0-2)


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
) -> tuple[mujoco.MjsBody, np.ndarray]:
    """The module, its tab and (for the caller's cable boot) the body they are built on
    with its origin: the world, or under ``config.reseat`` the module's slide body."""
    x = config.column_x(column)
    centre = np.array([x, -0.5 * config.module_standout, config.top_row_z])
    if config.reseat is None:
        world, origin = spec.worldbody, np.zeros(3)
    else:
        world, origin = add_module_body(spec, index, centre, config), centre
    _add_box(
        world,
        centre - origin,
        [0.5 * config.module_width, 0.5 * config.module_standout, 0.5 * config.module_height],
        [0.72, 0.72, 0.75, 1.0],
        contype=_BIT_STATIC,
        name=f"module{index}",
    )
    if tab is not None:
        pose = parametric_tab_pose(x, config, droop)
        pose[:3, 3] -= origin
        _add_parametric_tab(world, spec, index, pose, tab)
        return world, origin
    pivot, along, normal = tab_frame(x, config, droop)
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
            centre - origin + distance * along + [x_offset, 0.0, 0.0],
            [half_width, half_length, 0.5 * t],
            rgba,
            quat=quat,
            contype=_BIT_STATIC,
            name=f"tab{index}_{name}",
        )
    return world, origin


def _add_parametric_tab(
    body: mujoco.MjsBody, spec: mujoco.MjSpec, index: int, pose: np.ndarray, tab: PullTabParams
) -> None:
    """Visual mesh + hidden contact boxes of one parametric tab, all named ``tab{index}_*``,
    on ``body`` (``pose`` in its frame)."""
    vertices, faces = pulltab_mesh(tab)
    mesh = spec.add_mesh()
    mesh.name = f"tab{index}_mesh"
    mesh.uservert = vertices.ravel()
    mesh.userface = faces.ravel()
    rgba = [*tab.rgb, 1.0]
    geom = body.add_geom()
    geom.name = f"tab{index}_mesh"
    geom.type = mujoco.mjtGeom.mjGEOM_MESH
    geom.meshname = mesh.name
    geom.pos = pose[:3, 3]
    geom.quat = quat_wxyz(pose[:3, :3])
    geom.rgba = rgba
    geom.contype = 0  # visual only: MuJoCo would collide with the convex hull
    geom.conaffinity = 0
    for k, (centre, rotation, half) in enumerate(
        pulltab_collision_boxes(tab, _TAB_COLLISION_BOXES)
    ):
        box = _add_box(
            body,
            transform_points(pose, centre[None])[0],
            half,
            rgba,
            quat=quat_wxyz(pose[:3, :3] @ rotation),
            contype=_BIT_STATIC,
            name=f"tab{index}_contact{k}",
        )
        box.group = _TAB_COLLISION_GROUP


def _cable_geom(
    body: mujoco.MjsBody, start: list[float], end: list[float], rgba, config: SceneConfig, name: str
) -> mujoco.MjsGeom:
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
    return geom


def _add_cable(
    spec: mujoco.MjSpec,
    index: int,
    column: int,
    end: np.ndarray,
    side: int,
    config: SceneConfig,
    slack: float | None = None,
    module: tuple[mujoco.MjsBody, np.ndarray] | None = None,
) -> tuple[CableBuild, np.ndarray]:
    """Boot + capsule chain of one cable and its hold; returns its names and the built
    joint points. ``slack`` ('faithful' only; default ``config.cable_slack``) is realised
    exactly: whole capsules and a shorter last one ending at the tie. ``module`` is the
    body the boot is fixed to and its origin (default: the world)."""
    seg = config.cable_segment_length
    slack = config.cable_slack if slack is None else float(slack)
    boot_dir = np.array([0.0, -1.0, 0.0])
    end_dir = np.array([float(side), 0.0, 0.0])
    module_front = np.array([config.column_x(column), -config.module_standout, config.top_row_z])
    boot_end = module_front + config.cable_boot_length * boot_dir
    if config.physics == "paper-replication":
        points = fit_chain_to_length(boot_end, end, boot_dir, end_dir, seg, config.cable_slack)
        nominal = nominal_chain_length(boot_end, end, boot_dir, end_dir, seg)
        length = seg * (len(points) - 1)
    else:
        points, nominal, length = fit_chain_exact(boot_end, end, boot_dir, end_dir, seg, slack)
    rgba = _CABLE_COLORS[index % len(_CABLE_COLORS)]

    # Boot: a static body at the boot end, x axis along -y; capsules of 1 cm behind it.
    parent_body, origin = module if module is not None else (spec.worldbody, np.zeros(3))
    boot = parent_body.add_body()
    boot.name = f"cable{index}_boot"
    boot.pos = boot_end - origin
    boot_frame = rotation_x_to(boot_dir)
    boot.quat = quat_wxyz(boot_frame)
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

    build = CableBuild(
        boot_points=boot_points, nominal_length=nominal, length=length, slack_requested=slack
    )
    parent, parent_frame, parent_pos = boot, boot_frame, boot_end
    damping = config.cable_joint_stiffness * config.cable_damping_time
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    if config.physics == "paper-replication":
        lengths[:] = seg  # bit for bit: every capsule exactly one segment long
    for k, frame in enumerate(frames_along(points, boot_dir)):
        body = parent.add_body()
        body.name = f"cable{index}_seg{k}"
        body.pos = parent_frame.T @ (points[k] - parent_pos)
        body.quat = quat_wxyz(parent_frame.T @ frame)
        joint = body.add_joint()
        joint.type = mujoco.mjtJoint.mjJNT_BALL
        joint.name = f"cable{index}_joint{k}"
        # MuJoCo 4 takes [linear, polynomial terms...]; we use the linear spring only.
        joint.stiffness = [config.cable_joint_stiffness, 0.0, 0.0]
        joint.damping = [damping, 0.0, 0.0]
        joint.armature = config.cable_armature
        geom = _cable_geom(
            body, [0, 0, 0], [lengths[k], 0, 0], rgba, config, f"cable{index}_cap{k}"
        )
        if config.physics != "paper-replication":
            geom.mass = config.cable_mass_per_length * lengths[k]
        build.body_names.append(body.name)
        parent, parent_frame, parent_pos = body, frame, points[k]

    spec.add_exclude(bodyname1=boot.name, bodyname2=build.body_names[0])
    build.grip = float(lengths[-1])
    hold = spec.add_equality()
    hold.name = build.hold_name = f"cable{index}_bundle"
    hold.type = mujoco.mjtEq.mjEQ_CONNECT
    hold.objtype = mujoco.mjtObj.mjOBJ_BODY
    hold.name1 = build.body_names[-1]
    hold.data[0:3] = [build.grip, 0.0, 0.0]
    if config.physics == "paper-replication":
        hold.name2 = "world"
        # MuJoCo's default 20 ms is a soft hold on a chain this light; see
        # SceneConfig.bundle_hold_timeconst for what stiffer holds do.
        hold.solref = [config.bundle_hold_timeconst, 1.0]
        return build, points
    hold.name2 = _add_tie(spec, index, end, side, config, build)
    hold.solref = [config.tie_timeconst, 1.0]
    hold.solimp = list(_TIE_SOLIMP)
    return build, points


def _add_tie(
    spec: mujoco.MjSpec, index: int, end: np.ndarray, side: int, config: SceneConfig, build
) -> str:
    """The tie body a 'faithful' cable end is held to: at the end point, on a slide joint
    along the tie axis (x; positive: pulled towards the module) with friction loss
    ``tie_slip_force`` and range +-``tie_slide_range``, and two slide joints across it
    (y, z) with range +-``tie_play``; limits and friction as stiff as the hold."""
    tie = spec.worldbody.add_body()
    tie.name = f"cable{index}_tie"
    tie.pos = end
    tie.gravcomp = 1.0  # the tie is on the rack: it carries no weight of its own
    sphere = tie.add_geom()
    sphere.name = f"tie{index}_mass"
    sphere.type = mujoco.mjtGeom.mjGEOM_SPHERE
    sphere.size = [config.cable_radius, 0.0, 0.0]
    sphere.mass = config.tie_mass
    sphere.contype = sphere.conaffinity = 0
    sphere.group = _TIE_GROUP
    axes = (
        ("slide", [-float(side), 0.0, 0.0], config.tie_slide_range, config.tie_slip_force),
        ("play_y", [0.0, 1.0, 0.0], config.tie_play, 0.0),
        ("play_z", [0.0, 0.0, 1.0], config.tie_play, 0.0),
    )
    for name, axis, reach, friction in axes:
        joint = tie.add_joint()
        joint.name = f"cable{index}_tie_{name}"
        joint.type = mujoco.mjtJoint.mjJNT_SLIDE
        joint.axis = axis
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.range = [-reach, reach]
        joint.solref_limit = [config.tie_timeconst, 1.0]
        joint.solimp_limit = list(_TIE_SOLIMP)
        joint.frictionloss = friction
        joint.solref_friction = [config.tie_timeconst, 1.0]
        joint.solimp_friction = list(_TIE_FRICTION_SOLIMP)
        damping = _TIE_SLIDE_DAMPING if name == "slide" else _TIE_PLAY_DAMPING
        joint.damping = [damping, 0.0, 0.0]
        build.tie_joints.append(joint.name)
    return tie.name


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
    # The reseat task's gripper also collides with modules, tabs and the panel.
    conaffinity = _BIT_CABLE | (_BIT_STATIC if config.reseat is not None else 0)
    geom = _add_box(
        body,
        [0.0, -0.5 * length, 0.0],
        [0.5 * width, 0.5 * length, 0.5 * height],
        [0.2, 0.9, 0.3, 0.6],
        contype=_BIT_GRIPPER,
        conaffinity=conaffinity,
        name="gripper_box",
    )
    geom.mass = config.gripper_mass
    geom.group = GRIPPER_GROUP  # hidden in perception renders (the robot looks first)
    geom.friction = [config.cable_friction, 0.005, 0.0001]
    geom.condim = 3
    # The gripper's contact parameters win (priority) in its contacts: a stiffer contact
    # (time constant contact_timeconst instead of MuJoCo's 20 ms) keeps the 1 mm capsules
    # from sinking into the box when the servo presses a taut cable.
    geom.priority = 1
    geom.solref = [config.contact_timeconst, 1.0]
    if config.reseat is not None:
        add_jaws(spec, body, config, _BIT_GRIPPER, conaffinity, GRIPPER_GROUP)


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


def build_spec(layout: Layout, config: SceneConfig) -> tuple[mujoco.MjSpec, list[CableBuild]]:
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
        module = _add_transceiver(
            spec, index, column, layout.tab_droop[index], is_target, config, tab
        )
        slack = None if layout.cable_slack is None else float(layout.cable_slack[index])
        build, _ = _add_cable(
            spec,
            index,
            column,
            layout.cable_ends[index],
            int(layout.cable_side[index]),
            config,
            slack,
            module,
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
        camera.pos = PARK_POSITION
    spec.visual.global_.offwidth, spec.visual.global_.offheight = OFFSCREEN_SIZE
    # Depth is read back as float32 between znear and zfar (fractions of the model extent):
    # a near plane of a few mm and a far plane of a few metres keep mm resolution at 0.2 m.
    spec.visual.map.znear = 0.005
    spec.visual.map.zfar = 5.0
