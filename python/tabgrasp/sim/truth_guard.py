"""A scene as the robot has it: every truth accessor raises :class:`TruthLeak`.

:class:`TruthGuardedScene` wraps a :class:`~tabgrasp.sim.Scene` for the integrated mode
(issue 28): perception and planning get only what a robot has,

* the gripper: ``reset``, ``move_gripper``, ``gripper_tip``, its size ``gripper_size``, and
  the start ``p0`` once the robot has chosen it (:meth:`~TruthGuardedScene.set_start`; the
  scene's own start is chosen from the true cables);
* the cameras: :meth:`~TruthGuardedScene.capture`, lensed renders undistorted with the rig
  file and paired with its cameras (:class:`~tabgrasp.sim.robot.CapturedView`);
* the switch model: ``config`` (geometry, crop and planner settings, no per-scene truth),
  the job's ``target_port`` and :meth:`~TruthGuardedScene.port_hinge`, moved by the
  *estimated* switch pose;
* :meth:`~TruthGuardedScene.evaluate`, the success check: the one place truth belongs.

Anything else (cable points, key points, the target cable's index, tab poses, the renderer's
views with their segmentation and true cameras, the true goals ``pp``, ``pf`` and the crop
centre derived from the true key points, the simulator's state) raises, naming what was
asked. The wrapped scene stays reachable only through :meth:`TruthGuardedScene.unguarded`,
for the benchmark's scoring after a run.
"""

from __future__ import annotations

import hashlib

import numpy as np

from ..switch import port_hinge
from .robot import CapturedView, SimulatedRobot, TruthLeak, loop_appearance

__all__ = ["ALLOWED", "GUARDED", "CapturedView", "TruthGuardedScene", "TruthLeak"]

#: The scene's attributes a robot has, passed through unchanged.
ALLOWED = frozenset({"config", "seed", "target_port", "gripper_size", "crop_size"})
#: Truth accessors with the reason each one is refused (any other name is refused too).
GUARDED = {
    "cable_points": "the simulated cables' joints (perceive them: PerceptionObserver)",
    "held_points": "the simulated cables' held points",
    "keypoints": "the true tab key points (detect them: DetectedGoals.first_look)",
    "tab_poses": "the true tab poses",
    "tab_params": "the true tab shapes",
    "target_cable": "the true target cable's index (choose it: select_target_cable)",
    "target_tip": "the true k5 of the target (use the detected one: SceneWithGoals)",
    "occupied_ports": "the layout's occupied ports",
    "n_cables": "the number of simulated cables",
    "bundle_centers": "the simulated bundles",
    "cable_ends": "the simulated cable ends",
    "pp": "p_p from the true key points (SceneWithGoals gives the detected one)",
    "pf": "p_f from the true key points (SceneWithGoals gives the detected one)",
    "crop_center": "the crop centred on the true p_p (SceneWithGoals centres it on the estimate)",
    "render": "the renderer's views: true cameras, depth and segmentation (use capture)",
    "data": "the simulator's state",
    "model": "the simulator's model",
    "place_gripper": "a teleport, not a robot command",
    "p0": "the start chosen free of the true cables (choose one from the perceived cables "
    "with tabgrasp.start_pose.choose_start and set_start it)",
    "p0_is_free": "whether the true cables leave the scene's start free",
}


class TruthGuardedScene:
    """A scene through which only a robot's inputs pass (module docstring).

    Parameters
    ----------
    scene : Scene
        The simulated scene.
    calibration : RigCalibration
        The rig file (``tabgrasp calibrate``): its cameras and its ``T_world_switch``.
    lens : Lens, optional
        The simulated optics the rig was calibrated through (default ``Lens()``).
    appearance : Appearance, optional
        The looks' colours and light (default: :func:`~tabgrasp.sim.loop_appearance`).

    Raises
    ------
    ValueError
        If the rig file has no switch pose (the switch model needs it).
    """

    def __init__(self, scene, calibration, lens=None, appearance=None) -> None:
        if calibration.T_world_switch is None:
            raise ValueError("TruthGuardedScene needs a rig file with T_world_switch")
        appearance = loop_appearance(scene) if appearance is None else appearance
        object.__setattr__(self, "_scene", scene)
        object.__setattr__(self, "_calibration", calibration)
        # The looks see the gripper once it has left p_0; the cable scans see through it.
        robot = SimulatedRobot(scene, appearance=appearance, calibration=calibration, lens=lens)
        scan = SimulatedRobot(scene, show_gripper=False, calibration=calibration, lens=lens)
        object.__setattr__(self, "_robot", robot)
        object.__setattr__(self, "_scan_robot", scan)
        object.__setattr__(self, "_commands", hashlib.sha1(b"reset"))
        object.__setattr__(self, "_start", None)

    # ------------------------------------------------------------------ what a robot has
    @property
    def calibration(self):
        """The rig file the robot loaded."""
        return self._calibration

    @property
    def T_world_switch(self) -> np.ndarray:
        """(4, 4) the switch pose the calibration's markers gave, m."""
        return np.array(self._calibration.T_world_switch, dtype=float)

    @property
    def gripper_tip(self) -> np.ndarray:
        """(3,) the gripper's tip, m (its own encoders)."""
        return self._scene.gripper_tip

    @property
    def p0(self) -> np.ndarray:
        """(3,) the start the robot chose (:meth:`set_start`), m."""
        if self._start is None:
            raise TruthLeak(f"TruthGuardedScene.p0: {GUARDED['p0']}")
        return self._start.copy()

    def set_start(self, p0: np.ndarray) -> None:
        """Park the gripper at ``p0`` (3,), m, from the next :meth:`reset` on.

        Raises
        ------
        ValueError
            If ``p0`` is not a finite (3,) point.
        """
        self._scene.set_start(p0)
        object.__setattr__(self, "_start", self._scene.p0.copy())

    def reset(self) -> None:
        """Back to the settled scene with the gripper parked at its start."""
        self._scene.reset()
        object.__setattr__(self, "_commands", hashlib.sha1(b"reset"))

    def move_gripper(self, path: np.ndarray, *args, **kwargs):
        """Drive the tip along a (T, 3) polyline, m (:meth:`Scene.move_gripper`)."""
        self._commands.update(np.ascontiguousarray(path, dtype=float).tobytes())
        return self._scene.move_gripper(path, *args, **kwargs)

    def observation_key(self) -> tuple:
        """What identifies the state the cameras see: the seed and the commands since the
        last reset (the simulation is deterministic); the perception cache's key."""
        return (self._scene.seed, self._commands.hexdigest())

    def port_hinge(self, column: int) -> np.ndarray:
        """(3,) a port's hinge by the switch model at the estimated switch pose, m."""
        return port_hinge(self._scene, column, self.T_world_switch)

    def capture(self, T_world_rig: np.ndarray) -> list:
        """Both cameras at a gantry pose (4, 4): :class:`CapturedView` each, the gripper
        shown once it has left ``p0``."""
        return self._robot.capture(T_world_rig)

    def scan_capture(self, T_world_rig: np.ndarray) -> list:
        """:meth:`capture` with the gripper hidden (the cable scans' idealised cameras)."""
        return self._scan_robot.capture(T_world_rig)

    def evaluate(self, *args, **kwargs):
        """The simulator's success check: the only truth the loop reads."""
        return self._scene.evaluate(*args, **kwargs)

    def unguarded(self):
        """The wrapped scene, for scoring a finished run against the truth."""
        return self._scene

    # ------------------------------------------------------------------ everything else
    def __getattr__(self, name: str):
        # Only called for names not defined above; before __init__ (a copy, an unpickling)
        # there is no _scene, and asking for it here would recurse.
        scene = self.__dict__.get("_scene")
        if scene is None or name.startswith("__"):
            raise AttributeError(name)
        if name in ALLOWED:
            return getattr(scene, name)
        reason = GUARDED.get(name, "not on the robot's side of the scene")
        raise TruthLeak(f"TruthGuardedScene.{name}: {reason}")

    def __setattr__(self, name: str, value) -> None:
        raise TruthLeak(f"TruthGuardedScene.{name}: the scene is read-only through the guard")
