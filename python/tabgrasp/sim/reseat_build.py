"""The reseat task's parts of the MuJoCo model: transceivers on latched slides, two jaws.

* Module: a body at the module's centre on a slide joint along -y (its coordinate is how
  far the module is out of its port), range [0, ``end_stop``]. A seated module is held by
  its latch, a stiff joint equality at 0 that
  :class:`tabgrasp.sim.reseat_mechanics.ReseatMechanics` switches off once it pulls back
  with more than ``extraction_force`` and on again when the module comes back to the seat;
  unlatched, the slide's friction loss is ``connector_force`` over the connector travel and
  ``cage_friction`` beyond. The module box, its pull tab and its cable's boot are built on
  this body, so the cable follows a pull. (A friction loss as the latch, as stiff as the
  faithful tie's, made the cable chains on the module unstable in a quarter of the scenes;
  an equality does not, and it does not creep.)
* Jaws: a carriage in the gripper box on a slide along z (the lift, a position servo) with
  two pads on slides along x, each closed by a force-limited motor. Stowed (lift 0, jaws
  closed to their stop) both pads lie inside the box, so the open gripper is the planner's
  box. To grasp, the pads rise out of the box top, open, rise to the tab and close on its
  two edges. The mast that would carry a real pad is not modelled as a body: the trial
  checks geometrically that no cable stands in its column (``tabgrasp.sim.reseat``).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .config import SceneConfig

__all__ = [
    "JAW_SIDES",
    "add_jaws",
    "add_module_body",
    "jaw_stowed_x",
    "jaw_travel",
]

JAW_SIDES = ("left", "right")  # -x, +x
_LATCH_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)  # as stiff as the faithful tie's hold
# A soft friction loss creeps at v = f (1 - d) / (d m b): at MuJoCo's default d = 0.9 a
# 20 g module slid 45 mm/s under 9 N against a 15 N connector; at 0.9999, 0.04 mm/s.
_FRICTION_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
_MODULE_DAMPING = 1.0  # N s/m along the slide (0.05 N at 5 cm/s)
_CARRIAGE_MASS = 0.005  # kg, each pad too
_LIFT_KP = 500.0  # N/m: sqrt(kp / m) = 180 rad/s, well resolved at a 1 ms step
_JAW_DAMPING = 200.0  # N s/m: a 25 N jaw closes at 0.125 m/s and does not slam
# kg on the lift and jaw slides: a constraint's stiffness scales with the effective mass, and
# on 5 g pads a 2 ms limit gave way by a millimetre under the 25 N motor
_JAW_ARMATURE = 0.05
_PAD_SOLREF_STEPS = 2.0  # pad contacts as stiff as the gripper box's
# A soft contact's friction creeps under a steady load (v ~ (1 - d) / d); MuJoCo's default
# impedance (0.9-0.95) let a 25 N pinch slip 8 mm/s under a 20 N pull.
_PAD_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)


def add_module_body(
    spec: mujoco.MjSpec, index: int, centre: np.ndarray, config: SceneConfig
) -> mujoco.MjsBody:
    """The movable module ``index``: body ``module{index}_body`` on the slide
    ``module{index}_slide``, held seated by the latch ``module{index}_latch`` (a joint
    equality at 0, switched off when it breaks away and on when the module latches again)."""
    reseat = config.reseat
    body = spec.worldbody.add_body()
    body.name = f"module{index}_body"
    body.pos = centre
    body.gravcomp = 1.0  # the cage carries the module's weight
    body.mass = reseat.module_mass
    body.inertia = [1e-6, 1e-6, 1e-6]
    body.explicitinertial = True
    joint = body.add_joint()
    joint.name = f"module{index}_slide"
    joint.type = mujoco.mjtJoint.mjJNT_SLIDE
    joint.axis = [0.0, -1.0, 0.0]
    joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    joint.range = [0.0, reseat.end_stop]
    timeconst = 2.0 * config.timestep
    joint.solref_limit = [timeconst, 1.0]
    joint.solref_friction = [timeconst, 1.0]
    joint.solimp_friction = list(_FRICTION_SOLIMP)
    joint.damping = [_MODULE_DAMPING, 0.0, 0.0]
    latch = spec.add_equality()
    latch.name = f"module{index}_latch"
    latch.type = mujoco.mjtEq.mjEQ_JOINT
    latch.objtype = mujoco.mjtObj.mjOBJ_JOINT
    latch.name1 = joint.name
    latch.data[0:5] = [0.0, 0.0, 0.0, 0.0, 0.0]  # slide = 0
    latch.solref = [timeconst, 1.0]
    latch.solimp = list(_LATCH_SOLIMP)
    return body


def jaw_stowed_x(config: SceneConfig) -> float:
    """|x| of a stowed pad's centre: flush with the box side, inside it."""
    return 0.5 * config.gripper_width - 0.5 * config.reseat.pad_size[0]


def jaw_travel(config: SceneConfig) -> float:
    """How far each pad moves out from stowed to open (m)."""
    reseat = config.reseat
    return 0.5 * reseat.pad_open_gap + 0.5 * reseat.pad_size[0] - jaw_stowed_x(config)


def add_jaws(
    spec: mujoco.MjSpec,
    gripper: mujoco.MjsBody,
    config: SceneConfig,
    contype: int,
    conaffinity: int,
    group: int,
) -> None:
    """The lift (``gripper_lift``, servo ``gripper_lift_servo``) and the two pads
    (``gripper_jaw_{side}`` joints, ``gripper_jaw_{side}_motor``, geoms ``gripper_pad_{side}``)."""
    reseat = config.reseat
    carriage = gripper.add_body()
    carriage.name = "gripper_carriage"
    carriage.gravcomp = 1.0
    carriage.mass = _CARRIAGE_MASS
    carriage.inertia = [1e-7, 1e-7, 1e-7]
    carriage.explicitinertial = True
    lift = carriage.add_joint()
    lift.name = "gripper_lift"
    lift.type = mujoco.mjtJoint.mjJNT_SLIDE
    lift.axis = [0.0, 0.0, 1.0]
    lift.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    lift.range = [0.0, reseat.max_lift]
    lift.solref_limit = [_PAD_SOLREF_STEPS * config.timestep, 1.0]
    servo = spec.add_actuator()
    servo.name = "gripper_lift_servo"
    servo.target = lift.name
    servo.trntype = mujoco.mjtTrn.mjTRN_JOINT
    lift.armature = _JAW_ARMATURE
    moving = 3.0 * _CARRIAGE_MASS + _JAW_ARMATURE
    servo.set_to_position(kp=_LIFT_KP, kv=2.0 * np.sqrt(_LIFT_KP * moving))
    width, length, height = reseat.pad_size
    centre_y = -(reseat.pad_setback + 0.5 * length)
    travel = jaw_travel(config)
    for side, sign in zip(JAW_SIDES, (-1.0, 1.0)):
        finger = carriage.add_body()
        finger.name = f"gripper_finger_{side}"
        finger.pos = [sign * jaw_stowed_x(config), centre_y, 0.0]
        finger.gravcomp = 1.0
        joint = finger.add_joint()
        joint.name = f"gripper_jaw_{side}"
        joint.type = mujoco.mjtJoint.mjJNT_SLIDE
        joint.axis = [sign, 0.0, 0.0]  # positive: opening
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.range = [0.0, travel]
        joint.solref_limit = [_PAD_SOLREF_STEPS * config.timestep, 1.0]
        joint.damping = [_JAW_DAMPING, 0.0, 0.0]
        joint.armature = _JAW_ARMATURE
        motor = spec.add_actuator()
        motor.name = f"gripper_jaw_{side}_motor"
        motor.target = joint.name
        motor.trntype = mujoco.mjtTrn.mjTRN_JOINT
        motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        motor.ctrlrange = [-reseat.grip_force, reseat.grip_force]  # N; negative closes
        pad = finger.add_geom()
        pad.name = f"gripper_pad_{side}"
        pad.type = mujoco.mjtGeom.mjGEOM_BOX
        pad.size = [0.5 * width, 0.5 * length, 0.5 * height]
        pad.mass = _CARRIAGE_MASS
        pad.rgba = [0.15, 0.15, 0.15, 1.0]
        pad.friction = [reseat.pad_friction, 0.005, 0.0001]
        pad.condim = 3
        pad.contype = contype
        pad.conaffinity = conaffinity
        pad.priority = 1
        pad.solref = [_PAD_SOLREF_STEPS * config.timestep, 1.0]
        pad.solimp = list(_PAD_SOLIMP)
        pad.group = group
