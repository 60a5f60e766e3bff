"""The closed triangle mesh and the contact boxes of a parametric pull tab.

Both are built from the tab's deformed sheet (:mod:`tabgrasp.sim.pulltab`: frames, bend and
twist, :func:`~tabgrasp.sim.pulltab.deform_sheet_points`); the mesh is what the cameras see,
the boxes what the cables touch (MuJoCo collides a mesh through its convex hull, which would
fill a loop's opening).
"""

from __future__ import annotations

import numpy as np

from .pulltab import (
    PullTabParams,
    bent_centre_line,
    check_params,
    deform_sheet_points,
    section_axes,
)

__all__ = ["pulltab_collision_boxes", "pulltab_mesh"]

_MAX_SEGMENTS = 1000
_MERGE_TOLERANCE = 1e-6  # m: grid lines this close to an opening edge are dropped


def _grid_lines(params: PullTabParams, segments: int) -> tuple[np.ndarray, np.ndarray]:
    """Across (x) and along (s) grid lines of the flat outline, opening edges included."""
    half_w, half_ow = 0.5 * params.width, 0.5 * params.opening_width
    if params.style == "loop":
        x_lines = np.array([-half_w, -half_ow, half_ow, half_w])
    else:
        x_lines = np.array([-half_w, half_w])
    uniform = np.linspace(0.0, params.length, segments + 1)
    edges = np.array([params.opening_near, params.opening_far])
    if params.style == "loop":
        near_an_edge = np.min(np.abs(uniform[:, None] - edges[None, :]), axis=1) < _MERGE_TOLERANCE
        uniform = np.concatenate([uniform[~near_an_edge], edges])
    return x_lines, np.sort(uniform)


def _filled_cells(params: PullTabParams, x_lines: np.ndarray, s_lines: np.ndarray) -> np.ndarray:
    """(nx, ns) bool: which grid cells are material (all but the opening's cells)."""
    filled = np.ones((len(x_lines) - 1, len(s_lines) - 1), dtype=bool)
    if params.style == "loop":
        s_mid = 0.5 * (s_lines[:-1] + s_lines[1:])
        in_opening = (s_mid > params.opening_near) & (s_mid < params.opening_far)
        filled[1, in_opening] = False  # the middle column of the 3 across is the opening
    return filled


def _oriented_quad(
    corners: list[int], flat: np.ndarray, outward: np.ndarray
) -> list[tuple[int, int, int]]:
    """Two triangles of a quad, wound so their normal (flat geometry) points ``outward``.

    The split is always along the diagonal corners[0]-corners[2], whichever the winding:
    a twisted quad is not planar, and the top and bottom faces of a cell split along
    different diagonals would bulge apart (about 1 % more volume at 8 degrees of twist).
    """
    a, b, c, d = corners
    normal = np.cross(flat[b] - flat[a], flat[c] - flat[a])
    if normal @ outward < 0.0:
        b, d = d, b
    return [(a, b, c), (a, c, d)]


def pulltab_mesh(params: PullTabParams, segments: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """Closed triangle surface of the tab in the tab frame.

    The flat outline (a plate, or a frame around the opening) is cut into a grid of cells
    (the opening's edges are grid lines, and ``segments`` uniform cuts along the length
    carry the bend and twist); the material cells are extruded through the thickness, and
    their top and bottom faces plus the walls between material and non-material cells form
    the surface. Vertices are shared, so every edge belongs to exactly two triangles, and the
    triangles are wound counter-clockwise seen from outside (MuJoCo's convention). The
    vertices are then deformed by :func:`deform_sheet_points`.

    Parameters
    ----------
    params : PullTabParams
    segments : int
        Uniform cuts along the length (1..1000); 24 keep a 30 degree bend within 0.01 mm of
        its arc.

    Returns
    -------
    vertices : (V, 3) float64 array
    faces : (F, 3) int32 array
        Indices into ``vertices``.
    """
    params = check_params(params)
    if isinstance(segments, bool) or not isinstance(segments, (int, np.integer)):
        raise ValueError(f"segments must be an int, got {segments!r}")
    if not 1 <= segments <= _MAX_SEGMENTS:
        raise ValueError(f"segments must be in [1, {_MAX_SEGMENTS}], got {segments}")
    x_lines, s_lines = _grid_lines(params, int(segments))
    filled = _filled_cells(params, x_lines, s_lines)
    nx, ns = len(x_lines), len(s_lines)

    def node(i: int, j: int, layer: int) -> int:
        return (layer * ns + j) * nx + i

    grid = np.meshgrid(x_lines, s_lines, [0.0, params.thickness], indexing="ij")  # [i, j, layer]
    flat = np.stack(grid, axis=-1).transpose(2, 1, 0, 3).reshape(-1, 3)  # row = node(i, j, layer)

    def is_filled(i: int, j: int) -> bool:
        return 0 <= i < nx - 1 and 0 <= j < ns - 1 and bool(filled[i, j])

    up, across, along = np.eye(3)[2], np.eye(3)[0], np.eye(3)[1]
    faces: list[tuple[int, int, int]] = []
    for i in range(nx - 1):
        for j in range(ns - 1):
            if not filled[i, j]:
                continue
            for layer, outward in ((1, up), (0, -up)):
                quad = [node(i, j, layer), node(i + 1, j, layer)]
                quad += [node(i + 1, j + 1, layer), node(i, j + 1, layer)]
                faces += _oriented_quad(quad, flat, outward)
            # Walls where the neighbour is empty: (neighbour, edge nodes, outward direction).
            for (di, dj), edge, outward in (
                ((-1, 0), ((i, j), (i, j + 1)), -across),
                ((1, 0), ((i + 1, j), (i + 1, j + 1)), across),
                ((0, -1), ((i, j), (i + 1, j)), -along),
                ((0, 1), ((i, j + 1), (i + 1, j + 1)), along),
            ):
                if is_filled(i + di, j + dj):
                    continue
                (i0, j0), (i1, j1) = edge
                quad = [node(i0, j0, 0), node(i1, j1, 0), node(i1, j1, 1), node(i0, j0, 1)]
                faces += _oriented_quad(quad, flat, outward)
    vertices = deform_sheet_points(params, flat)
    return vertices, np.asarray(faces, dtype=np.int32)


def pulltab_collision_boxes(
    params: PullTabParams, n_boxes: int = 4
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Convex boxes approximating the tab for contacts, in the tab frame.

    MuJoCo collides meshes through their convex hull, which would fill a loop's opening and
    the hollow of a bent tab; a chain of thin boxes along the bent, twisted centre line
    follows the shape instead. Each box is the full width of the tab (it covers the opening:
    a cable cannot thread through a loop it did not start in) and the chord of its piece of
    the centre line long.

    Parameters
    ----------
    params : PullTabParams
    n_boxes : int
        Boxes along the length (1..100).

    Returns
    -------
    list of (centre (3,), rotation (3, 3), half_sizes (3,))
        Rotation columns: the box's x (across), y (along the chord), z (normal) axes.
    """
    params = check_params(params)
    if isinstance(n_boxes, bool) or not isinstance(n_boxes, (int, np.integer)):
        raise ValueError(f"n_boxes must be an int, got {n_boxes!r}")
    if not 1 <= n_boxes <= 100:
        raise ValueError(f"n_boxes must be in [1, 100], got {n_boxes}")
    ends = np.linspace(0.0, params.length, int(n_boxes) + 1)
    centre_line, _ = bent_centre_line(params, ends)
    middles = 0.5 * (ends[:-1] + ends[1:])
    across, _, normal = section_axes(params, middles)
    boxes = []
    for k in range(int(n_boxes)):
        chord = centre_line[k + 1] - centre_line[k]
        chord_length = float(np.linalg.norm(chord))
        along = chord / chord_length
        # Orthonormalise the section's axes against the chord (they differ by the tiny
        # angle between the chord and the tangent at the middle).
        x_axis = across[k] - (across[k] @ along) * along
        x_axis /= np.linalg.norm(x_axis)
        rotation = np.column_stack([x_axis, along, np.cross(x_axis, along)])
        if rotation[:, 2] @ normal[k] < 0.0:  # keep z on the normal side
            rotation[:, 2] *= -1.0
            rotation[:, 0] *= -1.0
        centre = 0.5 * (centre_line[k] + centre_line[k + 1])
        half = np.array([0.5 * params.width, 0.5 * chord_length, 0.5 * params.thickness])
        boxes.append((centre, rotation, half))
    return boxes
