"""Parametric pull tab: a loop (a frame around an opening) or a solid plate, bent and twisted.

Plain numpy (the colour palette comes from :mod:`tabgrasp.sim.render`): the parameters and
their sampling, the deformation, the key points and the hinge pose. The mesh and the contact
boxes are :mod:`tabgrasp.sim.pulltab_meshing`. The scenes (``SceneConfig(tab_model=
"parametric")``) and the synthetic pull tab data set build their tabs from here.

Frames
------
*Sheet coordinates* ``(x, s, z)`` describe the flat tab before any deformation: ``x`` across
the tab (``-width / 2 .. width / 2``), ``s`` the arc length along it from the hinge
(``0 .. length``), ``z`` through the thickness from the lower surface (``0 .. thickness``).

The *tab frame* (local frame, metres, right-handed) has its origin at the hinge: the centre
of the tab's lower surface on the module's top front edge. ``y`` points along the tab, out
of the module; ``z`` is the normal of the unbent tab (up for a tab that does not droop);
``x = y cross z``. A flat tab (no bend, no twist) occupies exactly
``[-w/2, w/2] x [0, L] x [0, t]``: there the tab frame and the sheet coordinates coincide.

In the scene the tab frame is the world frame turned half a turn about z (so local ``+y`` is
world ``-y``, out of the switch, and local ``+x`` is world ``-x``), then tilted down about
the hinge line by the droop angle (:func:`hinge_pose`). Local ``+x`` is therefore the
*left* side of the tab in the robot's images (the rig looks along world +y).

Deformation
-----------
The mid-surface ``z = t / 2`` is bent into a circular arc of total angle ``bend_deg`` in the
tab's y-z plane (positive: the tip curls down, towards local -z), and each cross-section is
turned about the centre line's tangent by ``twist_deg * s / length`` (positive: right-handed
about local +y, the direction out of the module). Cross-sections stay straight and keep their
thickness, so the mesh needs subdividing along ``s`` only. A sheet point maps to::

    p = c(s) + x (cos phi X + sin phi N(s)) + (z - t/2) (cos phi N(s) - sin phi X)

with ``c`` the bent centre line (starting at ``(0, 0, t/2)`` with tangent ``+y``), ``X = +x``,
``N`` the arc's normal and ``phi`` the twist at ``s`` (:func:`deform_sheet_points`). The mesh,
the key points and the collision boxes all go through this one function.

Key points (tab frame, on the mid-surface ``z = t/2`` before deformation)
-------------------------------------------------------------------------
* k1, k2: the hinge corners, sheet ``(+w/2, 0)`` and ``(-w/2, 0)``: where the tab leaves the
  module (k1 on the local +x side, the image-left side, as in
  :func:`tabgrasp.sim.layout.tab_keypoints`).
* k3, k4: the far corners of the opening, ``(+ow/2, s_far)`` and ``(-ow/2, s_far)`` with
  ``s_far = length - tip_bar_length``. A solid tab has no opening; its k3, k4 are where an
  average loop of the same outline has them: ``(+-(w/2 - SOLID_SIDE_INSET),
  length - SOLID_TIP_INSET)``, insets the means of the side strip and tip bar ranges
  (2.25 mm, 3.5 mm). They are fixed by the outline the cameras see; the opening
  parameters of a solid tab place nothing.
* k5: the tip, the centre of the far end, ``(0, length)``.

The mid-surface is used (not the lower surface as in the box tabs' ``tab_keypoints``,
0.5 mm below) because the cameras see the tab from both sides of its plane; the mid-sheet is
the one definition that is the same seen from above and below.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from .render import TAB_COLORS

__all__ = [
    "KEYPOINT_NAMES",
    "PullTabParams",
    "SOLID_SIDE_INSET",
    "SOLID_TIP_INSET",
    "bent_centre_line",
    "check_params",
    "deform_sheet_points",
    "hinge_pose",
    "pulltab_keypoints",
    "section_axes",
    "sample_pulltab_params",
    "transform_points",
]

KEYPOINT_NAMES = ("k1", "k2", "k3", "k4", "k5")
STYLES = ("loop", "solid")

# Material must stay around the opening: a frame strip thinner than this is not a tab.
MIN_FRAME = 0.0005
_MAX_BEND_DEG = 90.0  # beyond this the "bend" is a fold; the bend radius stays >> thickness
_MAX_TWIST_DEG = 45.0

# Ranges of sample_pulltab_params (the table of ``docs/design.md``, and our choices).
LENGTH_RANGE = (0.030, 0.045)  # table: 30-45 mm in front of the module
WIDTH_RANGE = (0.008, 0.012)  # table: 8-12 mm
THICKNESS_RANGE = (0.0008, 0.0012)  # table: about 1 mm
SIDE_STRIP_RANGE = (0.0015, 0.003)  # choice: (width - opening width) / 2
TIP_BAR_RANGE = (0.002, 0.005)  # choice: material between the opening and the tip
OPENING_FRACTION_RANGE = (0.35, 0.7)  # choice: of the length left for opening + hinge bar
MIN_HINGE_BAR = 0.002  # choice: material between the module and the opening
BEND_DEG_RANGE = (-30.0, 30.0)  # choice: strong bends both ways ("may deform with use")
TWIST_DEG_RANGE = (-8.0, 8.0)  # choice: small
COLOR_GAIN_RANGE = (0.85, 1.15)  # brightness jitter of the palette colour, as render.py
LOOP_PROBABILITY = 0.5
# Where a solid tab's k3, k4 are: the far corners of the opening of an average loop.
SOLID_SIDE_INSET = 0.5 * (SIDE_STRIP_RANGE[0] + SIDE_STRIP_RANGE[1])  # from each long edge
SOLID_TIP_INSET = 0.5 * (TIP_BAR_RANGE[0] + TIP_BAR_RANGE[1])  # back from the tip


@dataclass(frozen=True)
class PullTabParams:
    """Shape and colour of one pull tab (SI units; angles in degrees).

    Attributes
    ----------
    style : str
        'loop' (a frame around a rectangular opening) or 'solid' (a plate).
    length : float
        From the hinge to the tip, along the tab (m).
    width : float
        Across the tab (m).
    thickness : float
        Plate thickness (m).
    opening_length, opening_width : float
        The rectangular opening, centred across the tab and ending ``tip_bar_length`` before
        the tip. A solid tab has no opening; there these are drawn and checked but place
        nothing (its k3, k4 come from the outline, :attr:`far_corner`).
    tip_bar_length : float
        Material between the opening's far edge and the tip (m).
    bend_deg : float
        Total bend of the centre line from hinge to tip, a circular arc; positive curls the
        tip down (towards local -z), negative up. |bend| <= 90.
    twist_deg : float
        Turn of the tip's cross-section about the tab's long axis, growing linearly from 0
        at the hinge; right-handed about local +y. |twist| <= 45.
    rgb : tuple of float
        Colour, each channel in [0, 1].
    """

    style: str = "loop"
    length: float = 0.035
    width: float = 0.010
    thickness: float = 0.001
    opening_length: float = 0.018
    opening_width: float = 0.006
    tip_bar_length: float = 0.003
    bend_deg: float = 0.0
    twist_deg: float = 0.0
    rgb: tuple[float, float, float] = TAB_COLORS["blue"]

    def __post_init__(self) -> None:
        if self.style not in STYLES:
            raise ValueError(f"PullTabParams.style must be 'loop' or 'solid', got {self.style!r}")
        for item in fields(self):
            if item.name in ("style", "rgb"):
                continue
            value = getattr(self, item.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise ValueError(f"PullTabParams.{item.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"PullTabParams.{item.name} must be finite, got {value!r}")
        for name in ("length", "width", "thickness", "opening_length", "opening_width"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"PullTabParams.{name} must be > 0")
        if self.tip_bar_length < MIN_FRAME:
            raise ValueError(f"PullTabParams.tip_bar_length must be >= {MIN_FRAME} m")
        if self.opening_width > self.width - 2.0 * MIN_FRAME:
            raise ValueError("PullTabParams.opening_width leaves side strips thinner than 0.5 mm")
        if self.hinge_bar_length < MIN_FRAME:
            raise ValueError(
                "PullTabParams: opening_length + tip_bar_length leave less than 0.5 mm of "
                "material at the hinge"
            )
        if self.style == "solid" and (
            self.width <= 2.0 * SOLID_SIDE_INSET or self.length <= SOLID_TIP_INSET
        ):
            raise ValueError(
                f"a solid PullTabParams needs width > {2e3 * SOLID_SIDE_INSET:.1f} mm and "
                f"length > {1e3 * SOLID_TIP_INSET:.1f} mm (where its k3, k4 are)"
            )
        if self.thickness > 0.5 * self.width:
            raise ValueError("PullTabParams.thickness must be at most width / 2")
        if abs(self.bend_deg) > _MAX_BEND_DEG:
            raise ValueError(f"PullTabParams.bend_deg must be within +-{_MAX_BEND_DEG}")
        if abs(self.twist_deg) > _MAX_TWIST_DEG:
            raise ValueError(f"PullTabParams.twist_deg must be within +-{_MAX_TWIST_DEG}")
        rgb = np.asarray(self.rgb, dtype=float)
        if rgb.shape != (3,) or not np.all((rgb >= 0.0) & (rgb <= 1.0)):
            raise ValueError("PullTabParams.rgb must be 3 numbers in [0, 1]")
        object.__setattr__(self, "rgb", tuple(float(c) for c in rgb))

    @property
    def opening_far(self) -> float:
        """Sheet ``s`` of the opening's far edge (a loop's k3, k4 lie on it), m."""
        return self.length - self.tip_bar_length

    @property
    def far_corner(self) -> tuple[float, float]:
        """Sheet ``(x, s)`` of k3 (k4 is at ``(-x, s)``), m.

        A loop: the opening's far corner. A solid tab: inset from the outline by
        ``SOLID_SIDE_INSET`` and ``SOLID_TIP_INSET``.
        """
        if self.style == "loop":
            return 0.5 * self.opening_width, self.opening_far
        return 0.5 * self.width - SOLID_SIDE_INSET, self.length - SOLID_TIP_INSET

    @property
    def opening_near(self) -> float:
        """Sheet ``s`` of the opening's near (hinge side) edge, m."""
        return self.opening_far - self.opening_length

    @property
    def hinge_bar_length(self) -> float:
        """Material between the hinge and the opening, m."""
        return self.opening_near

    def to_vector(self) -> np.ndarray:
        """(10,) float64: style (0 loop, 1 solid), then the numbers in field order, rgb last.

        The order is ``PARAM_COLUMNS``.
        """
        numbers = [float(STYLES.index(self.style))]
        numbers += [float(getattr(self, name)) for name in PARAM_COLUMNS[1:-3]]
        return np.array(numbers + list(self.rgb))


PARAM_COLUMNS = (
    "style",
    "length",
    "width",
    "thickness",
    "opening_length",
    "opening_width",
    "tip_bar_length",
    "bend_deg",
    "twist_deg",
    "r",
    "g",
    "b",
)


def sample_pulltab_params(rng: np.random.Generator, style: str | None = None) -> PullTabParams:
    """Draw a random pull tab.

    Ranges (uniform unless stated): length 30-45 mm, width 8-12 mm, thickness 0.8-1.2 mm
    (``docs/design.md``); side strips 1.5-3 mm (opening width = width - 2 strips); tip bar
    2-5 mm; the opening takes 35-70 % of what remains after the tip bar and a 2 mm minimum
    hinge bar; bend -30..30 degrees; twist -8..8 degrees; colour one of ``TAB_COLORS``
    (black, blue, beige, purple, equally likely) times a brightness gain in 0.85-1.15;
    style loop or solid with equal probability unless given.

    Parameters
    ----------
    rng : numpy.random.Generator
    style : {'loop', 'solid'}, optional
        Fix the style instead of drawing it.

    Returns
    -------
    PullTabParams
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator")
    if style is not None and style not in STYLES:
        raise ValueError(f"style must be 'loop', 'solid' or None, got {style!r}")
    # Always draw the style so that fixing it leaves the other draws unchanged.
    drawn_style = "loop" if rng.uniform() < LOOP_PROBABILITY else "solid"
    length = rng.uniform(*LENGTH_RANGE)
    width = rng.uniform(*WIDTH_RANGE)
    thickness = rng.uniform(*THICKNESS_RANGE)
    side_strip = rng.uniform(*SIDE_STRIP_RANGE)
    tip_bar = rng.uniform(*TIP_BAR_RANGE)
    opening_length = rng.uniform(*OPENING_FRACTION_RANGE) * (length - tip_bar - MIN_HINGE_BAR)
    bend = rng.uniform(*BEND_DEG_RANGE)
    twist = rng.uniform(*TWIST_DEG_RANGE)
    palette = np.array(list(TAB_COLORS.values()))
    rgb = np.clip(palette[rng.integers(len(palette))] * rng.uniform(*COLOR_GAIN_RANGE), 0.0, 1.0)
    return PullTabParams(
        style=drawn_style if style is None else style,
        length=length,
        width=width,
        thickness=thickness,
        opening_length=opening_length,
        opening_width=width - 2.0 * side_strip,
        tip_bar_length=tip_bar,
        bend_deg=bend,
        twist_deg=twist,
        rgb=tuple(rgb),
    )


def check_params(params: object) -> PullTabParams:
    if not isinstance(params, PullTabParams):
        raise ValueError(f"params must be a PullTabParams, got {type(params).__name__}")
    return params


# ====================================================================== deformation
def bent_centre_line(params: PullTabParams, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bent mid-surface centre line c(s) and the arc angle theta(s) (up positive).

    Returns
    -------
    centre : (N, 3) array
    theta : (N,) array
    """
    curvature = -math.radians(params.bend_deg) / params.length  # 1 / m, up positive
    theta = curvature * s
    # sin(k s) / k and (1 - cos(k s)) / k written with sinc so that k -> 0 is exact.
    along = s * np.sinc(theta / np.pi)
    rise = s * np.sin(0.5 * theta) * np.sinc(theta / (2.0 * np.pi))
    zeros = np.zeros_like(s)
    centre = np.column_stack([zeros, along, 0.5 * params.thickness + rise])
    return centre, theta


def section_axes(params: PullTabParams, s: np.ndarray) -> tuple[np.ndarray, ...]:
    """Across, tangent and normal unit vectors of the (bent, twisted) cross-section at s.

    Returns
    -------
    across, tangent, normal : (N, 3) arrays, a right-handed frame per s
    """
    _, theta = bent_centre_line(params, s)
    phi = math.radians(params.twist_deg) * s / params.length
    zeros = np.zeros_like(s)
    tangent = np.column_stack([zeros, np.cos(theta), np.sin(theta)])
    arc_normal = np.column_stack([zeros, -np.sin(theta), np.cos(theta)])
    x_axis = np.column_stack([np.ones_like(s), zeros, zeros])
    cos_phi, sin_phi = np.cos(phi)[:, None], np.sin(phi)[:, None]
    across = cos_phi * x_axis + sin_phi * arc_normal
    normal = cos_phi * arc_normal - sin_phi * x_axis
    return across, tangent, normal


def deform_sheet_points(params: PullTabParams, sheet_points: np.ndarray) -> np.ndarray:
    """Map flat sheet coordinates to the bent, twisted tab in the tab frame.

    Parameters
    ----------
    params : PullTabParams
    sheet_points : (N, 3) array
        ``(x, s, z)``: across, arc length from the hinge, height above the lower surface
        (see the module docstring). Points outside the tab are mapped by the same formula.

    Returns
    -------
    (N, 3) array
        Tab-frame points. With no bend and no twist this is the identity.
    """
    params = check_params(params)
    sheet = np.asarray(sheet_points, dtype=float)
    if sheet.ndim != 2 or sheet.shape[1] != 3 or not np.isfinite(sheet).all():
        raise ValueError("sheet_points must be a finite (N, 3) array")
    centre, _ = bent_centre_line(params, sheet[:, 1])
    across, _, normal = section_axes(params, sheet[:, 1])
    height = sheet[:, 2] - 0.5 * params.thickness
    return centre + sheet[:, :1] * across + height[:, None] * normal


# ====================================================================== key points
def pulltab_keypoints(params: PullTabParams) -> np.ndarray:
    """k1..k5 in the tab frame (see the module docstring for their definition).

    Parameters
    ----------
    params : PullTabParams

    Returns
    -------
    (5, 3) array
        Rows k1, k2, k3, k4, k5.
    """
    params = check_params(params)
    half_w, mid = 0.5 * params.width, 0.5 * params.thickness
    corner_x, far = params.far_corner
    sheet = np.array(
        [
            [half_w, 0.0, mid],
            [-half_w, 0.0, mid],
            [corner_x, far, mid],
            [-corner_x, far, mid],
            [0.0, params.length, mid],
        ]
    )
    return deform_sheet_points(params, sheet)


# ====================================================================== placing a tab
def hinge_pose(hinge: np.ndarray, droop: float) -> np.ndarray:
    """T_world_tab (4, 4) of a tab hinged at ``hinge`` on a module facing world -y.

    The tab frame is the world frame turned half a turn about z (local +y = world -y, out of
    the switch; local +x = world -x; local +z = world +z), then tilted down about the hinge
    line by ``droop``: local +y becomes ``(0, -cos d, -sin d)`` and +z ``(0, -sin d, cos d)``.

    Parameters
    ----------
    hinge : (3,) array
        World position of the tab frame's origin (the module's top front edge, centre).
    droop : float
        Downward tilt in radians (|droop| < pi / 2).

    Returns
    -------
    (4, 4) array
    """
    hinge = np.asarray(hinge, dtype=float)
    if hinge.shape != (3,) or not np.isfinite(hinge).all():
        raise ValueError("hinge must be a finite (3,) point")
    droop = float(droop)
    if not (math.isfinite(droop) and abs(droop) < 0.5 * math.pi):
        raise ValueError("droop must be a finite angle in (-pi/2, pi/2) radians")
    c, s = math.cos(droop), math.sin(droop)
    pose = np.eye(4)
    pose[:3, :3] = [[-1.0, 0.0, 0.0], [0.0, -c, -s], [0.0, -s, c]]
    pose[:3, 3] = hinge
    return pose


def transform_points(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a (4, 4) rigid transform to (N, 3) points; returns (N, 3)."""
    pose = np.asarray(pose, dtype=float)
    points = np.asarray(points, dtype=float)
    if pose.shape != (4, 4) or points.ndim != 2 or points.shape[1] != 3:
        raise ValueError("transform_points needs a (4, 4) pose and (N, 3) points")
    return points @ pose[:3, :3].T + pose[:3, 3]
