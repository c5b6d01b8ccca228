"""Image sequences (16-bit PNG / TIFF, float TIFF) of distance or z-depth -> depth-only recordings.

Files are taken in natural sort order (``frame2`` before ``frame10``). Integer
images are scaled by ``scale`` metres per count (1 mm by default; TUM RGB-D
depth is 1/5000 m, i.e. ``scale=0.0002``); float images hold metres. Zero
means no return. Times come from a timestamps file (one time per line in
frame order, or TUM's ``time file`` lines matched by file name) or from a
nominal frame rate.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rimproc.errors import input_error
from rimproc.importers.common import DepthFrame, ImportMeta, write_depth_recording
from rimproc.model import Distortion, Intrinsics
from rimproc.progress import progress_bar

__all__ = ["ImagesOptions", "import_images", "read_timestamps", "natural_key"]


@dataclass(frozen=True)
class ImagesOptions:
    """How to read an image folder.

    Attributes
    ----------
    distance_glob, amplitude_glob : str, str or None
        File patterns inside the folder.
    scale_m : float or None
        Metres per count of integer images (None: 0.001).
    timestamps : path or None
        Timestamps file.
    frame_rate_hz : float
        Used for times when there is no timestamps file.
    z_depth : bool
        The images hold z-depth (converted to radial distance with ``intrinsics``).
    intrinsics, distortion : Intrinsics or None, Distortion
    sensor : str
    modulation_hz : float or None
        Stored when known (NaN otherwise).
    """

    distance_glob: str = "*.png"
    amplitude_glob: str | None = None
    scale_m: float | None = None
    timestamps: str | None = None
    frame_rate_hz: float = 30.0
    z_depth: bool = False
    intrinsics: Intrinsics | None = None
    distortion: Distortion = Distortion()
    sensor: str = "unknown"
    modulation_hz: float | None = None


def natural_key(path: Path):
    """Sort key splitting digits out of the name so ``2`` sorts before ``10``."""
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", path.name)]


def read_timestamps(path, files: list[Path]) -> list[float]:
    """Times [s] of ``files`` from a timestamps file.

    Two formats: one number a line (frame order), or ``time name`` lines
    (TUM's ``depth.txt``: the name may carry a folder, matched by file name).
    Lines starting with ``#`` and blank lines are skipped.
    """
    path = Path(path)
    try:
        lines = [ln.split() for ln in path.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    except (OSError, UnicodeDecodeError) as exc:
        raise input_error(path, f"cannot read timestamps ({exc.__class__.__name__})") from None
    try:
        if all(len(ln) == 1 for ln in lines):
            times = [float(ln[0]) for ln in lines]
            if len(times) != len(files):
                raise input_error(path, f"{len(times)} timestamps for {len(files)} images")
            return times
        by_name = {Path(ln[1]).name: float(ln[0]) for ln in lines if len(ln) >= 2}
    except ValueError:
        raise input_error(path, "timestamps must be numbers (one a line, or 'time name' lines)") from None
    missing = [f.name for f in files if f.name not in by_name]
    if missing:
        raise input_error(path, f"no timestamp for {missing[0]} ({len(missing)} images without one)")
    return [by_name[f.name] for f in files]


def _read_image(path: Path, depth: bool = True) -> np.ndarray:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise input_error(path, "cannot read image (not a PNG/TIFF or truncated)")
    if img.ndim != 2:
        raise input_error(path, f"image has {img.shape[2]} channels, expected one (grey)")
    if img.dtype.kind not in "uif":
        raise input_error(path, f"unsupported pixel type {img.dtype}")
    if depth and img.dtype.itemsize == 1:
        raise input_error(path, "8-bit image: distance images need 16-bit integers or floats")
    return img


def _image_kind(path: Path) -> tuple:
    """(width, height, pixel mode) from the image header, without decoding the pixels."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            return im.size[0], im.size[1], im.mode
    except (OSError, UnidentifiedImageError):
        raise input_error(path, "cannot read image (not a PNG/TIFF or truncated)") from None


def _check_same_kind(files: list[Path], pattern: str) -> None:
    """InputError when the files a pattern matches differ in size or pixel type (e.g. an IR image among depth)."""
    first = _image_kind(files[0])
    for f in files[1:]:
        kind = _image_kind(f)
        if kind != first:
            raise input_error(f, f"mixed sizes or pixel types: {kind[0]}x{kind[1]} {kind[2]}, but {files[0].name} "
                                 f"(the first file {pattern!r} matches) is {first[0]}x{first[1]} {first[2]}: "
                                 f"narrow the pattern (--distance-glob) to the distance images")


def import_images(folder, out, options: ImagesOptions, quiet: bool = True) -> dict:
    """Import an image folder as a depth-only recording.

    Parameters
    ----------
    folder : path-like
    out : path-like
    options : ImagesOptions
    quiet : bool

    Returns
    -------
    dict
        Summary from :func:`~rimproc.importers.common.write_depth_recording`.

    Raises
    ------
    InputError
        No matching images, unreadable or colour images, images of mixed
        sizes, a distance / amplitude count mismatch, non-monotonic timestamps.

    Notes
    -----
    ``value_m = count * scale`` for integer images; z-depth becomes radial
    distance ``D = z / d_z`` with the given intrinsics.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise input_error(folder, "not a folder of images")
    files = sorted(folder.glob(options.distance_glob), key=natural_key)
    files = [f for f in files if f.is_file()]
    if not files:
        raise input_error(folder, f"no images match {options.distance_glob!r}")
    _check_same_kind(files, options.distance_glob)
    amp_files: list[Path] = []
    if options.amplitude_glob:
        amp_files = sorted((f for f in folder.glob(options.amplitude_glob) if f.is_file()), key=natural_key)
        if set(amp_files) & set(files):
            raise input_error(folder, "the amplitude and distance patterns match the same files")
        if len(amp_files) != len(files):
            raise input_error(folder, f"{len(files)} distance images but {len(amp_files)} amplitude images")
    if options.timestamps:
        times = read_timestamps(options.timestamps, files)
    else:
        if not options.frame_rate_hz > 0:
            raise input_error(folder, "the frame rate must be positive")
        times = [i / options.frame_rate_hz for i in range(len(files))]
    if options.z_depth and options.intrinsics is None:
        raise input_error(folder, "--z-depth needs the intrinsics (--intrinsics or --calibration)")

    def frames():
        for i, f in enumerate(progress_bar(files, total=len(files), desc="import", quiet=quiet, leave=False)):
            img = _read_image(f)
            scale = options.scale_m if options.scale_m is not None else (1e-3 if img.dtype.kind in "ui" else 1.0)
            amp = _read_image(amp_files[i], depth=False).astype(np.float32) if amp_files else None
            if amp is not None and amp.shape != img.shape:
                raise input_error(amp_files[i], f"amplitude image is {amp.shape[1]}x{amp.shape[0]}, "
                                                f"its distance image {f.name} is {img.shape[1]}x{img.shape[0]}")
            yield DepthFrame(times[i], img.astype(np.float64) * scale, amp, label=f.name)

    meta = ImportMeta(kind="images", sensor=options.sensor, intrinsics=options.intrinsics,
                      distortion=options.distortion, z_depth=options.z_depth,
                      frame_rate_hz=None if options.timestamps else options.frame_rate_hz,
                      modulation_hz=options.modulation_hz,
                      attrs=(("images_glob", options.distance_glob),))
    return write_depth_recording(out, folder, frames(), meta)

