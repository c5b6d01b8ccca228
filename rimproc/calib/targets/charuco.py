"""ChArUco targets: the board spec and its corners in image files, by OpenCV's aruco module.

A ChArUco board is a chessboard whose light squares hold ArUco markers. Every
inner corner has an id, so a view that shows part of the board still gives
its corners with their identities: boards that run off the image, or are
partly hidden, still calibrate (a plain chessboard must be seen whole).

A board is named ``charuco:SXxSY:SQUARE_M:MARKER_M:DICT``: squares across and
down, the square and the marker side in metres and OpenCV's dictionary
(``DICT_4X4_50``, ``DICT_6X6_250``, ...), the arguments of
``cv2.aruco.CharucoBoard((SX, SY), SQUARE_M, MARKER_M, dictionary)``. Its
inner corner ``k`` is OpenCV's ChArUco corner id ``k``, at
``board.getChessboardCorners()[k]`` in the board frame (z = 0).

Corners come from ``cv2.aruco.CharucoDetector.detectBoard`` (markers, then
the chessboard corners between them interpolated and refined to sub-pixel).
A view with fewer than ``MIN_CORNERS`` corners is skipped: a pose and the
intrinsics' share of it need more than a homography's four.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from rimproc.errors import InputError, input_error

__all__ = ["CharucoBoard", "MIN_CORNERS", "find_charuco", "observations_from_charuco_images"]

#: Views with fewer corners than this are skipped.
MIN_CORNERS = 8


@dataclass(frozen=True)
class CharucoBoard:
    """A ChArUco board of ``squares_x x squares_y`` squares (OpenCV's layout)."""

    squares_x: int
    squares_y: int
    square_m: float
    marker_m: float
    dictionary: str

    @classmethod
    def parse(cls, spec: str) -> "CharucoBoard":
        """Parse ``charuco:SXxSY:SQUARE_M:MARKER_M:DICT`` (InputError with the accepted form otherwise)."""
        import cv2

        m = re.fullmatch(r"\s*charuco:(\d+)x(\d+):([0-9.eE+-]+):([0-9.eE+-]+):(DICT_\w+)\s*", str(spec))
        form = ("expected charuco:SXxSY:SQUARE_M:MARKER_M:DICT (squares across and down, square and "
                "marker side in metres, OpenCV's dictionary), e.g. charuco:5x7:0.04:0.02:DICT_6X6_250")
        if m is None:
            raise InputError(f"board {spec!r}: {form}")
        try:
            square, marker = float(m.group(3)), float(m.group(4))
        except ValueError:
            raise InputError(f"board {spec!r}: {form}") from None
        if not hasattr(cv2.aruco, m.group(5)):
            raise InputError(f"board {spec!r}: OpenCV has no dictionary {m.group(5)}")
        board = cls(int(m.group(1)), int(m.group(2)), square, marker, m.group(5))
        if board.squares_x < 3 or board.squares_y < 3 or not 0 < marker < square:
            raise InputError(f"board {spec!r}: needs at least 3 x 3 squares and 0 < marker side < square side")
        return board

    @property
    def spec(self) -> str:
        return f"charuco:{self.squares_x}x{self.squares_y}:{self.square_m:g}:{self.marker_m:g}:{self.dictionary}"

    def opencv(self):
        """The ``cv2.aruco.CharucoBoard``."""
        import cv2

        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard((self.squares_x, self.squares_y), self.square_m, self.marker_m, dictionary)

    @property
    def num_corners(self) -> int:
        return (self.squares_x - 1) * (self.squares_y - 1)

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(str(k) for k in range(self.num_corners))

    @property
    def points_m(self) -> np.ndarray:
        """(N, 3) inner-corner coordinates in the board frame [m], by ChArUco corner id."""
        return np.asarray(self.opencv().getChessboardCorners(), float).reshape(-1, 3)


def find_charuco(gray: np.ndarray, board: CharucoBoard) -> tuple[np.ndarray, np.ndarray] | None:
    """The ChArUco corners seen in an 8-bit grey image: ``(ids (K,), corners (K, 2) [px])``, or None.

    None when fewer than ``MIN_CORNERS`` corners are found.
    """
    import cv2

    corners, ids, _, _ = cv2.aruco.CharucoDetector(board.opencv()).detectBoard(gray)
    if ids is None or len(ids) < MIN_CORNERS:
        return None
    ids = np.asarray(ids, int).ravel()
    order = np.argsort(ids)
    return ids[order], np.asarray(corners, float).reshape(-1, 2)[order]


def observations_from_charuco_images(pattern, board: CharucoBoard):
    """ChArUco corners in image files, each view with the corners it shows.

    Parameters
    ----------
    pattern : str or sequence of path
        A glob pattern (``'DIR/*.png'``) or the files themselves.
    board : CharucoBoard

    Returns
    -------
    observations : Observations
        One station an image with at least ``MIN_CORNERS`` corners, named by
        its file name (not validated).
    skipped : list of str
        ``"NAME (no board)"`` and ``"NAME (WxH, not W0xH0)"`` for the images left out.
    """
    from rimproc.calib.bundle.observations import Observations
    from rimproc.calib.targets.chessboard import read_images, to_gray_u8

    where, images, common, skipped = read_images(pattern)
    names, si, ti, uv = [], [], [], []
    for name, img in images:
        found = find_charuco(to_gray_u8(img), board)
        if found is None:
            skipped.append(f"{name} (no board)")
            continue
        ids, c = found
        si.append(np.full(len(ids), len(names)))
        ti.append(ids)
        uv.append(c)
        names.append(name)
    if not names:
        raise input_error(where, f"no image shows at least {MIN_CORNERS} corners of the {board.spec} board")
    obs = Observations(tuple(int(v) for v in common), board.ids, board.points_m, tuple(names),
                       np.concatenate(si), np.concatenate(ti), np.concatenate(uv))
    return obs, skipped
