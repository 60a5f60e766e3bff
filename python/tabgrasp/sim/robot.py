"""The robot's side of a simulated scene: its gantry cameras as a ``capture`` callable.

Perception and planning never import the simulator; they take a ``capture(T_world_rig) ->
views`` callable (:mod:`tabgrasp.perception.pulltab.look`). :class:`SimulatedRobot` gives one
over a :class:`~tabgrasp.sim.Scene`, so the same robot program runs on the simulator and,
with its own capture, on hardware.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..rig import StereoRig
from .render import Appearance, View, random_appearance

__all__ = ["SimulatedRobot", "loop_appearance"]

_LOOP_APPEARANCE_TAG = 0x676F616C  # "goal": the loop's own stream, not the pull tab benchmark's
_GRIPPER_MOVED_M = 1e-6  # the tip this far from p_0: the gripper has left its parked pose


def loop_appearance(scene) -> Appearance:
    """The appearance of every look the task loop takes at a scene (its own random stream
    from the scene seed, the tabs' own colours)."""
    stream = np.random.SeedSequence([_LOOP_APPEARANCE_TAG, scene.seed]).generate_state(1)[0] >> 1
    return dataclasses.replace(
        random_appearance(int(stream), scene.n_cables, keep_target_red=False),
        tab_rgb=np.array([tab.rgb for tab in scene.tab_params]),
    )


class SimulatedRobot:
    """The gantry's stereo rig over a simulated scene.

    Parameters
    ----------
    scene : Scene
        The simulated scene (its current state is what the cameras see).
    rig : StereoRig, optional
        Camera geometry and image size (default ``StereoRig()``).
    appearance : Appearance, optional
        Colours and light of every capture (None: the protocol's colours).
    show_gripper : bool, optional
        Render the gripper. None (default): once it has left its start pose ``p_0``
        (parked, it is out of the cameras' way, as on the robot before it reaches in).
        False: never, an idealised camera that sees through it (the cable scans).
    """

    def __init__(
        self,
        scene,
        rig: StereoRig | None = None,
        appearance: Appearance | None = None,
        show_gripper: bool | None = None,
    ) -> None:
        self.scene = scene
        self.rig = StereoRig() if rig is None else rig
        self.appearance = appearance
        self.show_gripper = show_gripper

    def capture(self, pose: np.ndarray) -> list[View]:
        """Both cameras' views at rig pose ``pose`` (4, 4) ``T_world_rig``."""
        show = self.show_gripper
        if show is None:
            show = np.linalg.norm(self.scene.gripper_tip - self.scene.p0) > _GRIPPER_MOVED_M
        return self.scene.render(pose, self.rig, self.appearance, show_gripper=bool(show))
