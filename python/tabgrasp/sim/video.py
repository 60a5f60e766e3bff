"""A video of a scene while it runs: frames from a fixed camera at a set rate of sim time.

Example::

    with TrialVideo(scene, "trial.mp4") as video:
        scene.move_gripper(path)        # every step may add a frame
    print(video.frames)

The file is written by imageio (``.mp4`` through imageio-ffmpeg, ``.gif`` through Pillow)
when the recording closes.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from .render import GRIPPER_GROUP, new_renderer

__all__ = ["TrialVideo"]

_TAB_CONTACT_GROUP = 4  # the hidden contact boxes of parametric tabs stay hidden


class TrialVideo:
    """Record ``scene`` from a fixed camera looking at the target module.

    Parameters
    ----------
    scene : Scene
    path : path
        ``.mp4`` or ``.gif``.
    fps : float
        Frames per second of simulated time (and of the file: the video plays in real time).
    size : (int, int)
        Width and height, pixels.
    distance, azimuth, elevation : float
        The camera: metres from the target's module front, degrees (MuJoCo's free camera).
    """

    def __init__(
        self,
        scene,
        path: str | Path,
        fps: float = 25.0,
        size: tuple[int, int] = (640, 480),
        distance: float = 0.16,
        azimuth: float = 60.0,
        elevation: float = -20.0,
    ) -> None:
        self.path = Path(path)
        if self.path.suffix.lower() not in (".mp4", ".gif"):
            raise ValueError(f"video path must end in .mp4 or .gif, got {self.path.name}")
        if not np.isfinite(fps) or fps <= 0.0:
            raise ValueError(f"fps must be > 0, got {fps!r}")
        width, height = (int(v) for v in size)
        if width < 16 or height < 16:
            raise ValueError(f"size must be at least 16 x 16 pixels, got {size!r}")
        self.scene = scene
        self.fps = float(fps)
        self._renderer = new_renderer(scene.model, height, width)
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        module = scene.keypoints[scene.target_cable, :2].mean(axis=0)
        self._camera.lookat[:] = module + np.array([0.0, -0.02, -0.005])
        self._camera.distance = distance
        self._camera.azimuth = azimuth
        self._camera.elevation = elevation
        self._option = mujoco.MjvOption()
        self._option.geomgroup[GRIPPER_GROUP] = 1
        self._option.geomgroup[_TAB_CONTACT_GROUP] = 0
        self._images: list[np.ndarray] = []
        self._next_time = float(scene.data.time)

    @property
    def frames(self) -> int:
        """Frames recorded so far."""
        return len(self._images)

    def __call__(self, scene) -> None:
        """The scene's step observer: a frame whenever 1 / fps of sim time has passed."""
        if scene.data.time + 1e-9 < self._next_time:
            return
        self._next_time += 1.0 / self.fps
        self._renderer.update_scene(scene.data, camera=self._camera, scene_option=self._option)
        self._images.append(self._renderer.render().copy())

    def __enter__(self) -> TrialVideo:
        self.scene.step_observer = self
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop recording and write the file."""
        import imageio.v2 as imageio

        self.scene.step_observer = None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.suffix.lower() == ".gif":
            imageio.mimsave(self.path, self._images, duration=1.0 / self.fps, loop=0)
        else:
            imageio.mimsave(self.path, self._images, fps=self.fps, macro_block_size=1)
        self._renderer.close()
