"""The robot's side of a simulated scene: its gantry cameras as a ``capture`` callable.

Perception and planning never import the simulator; they take a ``capture(T_world_rig) ->
views`` callable (:mod:`tabgrasp.perception.pulltab.look`). :class:`SimulatedRobot` gives one
over a :class:`~tabgrasp.sim.Scene`, so the same robot program runs on the simulator and,
with its own capture, on hardware.

Given a calibrated rig (:class:`tabgrasp.calibration.RigCalibration`), a capture is what a
robot gets: the scene rendered by the true cameras through the simulated lens
(:class:`tabgrasp.sim.calibration_scene.Lens`: distortion, principal point, noise),
undistorted with the rig file, and paired with the rig file's pinhole cameras, not the true
ones; no depth and no segmentation (:class:`CapturedView`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..rig import StereoRig
from .render import Appearance, random_appearance

__all__ = ["CapturedView", "SimulatedRobot", "TruthLeak", "loop_appearance"]

_LOOP_APPEARANCE_TAG = 0x676F616C  # "goal": the loop's own stream, not the pull tab benchmark's
_GRIPPER_MOVED_M = 1e-6  # the tip this far from p_0: the gripper has left its parked pose
_NOISE_TAG = 0x6E6F6973  # "nois": the sensor noise's stream, apart from the appearance's


class TruthLeak(RuntimeError):
    """Something asked the simulator for what a robot cannot know (raised by
    :class:`tabgrasp.sim.truth_guard.TruthGuardedScene` and :class:`CapturedView`)."""


@dataclasses.dataclass(frozen=True)
class CapturedView:
    """One camera's capture as a robot has it.

    Attributes
    ----------
    camera : tabgrasp.Camera
        The calibrated pinhole (``RigCalibration.pinhole_cameras``) at the commanded pose.
    rgb : (H, W, 3) uint8 array
        The lensed, noisy capture undistorted to that pinhole.
    """

    camera: object
    rgb: np.ndarray

    @property
    def cable_mask(self) -> np.ndarray:
        raise TruthLeak("a captured view has no segmentation: use masks='learned'")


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
    calibration : RigCalibration, optional
        The rig file: captures become :class:`CapturedView` (lensed, undistorted, the
        calibrated cameras). None: the renderer's :class:`View` with the true cameras.
    lens : Lens, optional
        The simulated optics the rig was calibrated through (default ``Lens()``); only with
        ``calibration``.
    """

    def __init__(
        self,
        scene,
        rig: StereoRig | None = None,
        appearance: Appearance | None = None,
        show_gripper: bool | None = None,
        calibration=None,
        lens=None,
    ) -> None:
        self.scene = scene
        self.rig = StereoRig() if rig is None else rig
        self.appearance = appearance
        self.show_gripper = show_gripper
        self.calibration = calibration
        self.lens = lens
        if calibration is not None:
            # OpenCV only when a lens is asked for: `import tabgrasp.sim` stays light.
            from .calibration_scene import Lens, lens_map, lens_render_size

            self.lens = Lens() if lens is None else lens
            size = lens_render_size(self.rig, self.lens)
            focal = self.rig.K[0, 0]
            # The same focal length on a larger image, so the distorted corners find pixels.
            fovy = float(np.degrees(2.0 * np.arctan(0.5 * size[1] / focal)))
            self._render_rig = dataclasses.replace(
                self.rig, width=size[0], height=size[1], fovy_deg=fovy
            )
            self._maps = [lens_map(self.rig, self.lens, side, size) for side in (0, 1)]
            self._rng = np.random.default_rng([_NOISE_TAG, int(scene.seed)])

    def capture(self, pose: np.ndarray) -> list:
        """Both cameras' views at rig pose ``pose`` (4, 4) ``T_world_rig``: :class:`View`
        without a calibration, :class:`CapturedView` with one."""
        show = self.show_gripper
        if show is None:
            show = np.linalg.norm(self.scene.gripper_tip - self.scene.p0) > _GRIPPER_MOVED_M
        if self.calibration is None:
            return self.scene.render(pose, self.rig, self.appearance, show_gripper=bool(show))
        rendered = self.scene.render(
            pose, self._render_rig, self.appearance, show_gripper=bool(show)
        )
        from .calibration_scene import apply_lens

        cameras = self.calibration.pinhole_cameras(pose)
        views = []
        for side, (view, camera) in enumerate(zip(rendered, cameras)):
            captured = apply_lens(view.rgb, self._maps[side], self.lens.noise_std, self._rng)
            views.append(CapturedView(camera, self.calibration.undistort_image(captured, side)))
        return views
