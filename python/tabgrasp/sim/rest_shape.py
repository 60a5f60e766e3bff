"""The cables' stress-free shape: the straight cord (``SceneConfig.cable_rest_shape``).

A ball joint's spring pulls its body towards the joint's reference orientation, which
MuJoCo takes from the model's pose (``qpos_spring``, the body orientations it was built
with). The chain is built along the routing spline, so without this function the routing
is stress free and a pushed cable springs back to it. A real cord's stress-free shape is straight:
:func:`straighten_rest_shape` sets each cable joint's reference to the rotation that undoes
its body's built orientation relative to its parent, so that the springs pull towards a
straight chain, while the built routing stays the initial pose the cable settles from.
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["straighten_rest_shape"]


def straighten_rest_shape(model: mujoco.MjModel, cable_body_names) -> int:
    """Make the straight chain the stress-free shape of every cable (in place).

    Parameters
    ----------
    model : mujoco.MjModel
        A compiled scene model (:func:`tabgrasp.sim.build.build_spec`).
    cable_body_names : iterable of sequence of str
        Each cable's capsule bodies, boot end first; each carries one ball joint.

    Returns
    -------
    int
        Joints changed.

    Raises
    ------
    ValueError
        If a body does not carry exactly one ball joint.
    """
    changed = 0
    for names in cable_body_names:
        for name in names:
            body = model.body(name)
            joint = int(body.jntadr[0])
            if int(body.jntnum[0]) != 1 or model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_BALL:
                raise ValueError(f"{name}: a cable body must carry one ball joint")
            adr = int(model.jnt_qposadr[joint])
            # The body's orientation relative to its parent is body_quat * q; q = conj(body_quat)
            # makes it the parent's, so the capsule continues its parent's axis (the child
            # sits at the parent capsule's end on that axis by construction).
            quat = np.array(body.quat, dtype=float)
            conjugate = np.array([quat[0], -quat[1], -quat[2], -quat[3]])
            model.qpos_spring[adr : adr + 4] = conjugate / np.linalg.norm(conjugate)
            changed += 1
    return changed
