"""The calibration target: a ChArUco board, its printed image and its detection in an image.

A ChArUco board is a chessboard with an ArUco marker in each white square: every chessboard
corner found carries an id, so a board seen only in part (the two gantry cameras converge
and rarely both see all of it) still gives matched 3D-2D pairs.

Board frame (OpenCV's): origin at the outer top-left chessboard corner, x to the right along
the squares, y down, z into the board (away from a viewer of the printed face); metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["BoardDetection", "ChArUcoBoard", "detect_board"]


@dataclass(frozen=True)
class ChArUcoBoard:
    """A ChArUco board definition (printed size, dictionary).

    Attributes
    ----------
    squares_x, squares_y : int
        Chessboard squares across and down (9 x 7: 48 inner corners).
    square_length : float
        Side of a chessboard square, m (15 mm: about 43 px at 0.2 m with the gantry's lens).
    marker_length : float
        Side of the ArUco marker inside a white square, m.
    dictionary : int
        ``cv2.aruco.DICT_*`` of the board's markers; a different one from the switch's
        markers, so neither detector sees the other's.
    """

    squares_x: int = 9
    squares_y: int = 7
    square_length: float = 0.015
    marker_length: float = 0.011
    dictionary: int = cv2.aruco.DICT_5X5_100

    def __post_init__(self) -> None:
        if not (3 <= self.squares_x <= 40 and 3 <= self.squares_y <= 40):
            raise ValueError("ChArUcoBoard: squares_x and squares_y must be in [3, 40]")
        if not 0.0 < self.marker_length < self.square_length:
            raise ValueError("ChArUcoBoard: need 0 < marker_length < square_length")

    @property
    def size(self) -> tuple[float, float]:
        """(width, height) of the chessboard area, m."""
        return self.squares_x * self.square_length, self.squares_y * self.square_length

    def cv_board(self) -> cv2.aruco.CharucoBoard:
        dictionary = cv2.aruco.getPredefinedDictionary(self.dictionary)
        return cv2.aruco.CharucoBoard(
            (self.squares_x, self.squares_y), self.square_length, self.marker_length, dictionary
        )

    @property
    def corners(self) -> np.ndarray:
        """(M, 3) inner chessboard corners in the board frame, m, indexed by ChArUco id."""
        return np.asarray(self.cv_board().getChessboardCorners(), dtype=np.float64)

    def image(self, pixels_per_metre: float, margin_squares: float = 0.5) -> np.ndarray:
        """The printed board, (H, W) uint8, with a white margin around the chessboard.

        Parameters
        ----------
        pixels_per_metre : float
            Print resolution; ``square_length * pixels_per_metre`` must be a whole number
            of pixels, so that texture pixels fall exactly on the board's corners.
        margin_squares : float
            White margin on every side, in squares (ArUco needs a quiet zone).

        Returns
        -------
        (H, W) uint8 array
            Row 0 is the board's top (y = -margin), column 0 its left (x = -margin).
        """
        square_px = self.square_length * pixels_per_metre
        margin_px = margin_squares * square_px
        if abs(square_px - round(square_px)) > 1e-6 or abs(margin_px - round(margin_px)) > 1e-6:
            raise ValueError("ChArUcoBoard.image: squares and margin must be whole pixels")
        square_px, margin_px = round(square_px), round(margin_px)
        size = (
            self.squares_x * square_px + 2 * margin_px,
            self.squares_y * square_px + 2 * margin_px,
        )
        return self.cv_board().generateImage(size, marginSize=margin_px, borderBits=1)


@dataclass(frozen=True)
class BoardDetection:
    """The board corners found in one image.

    Attributes
    ----------
    ids : (N,) int array
        ChArUco corner ids (rows of :attr:`ChArUcoBoard.corners`).
    object_points : (N, 3) float64 array
        The corners in the board frame, m.
    image_points : (N, 2) float64 array
        Their pixels (u, v), sub-pixel, in the image as captured (distorted).
    """

    ids: np.ndarray
    object_points: np.ndarray
    image_points: np.ndarray

    def common(self, other: BoardDetection) -> tuple[BoardDetection, BoardDetection]:
        """The two detections restricted to the corner ids both contain, in the same order."""
        shared = np.intersect1d(self.ids, other.ids)
        pick = lambda d: BoardDetection(  # noqa: E731
            shared, d.object_points[_rows(d.ids, shared)], d.image_points[_rows(d.ids, shared)]
        )
        return pick(self), pick(other)


def _rows(ids: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    order = np.argsort(ids)
    return order[np.searchsorted(ids, wanted, sorter=order)]


def detect_board(image: np.ndarray, board: ChArUcoBoard, min_corners: int = 6) -> BoardDetection:
    """Find the board's ChArUco corners in an image.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) uint8 array
        Grey or RGB.
    board : ChArUcoBoard
    min_corners : int
        Fewer corners than this (6: enough for a homography with margin) count as not found.

    Returns
    -------
    BoardDetection

    Raises
    ------
    ValueError
        If the image is not an 8-bit image, or fewer than ``min_corners`` corners were found.
    """
    grey = _grey(image)
    detector = cv2.aruco.CharucoDetector(board.cv_board())
    corners, ids, _, _ = detector.detectBoard(grey)
    found = 0 if ids is None else len(ids)
    if found < min_corners:
        raise ValueError(
            f"detect_board: found {found} board corners, need at least {min_corners} "
            "(is the ChArUco board in view, in focus and lit?)"
        )
    ids = ids.reshape(-1).astype(np.int64)
    return BoardDetection(
        ids=ids,
        object_points=board.corners[ids],
        image_points=corners.reshape(-1, 2).astype(np.float64),
    )


def _grey(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.dtype != np.uint8 or image.ndim not in (2, 3) or image.size == 0:
        raise ValueError("expected a non-empty (H, W) or (H, W, 3) uint8 image")
    if image.ndim == 3:
        if image.shape[2] != 3:
            raise ValueError(f"expected an RGB image with 3 channels, got {image.shape[2]}")
        return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    return np.ascontiguousarray(image)
