"""Shared machinery of the importers: a streaming depth-only recording writer with input checks.

Every importer turns its source into a sequence of :class:`DepthFrame` and
hands it to :func:`write_depth_recording`, which checks sizes and times,
converts z-depth to radial distance, marks missing pixels NaN and writes a
depth-only recording (``/distance``, optional ``/amplitude``, no ``/raw``)
atomically through :class:`rimproc.io.RecordingWriter`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Iterable, Iterator

import numpy as np

from rimproc.errors import InputError, input_error
from rimproc.model import Distortion, Intrinsics, SensorInfo

__all__ = ["DepthFrame", "ImportMeta", "write_depth_recording", "radial_per_depth",
           "parse_scale", "parse_floats", "pair_by_key", "rate_from_times"]

#: Frames buffered before each append to the recording (one HDF5 write per batch).
_BATCH_FRAMES = 16


@dataclass(frozen=True)
class DepthFrame:
    """One imported frame.

    Attributes
    ----------
    time_s : float
        Frame time [s] (device or header time stamp).
    range_m : (H, W) float
        Z-depth or radial distance [m] (which one: :attr:`ImportMeta.z_depth`);
        NaN, zero and non-finite values mean "no return".
    amplitude : (H, W) float or None
        Amplitude / active-IR image [DN], same size.
    label : str
        Where the frame came from (message index, file name), for error messages.
    """

    time_s: float
    range_m: np.ndarray
    amplitude: np.ndarray | None = None
    label: str = ""


@dataclass(frozen=True)
class ImportMeta:
    """What an importer knows about the recording besides the frames.

    Attributes
    ----------
    kind : str
        Importer name (``rosbag``, ``k4a``, ``images``, ``npz``); ``source`` becomes ``import:<kind>``.
    sensor : str
        Sensor name for the root attribute.
    intrinsics, distortion : Intrinsics or None, Distortion
        Nominal camera model for ``/camera`` (needed to convert z-depth).
    z_depth : bool
        Whether the frames hold z-depth (converted to radial distance) rather than radial distance.
    modulation_hz, integration_time_s : float or None
        None (or NaN) when the source does not say; stored as NaN.
    frame_rate_hz : float or None
        None: estimated from the median frame interval.
    attrs : dict
        Extra root attributes (device serial number, topic names, ...).
    camera_source : str
        Where ``/camera`` comes from (its ``source`` attribute): ``nominal``,
        ``device factory calibration``, ``camera_info``, ``user``.
    """

    kind: str
    sensor: str = "unknown"
    intrinsics: Intrinsics | None = None
    distortion: Distortion = Distortion()
    z_depth: bool = False
    modulation_hz: float | None = None
    integration_time_s: float | None = None
    frame_rate_hz: float | None = None
    attrs: tuple = ()
    camera_source: str = "nominal"


def radial_per_depth(width: int, height: int, intr: Intrinsics, dist: Distortion) -> np.ndarray:
    """Factor turning z-depth into radial distance at every pixel, ``(H, W)``.

    Notes
    -----
    A pixel's unit ray ``d`` (distortion removed) meets the point at z-depth
    ``z`` after the radial distance ``D = z / d_z``; the factor is ``1 / d_z``,
    computed once through :func:`rimproc.camera.zdepth_to_radial` and applied to
    every frame.
    """
    from rimproc.camera import zdepth_to_radial

    return zdepth_to_radial(np.ones((height, width)), intr, dist)


def parse_scale(text: str) -> float:
    """Parse a scale given as a number, a fraction or ``tum`` (``0.001``, ``1/5000``) [m per count]."""
    if text.strip().lower() == "tum":
        return 1.0 / 5000.0          # TUM RGB-D depth PNGs: 5000 counts per metre
    try:
        value = float(Fraction(text.strip()))
    except (ValueError, ZeroDivisionError):
        raise InputError(f"--scale: {text!r} is not a number or fraction (e.g. 0.001 or 1/5000)") from None
    if not value > 0:
        raise InputError(f"--scale: {text!r} must be positive")
    return value


def parse_floats(text: str, option: str, counts: tuple[int, ...]) -> list[float]:
    """Parse a comma-separated list of numbers whose length is one of ``counts``."""
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"{option}: {text!r} is not a comma-separated list of numbers") from None
    if len(values) not in counts:
        raise InputError(f"{option}: {len(values)} numbers given, expected {' or '.join(map(str, counts))}")
    return values


def pair_by_key(items: Iterable[tuple[bool, int, object]], max_pending: int = 64) -> Iterator[tuple[object, object]]:
    """Pair a primary stream (depth) with a secondary one (amplitude / IR) by time stamp, streaming.

    Parameters
    ----------
    items : iterable of (is_primary, key, payload)
        Both streams interleaved in file order; keys (integer time stamps)
        increase within each stream.
    max_pending : int
        Primary items held back waiting for their partner before they are
        released without one (bounds memory on long recordings).

    Yields
    ------
    (primary_payload, secondary_payload or None)
        In primary order; None when the secondary stream has no item of that key.
    """
    from collections import deque

    primaries: deque = deque()
    secondaries: dict[int, object] = {}
    newest: int | None = None
    for is_primary, key, payload in items:
        if is_primary:
            primaries.append((key, payload))
        else:
            secondaries[key] = payload
            newest = key if newest is None else max(newest, key)
        while primaries:
            k, p = primaries[0]
            if k in secondaries:
                partner = secondaries.pop(k)
            elif (newest is not None and newest > k) or len(primaries) > max_pending:
                partner = None          # the secondary stream has passed this stamp: it has none
            else:
                break
            primaries.popleft()
            for old in [s for s in secondaries if s < k]:
                del secondaries[old]
            yield p, partner
        while len(secondaries) > 2 * max_pending:
            del secondaries[min(secondaries)]
    for k, p in primaries:
        yield p, secondaries.pop(k, None)


def _check_frame(source_path, frame: DepthFrame, index: int, shape: tuple[int, int], with_amp: bool,
                 previous_s: float | None) -> None:
    """InputError unless ``frame`` is an image of ``shape`` (H, W) like the earlier frames (amplitude
    on all or none) with a finite time stamp after ``previous_s`` (the previous frame's, None for the first)."""
    h, w = shape
    where = frame.label or f"frame {index}"
    if np.ndim(frame.range_m) != 2:
        raise input_error(source_path, f"{where}: image has shape {np.shape(frame.range_m)}, expected (H, W)")
    if np.shape(frame.range_m) != (h, w):
        hh, ww = np.shape(frame.range_m)
        raise input_error(source_path, f"{where}: image is {ww}x{hh}, earlier frames are {w}x{h} "
                                       "(images of mixed sizes)")
    if (frame.amplitude is not None) != with_amp:
        raise input_error(source_path, f"{where}: amplitude present on some frames only")
    if with_amp and np.shape(frame.amplitude) != (h, w):
        raise input_error(source_path, f"{where}: amplitude image has shape {np.shape(frame.amplitude)}, "
                                       f"expected {(h, w)}")
    t = float(frame.time_s)
    if not math.isfinite(t):
        raise input_error(source_path, f"{where}: time stamp {t} is not finite")
    if previous_s is not None and t <= previous_s:
        raise input_error(source_path, f"{where}: time stamp {t:.9f} s is not after the previous one "
                                       f"({previous_s:.9f} s): non-monotonic timestamps")


def write_depth_recording(out_path, source_path, frames: Iterable[DepthFrame], meta: ImportMeta) -> dict:
    """Write imported frames as a depth-only recording, checking them on the way.

    Parameters
    ----------
    out_path : path-like
        Recording to write (atomically: nothing appears unless every frame is good).
    source_path : path-like
        The input, named in error messages.
    frames : iterable of DepthFrame
        In recording order.
    meta : ImportMeta

    Returns
    -------
    dict
        ``{"frames": n, "width": W, "height": H, "valid_fraction": f}``.

    Raises
    ------
    InputError
        No frames; frames of different sizes; amplitude of another size;
        times not strictly increasing or not finite; z-depth without intrinsics.

    Notes
    -----
    Z-depth ``z`` becomes radial distance ``D = z / d_z`` (``d_z`` the z component
    of the pixel's unit ray, distortion included); pixels with no return (0,
    NaN, +-inf) become NaN and are flagged ``invalid`` in ``/flags``.
    """
    from rimproc.io import RecordingWriter

    it: Iterator[DepthFrame] = iter(frames)
    first = next(it, None)
    if first is None:
        raise input_error(source_path, "no frames to import")
    h, w = np.shape(first.range_m)
    if meta.z_depth and meta.intrinsics is None:
        raise input_error(source_path, "z-depth needs the camera intrinsics to become radial distance")
    factor = radial_per_depth(w, h, meta.intrinsics, meta.distortion) if meta.z_depth else None

    writer = None
    times: list[float] = []          # of the first batch (frame rate estimate), then the last one only
    batch_t: list[float] = []
    batch_d: list[np.ndarray] = []
    batch_a: list[np.ndarray] = []
    with_amp = first.amplitude is not None
    n_valid = 0
    n = 0

    def flush() -> None:
        nonlocal writer
        if not batch_t:
            return
        if writer is None:
            rate = meta.frame_rate_hz
            if rate is None:
                rate = rate_from_times(times)
            sensor = SensorInfo(meta.sensor, int(w), int(h), _float_or_nan(meta.modulation_hz),
                                _float_or_nan(meta.integration_time_s), float(rate), meta.intrinsics, meta.distortion)
            attrs = {"source": f"import:{meta.kind}", "source_file": str(source_path),
                     "distance_kind": "radial (converted from z-depth)" if meta.z_depth else "radial"}
            attrs.update(dict(meta.attrs))
            writer = RecordingWriter(out_path, sensor, attrs=attrs)
            if meta.intrinsics is not None:
                writer.set_attrs("camera", {"source": meta.camera_source})
        from rimproc.flags import FLAG_BITS, INVALID

        first_block = writer.num_frames == 0
        data = {"distance": np.stack(batch_d)}
        if with_amp:
            data["amplitude"] = np.stack(batch_a)
        # what a depth source tells: a pixel without a return (0, NaN) is invalid
        data["flags"] = np.where(np.isnan(data["distance"]), np.uint8(INVALID), np.uint8(0))
        writer.append(time_s=batch_t, frames=data)
        if first_block:
            writer.set_dataset_attrs("flags", FLAG_BITS)
        batch_t.clear()
        batch_d.clear()
        batch_a.clear()

    try:
        frame = first
        while frame is not None:
            _check_frame(source_path, frame, n, (h, w), with_amp, times[-1] if times else None)
            d = np.asarray(frame.range_m, dtype=np.float64)
            d = np.where(np.isfinite(d) & (d > 0), d, np.nan)
            if factor is not None:
                d = d * factor
            d = d.astype(np.float32)
            n_valid += int(np.count_nonzero(np.isfinite(d)))
            if writer is not None:
                times.clear()
            times.append(float(frame.time_s))
            batch_t.append(float(frame.time_s))
            batch_d.append(d)
            if with_amp:
                batch_a.append(np.asarray(frame.amplitude, dtype=np.float32))
            n += 1
            # the frame rate is estimated from the first batch's intervals
            if len(batch_t) >= _BATCH_FRAMES:
                flush()
            frame = next(it, None)
        flush()
    except BaseException:
        if writer is not None:
            writer.discard()
        raise
    writer.commit()
    return {"frames": n, "width": int(w), "height": int(h), "valid_fraction": n_valid / float(n * h * w)}


def _float_or_nan(value: float | None) -> float:
    return math.nan if value is None else float(value)


def rate_from_times(times) -> float:
    """Frame rate [Hz] from the median interval of the given times [s] (NaN for a single frame)."""
    if len(times) < 2:
        return math.nan
    return float(1.0 / np.median(np.diff(times)))

