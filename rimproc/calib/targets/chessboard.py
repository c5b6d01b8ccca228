"""Chessboard targets: the board spec, corners by OpenCV, observations of image files and recordings.

A board is named ``chessboard:COLSxROWS:SQUARE_M`` (inner corners across and
down, square side in metres), as on the command line (``--board``) and in a
recording's root attribute ``board``. Corner ``r * COLS + c`` (row r, column
c, in OpenCV's order) sits at ``(c * SQUARE_M, r * SQUARE_M, 0)`` in the
board frame.

Corners: ``cv2.findChessboardCorners`` (adaptive threshold, normalised
image) refined by ``cv2.cornerSubPix``, as OpenCV's calibration tutorial
does; where it finds no board, ``cv2.findChessboardCornersSB`` is tried
(it finds boards the classic detector misses, sub-pixel already). The
refinement window is 11 px (OpenCV's tutorial) or 0.4 of the smallest
corner spacing when that is smaller (low-resolution ToF images).

Images of one calibration must share one size: images of another size than
the most common one are skipped, each listed with its size (a camera's
intrinsics belong to one image size; resizing or cropping is the user's
choice to make, not ours).
"""

from __future__ import annotations

import glob
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rimproc.errors import InputError, input_error

__all__ = ["Chessboard", "find_chessboard", "find_chessboard_small", "read_images", "SMALL_IMAGE_PX", "to_gray_u8", "observations_from_images",
           "observations_from_amplitude"]


@dataclass(frozen=True)
class Chessboard:
    """A chessboard of ``cols x rows`` inner corners and ``square_m`` squares."""

    cols: int
    rows: int
    square_m: float

    @classmethod
    def parse(cls, spec: str) -> "Chessboard":
        """Parse ``chessboard:COLSxROWS:SQUARE_M`` (InputError with the accepted form otherwise)."""
        m = re.fullmatch(r"\s*chessboard:(\d+)x(\d+):([0-9.eE+-]+)\s*", str(spec))
        if m is None:
            raise InputError(f"board {spec!r}: expected chessboard:COLSxROWS:SQUARE_M "
                             "(inner corners, square side in metres), e.g. chessboard:9x6:0.025")
        try:
            square = float(m.group(3))
        except ValueError:
            raise InputError(f"board {spec!r}: the square side must be a number of metres") from None
        board = cls(int(m.group(1)), int(m.group(2)), square)
        if board.cols < 2 or board.rows < 2 or not square > 0:
            raise InputError(f"board {spec!r}: needs at least 2 x 2 inner corners and a positive square side")
        return board

    @property
    def spec(self) -> str:
        return f"chessboard:{self.cols}x{self.rows}:{self.square_m:g}"

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(str(k) for k in range(self.cols * self.rows))

    @property
    def points_m(self) -> np.ndarray:
        """(COLS*ROWS, 3) corner coordinates in the board frame [m], OpenCV's corner order."""
        r, c = np.divmod(np.arange(self.cols * self.rows), self.cols)
        return np.stack([c * self.square_m, r * self.square_m, np.zeros(len(r))], axis=1).astype(float)


def to_gray_u8(image: np.ndarray) -> np.ndarray:
    """An 8-bit grey image: colour converted, other depths stretched from the 0.5 to the 99.5 percentile."""
    import cv2

    img = np.asarray(image)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    if img.dtype == np.uint8:
        return img
    f = np.asarray(img, float)
    ok = np.isfinite(f)
    if not ok.any():
        return np.zeros(f.shape, np.uint8)
    lo, hi = np.percentile(f[ok], [0.5, 99.5])
    g = np.clip((np.where(ok, f, lo) - lo) / max(hi - lo, 1e-12), 0.0, 1.0)
    return np.round(255 * g).astype(np.uint8)


def find_chessboard(gray: np.ndarray, board: Chessboard, refine_on: np.ndarray | None = None) -> np.ndarray | None:
    """The board's corners ``(COLS*ROWS, 2)`` [px] in an 8-bit grey image, or None when it is not found.

    ``refine_on``: a float image of the same scene to refine the corners on (a ToF amplitude image,
    without the 8-bit quantisation the detector needs); default ``gray``.
    """
    import cv2

    size = (board.cols, board.rows)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(gray, size, flags=flags)
    if found:
        c = corners.reshape(board.rows, board.cols, 2)
        spacing = min(np.min(np.linalg.norm(np.diff(c, axis=0), axis=2)),
                      np.min(np.linalg.norm(np.diff(c, axis=1), axis=2)))
        half = int(max(2, min(11, np.floor(0.4 * spacing))))
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
        fine = gray if refine_on is None else np.ascontiguousarray(refine_on, dtype=np.float32)
        corners = cv2.cornerSubPix(fine, corners, (half, half), (-1, -1), criteria)
        return corners.reshape(-1, 2).astype(float)
    found, corners = cv2.findChessboardCornersSB(gray, size, flags=cv2.CALIB_CB_NORMALIZE_IMAGE)
    if found:
        return corners.reshape(-1, 2).astype(float)
    return None


#: Low-resolution images (narrower than this [px]) are searched enlarged, see :func:`find_chessboard_small`.
SMALL_IMAGE_PX = 400


def find_chessboard_small(image: np.ndarray, board: Chessboard, factor: int = 4) -> np.ndarray | None:
    """Corners in a low-resolution float image (a ToF amplitude image): ``findChessboardCornersSB`` enlarged.

    The image is enlarged ``factor`` times (bicubic), stretched to 8 bits and searched by
    ``cv2.findChessboardCornersSB`` with ``CALIB_CB_ACCURACY``; the corners are mapped back
    (pixel centres at integers: ``u = (u' + 0.5) / factor - 0.5``). On rendered SR-3000
    amplitude images of squares 8-15 px wide this places corners to 0.034 px RMS, against
    0.075 px for ``cornerSubPix`` on the image itself (whose window then spans only a few
    pixels of each square). Falls back to :func:`find_chessboard` on the image as it is.
    """
    import cv2

    f = np.asarray(image, float)
    f = np.where(np.isfinite(f), f, np.nanmedian(f) if np.isfinite(f).any() else 0.0).astype(np.float32)
    big = cv2.resize(f, None, fx=factor, fy=factor, interpolation=cv2.INTER_CUBIC)
    ok, corners = cv2.findChessboardCornersSB(to_gray_u8(big), (board.cols, board.rows),
                                              flags=cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_ACCURACY)
    if ok:
        return (corners.reshape(-1, 2).astype(float) + 0.5) / factor - 0.5
    return find_chessboard(to_gray_u8(f), board, refine_on=f * (255.0 / max(float(f.max()), 1e-12)))


def _observations(names, corners, board: Chessboard, image_size):
    from rimproc.calib.bundle.observations import Observations

    n = board.cols * board.rows
    si = np.repeat(np.arange(len(names)), n)
    ti = np.tile(np.arange(n), len(names))
    uv = np.concatenate(corners) if corners else np.zeros((0, 2))
    return Observations(tuple(int(v) for v in image_size), board.ids, board.points_m, tuple(names), si, ti, uv)


def read_images(pattern):
    """The image files of a calibration, of one size: ``(where, [(name, image)], (W, H), skipped)``.

    ``pattern`` is a glob pattern or the files. Images of another size than
    the most common one are left out and listed in ``skipped`` as
    ``"NAME (WxH, not W0xH0)"``; ``where`` names the input in messages.
    InputError when no file matches or a file is not an image.
    """
    import cv2

    if isinstance(pattern, (str, Path)):
        files = sorted(glob.glob(str(pattern)), key=_natural_key)
        where = str(pattern)
    else:
        files = [str(p) for p in pattern]
        where = ", ".join(files[:3]) + (" ..." if len(files) > 3 else "")
    if not files:
        raise input_error(where, "no image file matches")
    images = []
    for f in files:
        img = cv2.imread(f, cv2.IMREAD_UNCHANGED)
        if img is None:
            raise input_error(f, "not a readable image")
        images.append((Path(f).name, img))
    sizes = [(im.shape[1], im.shape[0]) for _, im in images]
    common = max(set(sizes), key=lambda s: (sizes.count(s), -sizes.index(s)))
    kept, skipped = [], []
    for (name, img), size in zip(images, sizes):
        if size != common:
            skipped.append(f"{name} ({size[0]}x{size[1]}, not {common[0]}x{common[1]})")
        else:
            kept.append((name, img))
    return where, kept, common, skipped


def observations_from_images(pattern, board: Chessboard):
    """Corners of a chessboard in image files.

    Parameters
    ----------
    pattern : str or sequence of path
        A glob pattern (``'DIR/*.png'``) or the files themselves.
    board : Chessboard

    Returns
    -------
    observations : Observations
        One station an image with the board, named by its file name (not validated).
    skipped : list of str
        ``"NAME (no board)"`` and ``"NAME (WxH, not W0xH0)"`` for the images left out.

    Raises
    ------
    InputError
        No file matches, a file is not an image, or no image shows the board.
    """
    where, images, common, skipped = read_images(pattern)
    names, corners = [], []
    for name, img in images:
        c = find_chessboard(to_gray_u8(img), board)
        if c is None:
            skipped.append(f"{name} (no board)")
            continue
        names.append(name)
        corners.append(c)
    if not names:
        raise input_error(where, f"no image shows the {board.cols}x{board.rows} chessboard")
    return _observations(names, corners, board, common), skipped


def observations_from_amplitude(rec, board: Chessboard, gain: np.ndarray | None = None):
    """Corners of a chessboard in a ToF recording's amplitude images, one station a ``/meta/station`` value.

    The amplitude (``/amplitude``, else decoded from ``/raw``) of a station's
    frames is averaged; images narrower than SMALL_IMAGE_PX are searched
    enlarged (:func:`find_chessboard_small`), larger ones by
    :func:`find_chessboard` refined on the averaged amplitude itself.
    ``gain`` (H, W): the camera's amplitude gain
    (:func:`rimproc.calib.wall_gain.gain_from_wall`); the images are divided
    by it first.

    Returns
    -------
    observations : Observations
        Not validated.
    skipped : list of str
        ``"stationNNN (no board)"``.
    """
    from rimproc.calib.targets.recording import station_of_frames

    station = station_of_frames(rec)
    if station.shape[0] != rec.num_frames:
        raise input_error(rec.path, "/meta/station does not have one entry a frame")
    if rec.amplitude is None and rec.raw is None:
        raise input_error(rec.path, "has neither /amplitude nor /raw: no image to find the chessboard in")
    names, corners, skipped = [], [], []
    for s in np.unique(station):
        idx = np.flatnonzero(station == s)
        amp = np.nanmean(_amplitude(rec, idx), axis=0)
        if gain is not None:
            amp = amp / gain
        name = f"station{int(s):03d}"
        if rec.width < SMALL_IMAGE_PX:
            c = find_chessboard_small(amp, board)
        else:
            c = find_chessboard(to_gray_u8(amp), board,
                                refine_on=np.where(np.isfinite(amp), amp, np.nanmedian(amp)))
        if c is None:
            skipped.append(f"{name} (no board)")
            continue
        names.append(name)
        corners.append(c)
    if not names:
        raise input_error(rec.path, f"no station shows the {board.cols}x{board.rows} chessboard "
                                    "in the amplitude image")
    return _observations(names, corners, board, (rec.width, rec.height)), skipped


def _amplitude(rec, idx: np.ndarray) -> np.ndarray:
    """Amplitude (F, H, W) of the frames ``idx``."""
    sl = slice(int(idx[0]), int(idx[-1]) + 1) if np.all(np.diff(idx) == 1) else idx
    if rec.amplitude is not None:
        amp = np.asarray(rec.read("amplitude", sl), dtype=float)
    else:
        from rimproc.decode import DecodeParams, decode
        dec = decode(rec.read("raw", sl), DecodeParams(modulation_hz=rec.sensor.modulation_hz))
        amp = np.asarray(dec.amplitude, dtype=float)
    return amp.reshape(-1, rec.height, rec.width)


def _natural_key(path: str):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", Path(path).name)]
