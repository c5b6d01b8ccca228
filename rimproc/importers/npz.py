"""NumPy files (``.npz`` archives or a single ``.npy`` array) -> recordings.

An archive holds either ``taps`` ``[T, 4, H, W]`` (integer DN, the four tap
samples; written as ``/raw`` for ``rimproc decode``) or ``distance``
``[T, H, W]`` (radial distance [m], or z-depth with ``z_depth``), with
optional ``amplitude`` ``[T, H, W]`` and ``time_s`` ``[T]``, and optional
metadata: scalars ``modulation_hz``, ``integration_time_s``,
``frame_rate_hz``, ``sensor``, ``fx, fy, cx, cy, skew``, ``k1..k6, p1, p2``
or a 3x3 ``camera_matrix`` and a ``dist_coeffs`` vector in OpenCV order. A
``.npy`` file is one array: 4-D means taps, 3-D distance. Values given on the
command line override the file's.
"""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rimproc.errors import input_error
from rimproc.importers.common import DepthFrame, ImportMeta, rate_from_times, write_depth_recording
from rimproc.model import Distortion, Intrinsics, SensorInfo

__all__ = ["NpzOptions", "import_npz"]

_DIST_NAMES = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")


@dataclass(frozen=True)
class NpzOptions:
    """Overrides for what the file says (None: take the file's value or the default).

    Attributes
    ----------
    modulation_hz, frame_rate_hz : float or None
    scale_m : float or None
        Metres per count of an integer ``distance`` array (required for one; floats are metres).
    z_depth : bool
        ``distance`` holds z-depth.
    sensor : str or None
    intrinsics : Intrinsics or None
    distortion : Distortion or None
    """

    modulation_hz: float | None = None
    frame_rate_hz: float | None = None
    scale_m: float | None = None
    z_depth: bool = False
    sensor: str | None = None
    intrinsics: Intrinsics | None = None
    distortion: Distortion | None = None


def _scalar(arrays: dict, key: str, path) -> float | None:
    if key not in arrays:
        return None
    a = np.asarray(arrays[key])
    if a.size != 1 or a.dtype.kind not in "uif":
        raise input_error(path, f"{key} must be a single number, got shape {a.shape} {a.dtype}")
    return float(a.ravel()[0])


def _load(path: Path) -> dict:
    try:
        if path.suffix == ".npy":
            arr = np.load(path, allow_pickle=False)
            return {"taps" if arr.ndim == 4 else "distance": arr}
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise input_error(path, f"not a readable NumPy file, truncated or corrupt ({type(exc).__name__})") from None


def _camera(arrays: dict, opt: NpzOptions, path) -> tuple[Intrinsics | None, Distortion]:
    intr = opt.intrinsics
    if intr is None and "camera_matrix" in arrays:
        k = np.asarray(arrays["camera_matrix"], dtype=float)
        if k.shape != (3, 3):
            raise input_error(path, f"camera_matrix has shape {k.shape}, expected (3, 3)")
        intr = Intrinsics(k[0, 0], k[1, 1], k[0, 2], k[1, 2], k[0, 1])
    if intr is None and all(k in arrays for k in ("fx", "fy", "cx", "cy")):
        intr = Intrinsics(*(_scalar(arrays, k, path) for k in ("fx", "fy", "cx", "cy")),
                          _scalar(arrays, "skew", path) or 0.0)
    dist = opt.distortion
    if dist is None and "dist_coeffs" in arrays:
        c = np.asarray(arrays["dist_coeffs"], dtype=float).ravel()
        if c.size not in (4, 5, 8):
            raise input_error(path, f"dist_coeffs has {c.size} values, expected 4, 5 or 8 (OpenCV order)")
        dist = Distortion(**dict(zip(_DIST_NAMES, map(float, c))))
    if dist is None:
        dist = Distortion(**{k: _scalar(arrays, k, path) for k in _DIST_NAMES if k in arrays})
    return intr, dist


def _times(arrays: dict, n: int, rate: float | None, path) -> tuple[np.ndarray, float | None]:
    if "time_s" in arrays:
        t = np.asarray(arrays["time_s"], dtype=float)
        if t.shape != (n,):
            raise input_error(path, f"time_s has shape {t.shape}, expected ({n},)")
        if not np.all(np.isfinite(t)):
            raise input_error(path, "time_s has non-finite values")
        if n > 1 and np.any(np.diff(t) <= 0):
            i = int(np.argmax(np.diff(t) <= 0)) + 1
            raise input_error(path, f"time_s is not strictly increasing at frame {i} "
                                    f"({t[i]} after {t[i - 1]}): non-monotonic timestamps")
        return t, rate
    if rate is None:
        raise input_error(path, "no time_s array and no frame rate (frame_rate_hz in the file or --frame-rate)")
    if not rate > 0:
        raise input_error(path, "the frame rate must be positive")
    return np.arange(n) / rate, rate


def import_npz(npz, out, options: NpzOptions = NpzOptions(), quiet: bool = True) -> dict:
    """Import taps or distance arrays from a NumPy file.

    Parameters
    ----------
    npz : path-like
        ``.npz`` archive or ``.npy`` array.
    out : path-like
        Recording to write.
    options : NpzOptions
    quiet : bool
        Unused (the arrays are in memory); kept for the importers' common signature.

    Returns
    -------
    dict
        ``{"frames", "width", "height", "kind"}`` (kind ``taps`` or ``distance``).

    Raises
    ------
    InputError
        Neither or both of taps / distance, wrong shapes or types, taps out of
        the 16-bit range or without a modulation frequency, non-monotonic times.
    """
    path = Path(npz)
    if not path.is_file():
        raise input_error(path, "no such file")
    arrays = _load(path)
    has_taps, has_dist = "taps" in arrays, "distance" in arrays
    if has_taps == has_dist:
        raise input_error(path, "needs exactly one of the arrays 'taps' [T,4,H,W] and 'distance' [T,H,W] "
                                f"(has: {', '.join(sorted(arrays)) or 'none'})")
    rate = options.frame_rate_hz if options.frame_rate_hz is not None else _scalar(arrays, "frame_rate_hz", path)
    mod = options.modulation_hz if options.modulation_hz is not None else _scalar(arrays, "modulation_hz", path)
    integ = _scalar(arrays, "integration_time_s", path)
    sensor = options.sensor or (str(arrays["sensor"]) if "sensor" in arrays else "unknown")
    intr, dist = _camera(arrays, options, path)
    amp = arrays.get("amplitude")

    if has_taps:
        taps = np.asarray(arrays["taps"])
        if taps.ndim != 4 or taps.shape[1] != 4:
            raise input_error(path, f"taps has shape {taps.shape}, expected [T, 4, H, W]")
        if taps.dtype.kind not in "ui":
            raise input_error(path, f"taps are {taps.dtype}, expected integers (DN)")
        if taps.size and (taps.min() < 0 or taps.max() > 65535):
            raise input_error(path, "taps exceed the 16-bit range 0..65535")
        if mod is None or not mod > 0:
            raise input_error(path, "taps need the modulation frequency (modulation_hz in the file or --modulation-hz)")
        n, _, h, w = taps.shape
        if n == 0:
            raise input_error(path, "no frames to import")
        t, rate = _times(arrays, n, rate, path)
        if rate is None:
            rate = rate_from_times(t)
        from rimproc.io import RecordingWriter

        info = SensorInfo(sensor, w, h, float(mod), float(integ if integ is not None else math.nan), float(rate),
                          intr, dist)
        with RecordingWriter(out, info, attrs={"source": "import:npz", "source_file": str(path)}) as wr:
            wr.append(time_s=t, frames={"raw": taps.astype(np.uint16)})
        return {"frames": int(n), "width": int(w), "height": int(h), "kind": "taps"}

    distance = np.asarray(arrays["distance"])
    if distance.ndim != 3:
        raise input_error(path, f"distance has shape {distance.shape}, expected [T, H, W]")
    if distance.dtype.kind not in "uif":
        raise input_error(path, f"distance is {distance.dtype}, expected numbers [m]")
    scale = options.scale_m
    if scale is None and distance.dtype.kind in "ui":
        raise input_error(path, f"distance is {distance.dtype}: give --scale (metres per count, e.g. 0.001 for mm)")
    if amp is not None and np.shape(amp) != distance.shape:
        raise input_error(path, f"amplitude has shape {np.shape(amp)}, distance has {distance.shape}")
    n = distance.shape[0]
    if n == 0:
        raise input_error(path, "no frames to import")
    t, rate = _times(arrays, n, rate, path)
    scale = 1.0 if scale is None else scale
    frames = (DepthFrame(float(t[i]), distance[i] * scale, None if amp is None else amp[i], label=f"frame {i}")
              for i in range(n))
    meta = ImportMeta(kind="npz", sensor=sensor, intrinsics=intr, distortion=dist, z_depth=options.z_depth,
                      modulation_hz=mod, integration_time_s=integ, frame_rate_hz=rate)
    summary = write_depth_recording(out, path, frames, meta)
    summary["kind"] = "distance"
    return summary
