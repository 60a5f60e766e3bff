import numpy as np
import pytest

import tabgrasp
from tabgrasp._runtime import configure_gl
from tabgrasp.rig import look_at  # noqa: F401 (tests import it from here)

configure_gl()  # before any test module imports MuJoCo (as tabgrasp.sim does)


@pytest.fixture
def intrinsics():
    return np.array([[600.0, 0.0, 319.5], [0.0, 600.0, 239.5], [0.0, 0.0, 1.0]])


@pytest.fixture
def ring_cameras(intrinsics):
    """Six cameras on an arc 0.4 m in front of the origin, all looking at it."""
    cameras = []
    for angle in np.linspace(-0.5, 0.5, 6):
        eye = [0.4 * np.sin(angle), -0.4 * np.cos(angle), 0.05 * np.cos(3 * angle)]
        cameras.append(tabgrasp.Camera(intrinsics, look_at(eye, [0, 0, 0]), 640, 480))
    return cameras


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
