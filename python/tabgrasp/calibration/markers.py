"""ArUco markers on the switch face and the switch pose they give (``cv2.aruco`` + solvePnP).

Switch frame: the world frame of ``docs/design.md`` for a switch at its nominal place: x along
the port rows, y into the switch, z up, front face the plane y = 0, origin at the face's
centre. The markers lie on the face (y = 0); a marker is read by a viewer in front of it
(at y < 0), so its image-right is +x and its image-down is -z.

The pose is one rigid transform fitted to every marker corner seen in every view: the gantry
reports where the rig is, the calibration says where each camera sits on it, and the markers'
corners in all views are reprojected together (Gauss-Newton through ``least_squares``), so
markers at both ends of the 19" face fix the rotation even though each view sees one end.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from .board import _grey

__all__ = ["MarkerView", "SwitchMarkers", "SwitchPose", "detect_markers", "estimate_switch_pose"]


def _ear_centres() -> tuple[tuple[float, float], ...]:
    # Two markers on each rack ear (x = +-230.5 mm, the ears span 220-241 mm), above and below
    # the port rows' height, where no cable or bundle hangs in front of them.
    return tuple((x, z) for x in (-0.2305, 0.2305) for z in (0.011, -0.011))


@dataclass(frozen=True)
class SwitchMarkers:
    """Where the ArUco markers are on the switch face.

    Attributes
    ----------
    centres : tuple of (x, z)
        Marker centres on the face, switch frame, m; marker ``ids[i]`` at ``centres[i]``.
    ids : tuple of int
    marker_length : float
        Side of a marker including its black border, m (16 mm: about 46 px at 0.2 m).
    dictionary : int
        ``cv2.aruco.DICT_*``.
    """

    centres: tuple = field(default_factory=_ear_centres)
    ids: tuple = (0, 1, 2, 3)
    marker_length: float = 0.016
    dictionary: int = cv2.aruco.DICT_4X4_50

    def __post_init__(self) -> None:
        if len(self.centres) != len(self.ids) or len(self.ids) == 0:
            raise ValueError("SwitchMarkers: need one centre per id, and at least one marker")
        if len(set(self.ids)) != len(self.ids):
            raise ValueError("SwitchMarkers: ids must be distinct")

    def corners(self, marker_id: int) -> np.ndarray:
        """(4, 3) corners of a marker in the switch frame, m, in ArUco's order (top-left,
        top-right, bottom-right, bottom-left as the viewer sees them)."""
        x, z = self.centres[self.ids.index(int(marker_id))]
        h = 0.5 * self.marker_length
        return np.array(
            [[x - h, 0, z + h], [x + h, 0, z + h], [x + h, 0, z - h], [x - h, 0, z - h]]
        )

    def image(self, marker_id: int, side_px: int) -> np.ndarray:
        """(side_px, side_px) uint8 print of one marker (its border included)."""
        dictionary = cv2.aruco.getPredefinedDictionary(self.dictionary)
        return cv2.aruco.generateImageMarker(dictionary, int(marker_id), int(side_px), borderBits=1)


@dataclass(frozen=True)
class MarkerView:
    """The switch markers' corners seen in one image.

    Attributes
    ----------
    T_world_camera : (4, 4) array
        Where the camera was (gantry pose times the calibrated T_rig_camera).
    K : (3, 3) array
    dist : (5,) array
    object_points : (N, 3) array
        Corners in the switch frame, m.
    image_points : (N, 2) array
        Their pixels as captured, px.
    """

    T_world_camera: np.ndarray
    K: np.ndarray
    dist: np.ndarray
    object_points: np.ndarray
    image_points: np.ndarray


@dataclass(frozen=True)
class SwitchPose:
    """The estimated switch pose.

    Attributes
    ----------
    T_world_switch : (4, 4) array
    rms_px : float
        RMS reprojection error of every corner used, px.
    corners : int
        Marker corners used (4 per marker per view).
    views : int
    """

    T_world_switch: np.ndarray
    rms_px: float
    corners: int
    views: int


def detect_markers(image: np.ndarray, markers: SwitchMarkers) -> tuple[np.ndarray, np.ndarray]:
    """The known switch markers in an image, corners refined to sub-pixel.

    Returns
    -------
    object_points : (4 M, 3) array
        Switch-frame corners of the M markers found (ids not in ``markers`` are ignored).
    image_points : (4 M, 2) array
        Their pixels, px. Both are empty (0 rows) when no marker was found.
    """
    parameters = cv2.aruco.DetectorParameters()
    parameters.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    parameters.cornerRefinementWinSize = 4  # markers are ~40 px: a window inside a cell
    dictionary = cv2.aruco.getPredefinedDictionary(markers.dictionary)
    corners, ids, _ = cv2.aruco.ArucoDetector(dictionary, parameters).detectMarkers(_grey(image))
    objects, pixels = [np.zeros((0, 3))], [np.zeros((0, 2))]
    for marker_corners, marker_id in zip(corners, [] if ids is None else ids.reshape(-1)):
        if int(marker_id) in markers.ids:
            objects.append(markers.corners(int(marker_id)))
            pixels.append(marker_corners.reshape(4, 2).astype(np.float64))
    return np.vstack(objects), np.vstack(pixels)


def estimate_switch_pose(views: list[MarkerView], min_corners: int = 8) -> SwitchPose:
    """T_world_switch from marker corners seen by calibrated cameras at known poses.

    Parameters
    ----------
    views : list of MarkerView
        Views with no corners are skipped.
    min_corners : int
        Fewer corners over all views (two markers) give no pose.

    Raises
    ------
    ValueError
        Fewer than ``min_corners`` corners in all views together.
    """
    views = [v for v in views if len(v.image_points) > 0]
    total = sum(len(v.image_points) for v in views)
    if total < min_corners:
        raise ValueError(
            f"estimate_switch_pose: {total} marker corners in {len(views)} views, need at "
            f"least {min_corners} (are the switch's markers in view?)"
        )
    # Start from the single view with the most corners: solvePnP there, moved to the world.
    best = max(views, key=lambda v: len(v.image_points))
    ok, rvec, tvec = cv2.solvePnP(
        best.object_points, best.image_points, best.K, best.dist, flags=cv2.SOLVEPNP_IPPE
    )
    if not ok:
        raise ValueError("estimate_switch_pose: solvePnP found no pose for the markers")
    T_camera_switch = np.eye(4)
    T_camera_switch[:3, :3] = cv2.Rodrigues(rvec)[0]
    T_camera_switch[:3, 3] = tvec.reshape(3)
    start = best.T_world_camera @ T_camera_switch
    x0 = np.concatenate([Rotation.from_matrix(start[:3, :3]).as_rotvec(), start[:3, 3]])
    fit = least_squares(_residuals, x0, args=(views,), method="lm", xtol=1e-12, ftol=1e-12)
    residuals = _residuals(fit.x, views)
    return SwitchPose(
        T_world_switch=_pose(fit.x),
        rms_px=float(np.sqrt(np.mean(residuals.reshape(-1, 2) ** 2) * 2)),
        corners=total,
        views=len(views),
    )


def _pose(x: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(x[:3]).as_matrix()
    T[:3, 3] = x[3:]
    return T


def _residuals(x: np.ndarray, views: list[MarkerView]) -> np.ndarray:
    T_world_switch = _pose(x)
    out = []
    for view in views:
        T_camera_switch = np.linalg.inv(view.T_world_camera) @ T_world_switch
        rvec = cv2.Rodrigues(T_camera_switch[:3, :3])[0]
        pixels, _ = cv2.projectPoints(
            view.object_points, rvec, T_camera_switch[:3, 3], view.K, view.dist
        )
        out.append((pixels.reshape(-1, 2) - view.image_points).ravel())
    return np.concatenate(out)
