"""Segmentation prompts for a pull tab: the first one (from the switch model) and the refined one.

No simulator here: perception on a real robot builds the same prompts from its switch model
and calibration (paper.txt III-A-1, ``docs/design.md``).

First prompt
------------
What the robot knows before looking is where the port is: the hinge ``h``, the centre of the
module's top front edge, in the world. The *expected tab region* is the world box

* x: ``h.x -/+ 7.5 mm`` (the widest tab, 12 mm, plus twist and margin),
* y: ``h.y - 48 mm .. h.y + 1 mm`` (the longest tab, 45 mm, plus margin; world -y is out of
  the switch),
* z: ``h.z - 6 mm .. h.z + 14 mm`` (a 45 mm tab bent up by 30 degrees lifts its tip 11.5 mm;
  tabs that droop stay above their cable, about 3 mm below the hinge).

Its eight corners projected into the image bound the prompt *box* (the paper's "range
borders"); the *background point* is the projection of ``h + (0, -17 mm, 0.5 mm)``, the
centre of k1..k4 of a mid-range loop tab (37.5 mm long, opening ending 3.5 mm before
the tip): inside its opening. On a solid tab, or a long or bent one, that point lands on the
tab - the failure the refinement fixes.

Refined prompt
--------------
From the first key points: background point at the centre of k1..k4, foreground points at
the midpoints of k3-k5 and k4-k5; the box is kept.

Pixels follow ``docs/design.md``: (u, v) = (column, row), origin at the top-left pixel
centre. Boxes are ``(u_min, v_min, u_max, v_max)``. Point labels: 1 foreground,
0 background (SAM's convention).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "REGION_ABOVE",
    "REGION_BELOW",
    "REGION_HALF_WIDTH",
    "REGION_LENGTH",
    "Prompt",
    "expected_tab_region",
    "first_prompt",
    "refined_prompt",
]

REGION_HALF_WIDTH = 0.0075
REGION_LENGTH = 0.048
REGION_BEHIND = 0.001
REGION_BELOW = 0.006
REGION_ABOVE = 0.014
# Centre of k1..k4 of a mid-range loop tab, relative to the hinge (world, the tab along -y).
NOMINAL_OPENING_CENTRE = np.array([0.0, -0.017, 0.0005])


@dataclass(frozen=True)
class Prompt:
    """A box and labelled points for a promptable segmenter.

    Attributes
    ----------
    box : (4,) float array
        ``(u_min, v_min, u_max, v_max)`` in pixels.
    points : (P, 2) float array
        Pixel positions (u, v).
    labels : (P,) int array
        1 foreground, 0 background.
    """

    box: np.ndarray
    points: np.ndarray
    labels: np.ndarray


def _check_hinge(hinge: object) -> np.ndarray:
    hinge = np.asarray(hinge, dtype=float)
    if hinge.shape != (3,) or not np.isfinite(hinge).all():
        raise ValueError("hinge must be a finite (3,) world point")
    return hinge


def expected_tab_region(hinge: np.ndarray) -> np.ndarray:
    """Corners of the world box where a port's pull tab can be (see the module docstring).

    Parameters
    ----------
    hinge : (3,) array
        World centre of the module's top front edge.

    Returns
    -------
    (8, 3) array
        The box's corners.
    """
    hinge = _check_hinge(hinge)
    low = hinge + [-REGION_HALF_WIDTH, -REGION_LENGTH, -REGION_BELOW]
    high = hinge + [REGION_HALF_WIDTH, REGION_BEHIND, REGION_ABOVE]
    corners = np.array(np.meshgrid(*zip(low, high), indexing="ij")).reshape(3, -1).T
    return np.ascontiguousarray(corners)


def first_prompt(camera, hinge: np.ndarray) -> Prompt:
    """The prompt the robot has before looking: region box and one background point.

    Parameters
    ----------
    camera : tabgrasp.Camera
    hinge : (3,) array
        World centre of the port's module top front edge.

    Returns
    -------
    Prompt
        Box (the projected region's bounding rectangle, not clipped to the image) and one
        background point (label 0).

    Raises
    ------
    ValueError
        If part of the region is at or behind the camera.
    """
    hinge = _check_hinge(hinge)
    corners = expected_tab_region(hinge)
    pixels = camera.project(corners)
    if not np.isfinite(pixels).all():
        raise ValueError("the expected tab region is (partly) behind the camera")
    box = np.concatenate([pixels.min(axis=0), pixels.max(axis=0)])
    point = camera.project((hinge + NOMINAL_OPENING_CENTRE)[None])
    return Prompt(box=box, points=point, labels=np.zeros(1, dtype=np.int64))


def refined_prompt(box: np.ndarray, keypoints: np.ndarray) -> Prompt:
    """The paper's refinement: background at the centre of k1..k4, foreground at the
    midpoints of k3-k5 and k4-k5.

    Parameters
    ----------
    box : (4,) array
        Kept as it is.
    keypoints : (5, 2) array
        Detected k1..k5 in pixels.

    Returns
    -------
    Prompt
        Points (3, 2): background, then the two foreground points; labels (0, 1, 1).
    """
    box = np.asarray(box, dtype=float)
    keypoints = np.asarray(keypoints, dtype=float)
    if box.shape != (4,) or keypoints.shape != (5, 2):
        raise ValueError("refined_prompt needs a (4,) box and (5, 2) key points")
    if not (np.isfinite(box).all() and np.isfinite(keypoints).all()):
        raise ValueError("refined_prompt: box and key points must be finite")
    background = keypoints[:4].mean(axis=0)
    foreground = 0.5 * (keypoints[2:4] + keypoints[4])
    points = np.vstack([background, foreground])
    return Prompt(box=box.copy(), points=points, labels=np.array([0, 1, 1], dtype=np.int64))
