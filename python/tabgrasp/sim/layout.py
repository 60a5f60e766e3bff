"""Everything random about a scene, drawn once from its seed: ports, tab droops, bundles,
cable ends and (parametric tabs) the tabs themselves; and where the tabs' key points are.

The target is uniform over the top row, the occupied run of ``n_occupied`` ports around it
uniform among the valid ones. Parametric tabs come from a random stream of their own, so the
ports, droops and cables are those of the same seed with box tabs. The protocol:
``docs/design.md``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..switch import hinge_point
from .config import SceneConfig
from .pulltab import (
    BEND_DEG_RANGE,
    PullTabParams,
    deform_sheet_points,
    hinge_pose,
    sample_pulltab_params,
    transform_points,
)

__all__ = ["Layout", "parametric_tab_pose", "sample_layout", "tab_frame", "tab_keypoints"]

_BUNDLE_MIN_END_GAP = 0.0025  # 2 r + 0.5 mm between cable ends in one bundle


# Parametric tabs (tab_model="parametric"):
_TAB_STREAM = 0x70746162  # "ptab": keys the tabs' own random stream, apart from the layout's
_TAB_CABLE_CLEARANCE = 0.00025  # lower surface at least this far above the boot's top
_TAB_BEND_STEP_DEG = 2.0
_SLACK_STREAM = 0x736C6B  # "slk": each cable's slack ('faithful'), apart from the layout's


@dataclass(frozen=True)
class Layout:
    """Everything random about a scene, drawn once from the seed."""

    target_port: int
    occupied_ports: list[int]
    tab_droop: np.ndarray  # (n_cables,) radians
    bundle_centers: np.ndarray  # (2, 3) left, right
    cable_ends: np.ndarray  # (n_cables, 3)
    cable_side: np.ndarray  # (n_cables,) -1 left bundle, +1 right bundle
    tab_params: tuple[PullTabParams, ...] | None = None  # parametric tabs only
    # (n_cables,) requested slack fractions; 'paper-replication': config.cable_slack each
    cable_slack: np.ndarray | None = None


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


def sample_layout(seed: int, config: SceneConfig) -> Layout:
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
    ends = np.array(ends)
    if config.physics == "faithful":
        ends = _inside_the_play(ends, centers[(sides > 0).astype(int)], config)
    return Layout(target, occupied, droop, centers, ends, sides, tabs, _sample_slack(seed, config))


def _inside_the_play(ends: np.ndarray, centers: np.ndarray, config: SceneConfig) -> np.ndarray:
    """'faithful': ends drawn closer to a tie's rim than its sideways play (sqrt 2 x
    ``tie_play``, both axes) are moved radially inwards to that distance: the tie's band
    stops a cable at the rim, and the play must not carry the end out of the cylinder."""
    limit = config.bundle_radius - np.sqrt(2.0) * config.tie_play
    across = ends[:, 1:] - centers[:, 1:]
    radius = np.linalg.norm(across, axis=1)
    scale = np.where(radius > limit, limit / np.maximum(radius, 1e-12), 1.0)
    moved = ends.copy()
    moved[:, 1:] = centers[:, 1:] + across * scale[:, None]
    return moved


def _sample_slack(seed: int, config: SceneConfig) -> np.ndarray:
    """Each cable's slack fraction: drawn from ``cable_slack_range`` on a stream of its own
    ('faithful'), ``cable_slack`` for every cable ('paper-replication')."""
    if config.physics == "paper-replication":
        return np.full(config.n_occupied, config.cable_slack)
    rng = np.random.default_rng([seed, _SLACK_STREAM])
    return rng.uniform(*config.cable_slack_range, size=config.n_occupied)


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


def tab_keypoints(column_x: float, config: SceneConfig, droop: float) -> np.ndarray:
    """Key points k1..k5 of a pull tab, on the tab's lower surface.

    k1, k2 (x = centre -/+ half width) where the tab leaves the module, exactly on the
    module's top front edge; k3, k4 the outer far corners of the loop (where the tapered
    tip begins, tab_length - tab_tip_length along the tab); k5 the tip, tab_length along.

    Returns
    -------
    (5, 3) array
    """
    pivot, along, _ = tab_frame(column_x, config, droop)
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


def tab_frame(
    column_x: float, config: SceneConfig, droop: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pivot (module top front edge centre), unit direction along the tab, unit normal."""
    pivot = hinge_point(config, column_x)
    along = np.array([0.0, -np.cos(droop), -np.sin(droop)])
    normal = np.array([0.0, -np.sin(droop), np.cos(droop)])
    return pivot, along, normal


def parametric_tab_pose(column_x: float, config: SceneConfig, droop: float) -> np.ndarray:
    """T_world_tab (4, 4) of a parametric tab (see :func:`tabgrasp.sim.pulltab.hinge_pose`)."""
    pivot, _, _ = tab_frame(column_x, config, droop)
    return hinge_pose(pivot, droop)
