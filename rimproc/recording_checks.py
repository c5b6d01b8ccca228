"""Validation of a recording file, done once when :func:`rimproc.io.open_recording` opens it.

Every check names the file and the problem in one line (an
:class:`~rimproc.errors.InputError`): the format and its version, the types
and values of the root attributes (positive whole-number image size,
frequencies and rates positive and finite or NaN for "unknown", a known
modulation frequency when there are taps), the kinds of the objects (datasets
where datasets belong, groups where groups belong), the dtypes (``/raw``
unsigned integers of at most 16 bits -- the ADC range --, distances and
images floating point, times numbers), the shapes, at least one frame,
finite and strictly increasing times, the nominal ``/camera`` (finite numbers,
fx, fy > 0) and the shapes of the acquisition metadata processing reads.
"""

from __future__ import annotations

import math
from pathlib import Path

import h5py
import numpy as np

from rimproc.errors import input_error

__all__ = ["FORMAT", "FORMAT_VERSION", "READABLE_VERSIONS", "FRAME_DATASETS", "REQUIRED_ATTRS",
           "validate_recording"]

FORMAT = "rim-recording"
#: The version written. 2 added ``/flags`` (per-pixel quality bits) and ``/truth/motion_mixed``.
FORMAT_VERSION = 2
#: Versions this reader reads (a version-1 file is a version-2 file without the additions).
READABLE_VERSIONS = (1, 2)

#: Frame datasets at the top level and their per-frame shapes (H, W filled in).
FRAME_DATASETS = {"raw": (4, "H", "W"), "distance": ("H", "W"), "amplitude": ("H", "W"), "intensity": ("H", "W"),
                  "flags": ("H", "W")}
REQUIRED_ATTRS = ("sensor", "width", "height", "modulation_hz", "integration_time_s", "frame_rate_hz")
#: Acquisition metadata that processing reads, with its per-frame shape.
_META_SHAPES = {"reference_distance_m": (), "time_since_power_on_s": (), "station": (), "camera_pose": (4, 4)}
#: Image sizes beyond this are not a range camera's (and would make shape products overflow).
_MAX_SIDE_PX = 1 << 15


def _scalar(path: Path, attrs, name: str):
    """An attribute as a plain scalar (bytes decoded); InputError for arrays."""
    v = attrs[name]
    if isinstance(v, np.ndarray):
        if v.size != 1:
            raise input_error(path, f"attribute {name!r} must be a single value, got an array of shape {v.shape}")
        v = v.reshape(()).item() if v.dtype.kind not in "SUO" else v.reshape(-1)[0]
    if isinstance(v, bytes):
        try:
            return v.decode()
        except UnicodeDecodeError:
            raise input_error(path, f"attribute {name!r} is not valid text") from None
    if isinstance(v, np.generic):
        return v.item()
    return v


def _whole(path: Path, attrs, name: str) -> int:
    v = _scalar(path, attrs, name)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not float(v).is_integer():
        raise input_error(path, f"attribute {name!r} must be a whole number, got {v!r}")
    if not 1 <= v <= _MAX_SIDE_PX:
        raise input_error(path, f"attribute {name!r} must be between 1 and {_MAX_SIDE_PX}, got {v!r}")
    return int(v)


def _rate(path: Path, attrs, name: str, required: bool = False) -> float:
    """A positive finite number, or NaN (unknown) unless ``required``."""
    v = _scalar(path, attrs, name)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise input_error(path, f"attribute {name!r} must be a number, got {v!r}")
    v = float(v)
    if math.isnan(v) and not required:
        return v
    if not (math.isfinite(v) and v > 0):
        need = "" if not required else " (the taps of /raw cannot be decoded without it)"
        raise input_error(path, f"attribute {name!r} must be a positive finite number, got {v!r}{need}")
    return v


def _dataset(path: Path, h5: h5py.File, name: str) -> h5py.Dataset | None:
    if name not in h5:
        return None
    if isinstance(h5.get(name, getlink=True), h5py.ExternalLink):
        raise input_error(path, f"/{name} is a link to another file (refused: a recording holds its own data)")
    obj = h5[name]
    if not isinstance(obj, h5py.Dataset):
        raise input_error(path, f"/{name} must be a dataset, found a {type(obj).__name__.lower()}")
    return obj


def _group(path: Path, h5: h5py.File, name: str) -> h5py.Group | None:
    if name not in h5:
        return None
    obj = h5[name]
    if not isinstance(obj, h5py.Group):
        raise input_error(path, f"/{name} must be a group, found a dataset")
    return obj


def _check_dtype(path: Path, name: str, ds: h5py.Dataset) -> None:
    kind, size = ds.dtype.kind, ds.dtype.itemsize
    if name == "raw":
        if kind != "u" or size > 2:
            raise input_error(path, f"/raw must hold unsigned integers of at most 16 bits (the ADC range), "
                                    f"got {ds.dtype}")
    elif name == "flags":
        if ds.dtype != np.uint8:
            raise input_error(path, f"/flags must hold uint8 bit sets, got {ds.dtype}")
    elif name == "time_s":
        if kind not in "fiu":
            raise input_error(path, f"/time_s must hold numbers, got {ds.dtype}")
    elif kind != "f":
        raise input_error(path, f"/{name} must hold floating-point numbers, got {ds.dtype}")


def _check_root(path: Path, h5: h5py.File) -> tuple[int, int]:
    attrs = h5.attrs
    if "format" not in attrs:
        raise input_error(path, "has no 'format' attribute: not a rim recording")
    fmt = _scalar(path, attrs, "format")
    if fmt != FORMAT:
        raise input_error(path, f"format is {fmt!r}, expected {FORMAT!r}")
    ver = _scalar(path, attrs, "format_version") if "format_version" in attrs else None
    if isinstance(ver, bool) or ver not in READABLE_VERSIONS:
        raise input_error(path, f"format_version is {ver!r}, this reader reads "
                                f"{', '.join(map(str, READABLE_VERSIONS))}")
    if ver == 1 and "flags" in h5:
        raise input_error(path, "has /flags but format_version 1 (flags came with version 2)")
    for a in REQUIRED_ATTRS:
        if a not in attrs:
            raise input_error(path, f"missing root attribute {a!r}")
    sensor = _scalar(path, attrs, "sensor")
    if not isinstance(sensor, str):
        raise input_error(path, f"attribute 'sensor' must be text, got {sensor!r}")
    w, h = _whole(path, attrs, "width"), _whole(path, attrs, "height")
    _rate(path, attrs, "modulation_hz", required="raw" in h5)
    _rate(path, attrs, "integration_time_s")
    _rate(path, attrs, "frame_rate_hz")
    return w, h


def _check_camera(path: Path, h5: h5py.File) -> None:
    cam = _group(path, h5, "camera")
    if cam is None:
        return
    numbers = {}
    for k in cam.attrs:
        if k == "source":
            continue
        v = _scalar(path, cam.attrs, k)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise input_error(path, f"/camera attribute {k!r} must be a finite number, got {v!r}")
        numbers[k] = float(v)
    if all(k in numbers for k in ("fx", "fy", "cx", "cy")) and not (numbers["fx"] > 0 and numbers["fy"] > 0):
        raise input_error(path, f"/camera focal lengths must be positive, got fx={numbers['fx']}, fy={numbers['fy']}")


def _check_meta(path: Path, h5: h5py.File, n: int) -> None:
    meta = _group(path, h5, "meta")
    if meta is None:
        return
    for name, tail in _META_SHAPES.items():
        ds = _dataset(path, h5, f"meta/{name}")
        if ds is None:
            continue
        if ds.dtype.kind not in "fiu":
            raise input_error(path, f"/meta/{name} must hold numbers, got {ds.dtype}")
        if ds.shape != (n,) + tail:
            raise input_error(path, f"/meta/{name} has shape {ds.shape}, expected {(n,) + tail} (one entry a frame)")


def validate_recording(path: Path, h5: h5py.File) -> tuple[int, int, int]:
    """Refuse (InputError naming ``path``) an open HDF5 file that is not a valid recording; ``(T, W, H)``.

    (The shape of the simulator's ``/truth/range_m`` is checked by :mod:`rimproc.io`, the one
    module besides the scorers that may name the truth group.)
    """
    w, h = _check_root(path, h5)
    time_ds = _dataset(path, h5, "time_s")
    if time_ds is None:
        raise input_error(path, "missing dataset /time_s")
    _check_dtype(path, "time_s", time_ds)
    if time_ds.ndim != 1:
        raise input_error(path, f"/time_s must be one-dimensional, got shape {time_ds.shape}")
    n = time_ds.shape[0]
    if n == 0:
        raise input_error(path, "has no frames (/time_s is empty)")
    present = {name: ds for name in FRAME_DATASETS if (ds := _dataset(path, h5, name)) is not None}
    if "raw" not in present and "distance" not in present:
        raise input_error(path, "has neither /raw nor /distance")
    for name, ds in present.items():
        _check_dtype(path, name, ds)
        want = (n,) + tuple(h if s == "H" else w if s == "W" else s for s in FRAME_DATASETS[name])
        if ds.shape != want:
            raise input_error(path, f"/{name} has shape {ds.shape}, expected {want} "
                                    f"(time_s has {n} frames, size {w}x{h})")
    t = np.asarray(time_ds[:], dtype=float)
    if not np.all(np.isfinite(t)):
        raise input_error(path, "time_s has non-finite values")
    if n > 1 and np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise input_error(path, f"time_s is not strictly increasing (frame {i + 1}: {t[i + 1]} after {t[i]})")
    _check_camera(path, h5)
    _check_meta(path, h5, n)
    # touch the last chunk of each frame dataset: a truncated file fails here, not mid-run
    for ds in present.values():
        ds[n - 1]
    return n, w, h
