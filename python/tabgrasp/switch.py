"""The switch model: where a port's hinge is, which ports are edge ports, how a tab is cropped.

What the robot knows of the switch without looking, shared by the simulator (which builds
the tabs there), the synthetic data sets (which cut their crops by this rule) and perception
(which cuts its crops the same way). Only numpy is imported here: no simulator.

The switch geometry itself (port pitch, row heights, module size) is a
:class:`tabgrasp.sim.SceneConfig`-like object: anything with ``column_x(column)``,
``top_row_z``, ``module_height`` and ``module_standout`` (metres, the world frame of
``docs/design.md``: x along the rows, y into the switch, z up, front panel at y = 0).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "EDGE_PORTS",
    "ROW_PORTS",
    "crop_origin",
    "hinge_point",
    "is_edge_port",
    "port_hinge",
]

ROW_PORTS = 18  # ports of the switch's top row: tabgrasp.sim.SceneConfig().n_columns
EDGE_PORTS = 3  # at either end of the row


def is_edge_port(port, row_ports: int = ROW_PORTS) -> np.ndarray | bool:
    """True where ``port`` is one of the three at either end of the row (0-2, 15-17 of 18).

    There the other ports' cables sweep across the tab on their way to the bundle; the
    planning loop's targets lie uniformly along the row (a third there), a scene's ports
    cluster in its middle.
    """
    port = np.asarray(port)
    edge = (port < EDGE_PORTS) | (port >= row_ports - EDGE_PORTS)
    return bool(edge) if edge.ndim == 0 else edge


def hinge_point(switch, x: float) -> np.ndarray:
    """(3,) centre of the top front edge of a top-row module whose centre is at ``x``.

    Parameters
    ----------
    switch : SceneConfig-like
        The switch geometry (``top_row_z``, ``module_height``, ``module_standout``).
    x : float
        The port column's centre, m.
    """
    module_top = switch.top_row_z + 0.5 * switch.module_height
    return np.array([x, -switch.module_standout, module_top])


def port_hinge(scene, column: int, T_world_switch=None) -> np.ndarray:
    """What the switch model says: the centre of the module's top front edge of a port.

    Parameters
    ----------
    scene : object with a ``config`` (a :class:`tabgrasp.sim.Scene`)
        Its ``config`` holds the switch geometry.
    column : int
        Top-row column of the port.
    T_world_switch : (4, 4) array, optional
        The switch pose the robot estimated (the rig file's, ``docs/calibration.md``); the
        model's hinge is moved by it. None: the switch at its nominal pose (the identity).

    Returns
    -------
    (3,) array
        The hinge, m, world.
    """
    config = scene.config
    hinge = hinge_point(config, config.column_x(column))
    if T_world_switch is None:
        return hinge
    T = np.asarray(T_world_switch, dtype=float)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise ValueError(f"T_world_switch must be a finite (4, 4) pose, got shape {T.shape}")
    return T[:3, :3] @ hinge + T[:3, 3]


def crop_origin(box: np.ndarray, crop: int, width: int, height: int) -> np.ndarray | None:
    """(u0, v0) of the crop centred on the prompt box, or None if the box breaks the crop rule.

    The rule: the box (u0, v0, u1, v1), image pixels, must lie inside the ``width`` x
    ``height`` image and fit in the ``crop`` square; the crop is centred on the box centre
    (rounded to whole pixels) and shifted to lie inside the image. The data sets cut their
    crops by it and perception (:func:`tabgrasp.perception.detect_pulltab`) cuts its own the
    same way.
    """
    if box[0] < 0 or box[1] < 0 or box[2] > width - 1 or box[3] > height - 1:
        return None
    if box[2] - box[0] > crop - 1 or box[3] - box[1] > crop - 1:
        return None
    centre = 0.5 * (box[:2] + box[2:])
    origin = np.rint(centre - 0.5 * (crop - 1)).astype(int)
    return np.clip(origin, 0, [width - crop, height - crop]).astype(np.int32)
