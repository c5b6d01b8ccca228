"""Apply a distance calibration to frames: warm-up, cyclic error, FPN, reflectivity, in that order.

For a frame at time ``t`` since power-on, pixel ``p``, measured distance ``D``
and amplitude ``A``, with ``f(U) = U + c(U)`` the cyclic distortion of the
phase distance ``U`` and ``g`` its additive look-up table (``f^-1(D) = D - g(D)``):

1. warm-up:      ``D1 = f(f^-1(D) - w(t))``, ``w(t) = b exp(-t / tau)``: the reading of the warmed-up sensor
2. cyclic error: ``D2 = D1 - g(D1)``
3. FPN:          ``D3 = D2 - F_p``
4. reflectivity: ``D4 = D3 - h(ln A)``      (only when the calibration has the term and A exists)

The warm-up drift, the FPN and the reflectivity offset of a four-tap camera
are delays of the signal, so they sit *inside* the cyclic distortion; step 1
therefore removes the drift as a phase offset, and steps 1-2 compose to
``D2 = D - g(D) - w(t)`` exactly, which is what the kernel evaluates (the
warmed-up track line that ``g`` is fitted on has ``w = 0``). Subtracting
``w`` from ``D`` before the look-up instead would misplace ``g`` by ``g' w``
(up to 5 mm for 5 cm of drift).

Readings are taken in the calibrated window: when the calibration's
cyclic-model domain reaches past the unambiguous range ``U`` (pixels whose
offsets carry them over it, e.g. the SR-2's 26 cm edge FPN), a reading below
``domain_end - U`` is a wrapped one and ``U`` is added before step 1.

``g`` is sampled once on a 1 mm grid and interpolated linearly (the
interpolation error of a curve with the cyclic error's curvature is below
1e-7 m). :func:`correct_distance` is the fused, batched kernel (numba,
parallel over pixels); :func:`correct_distance_reference` is the plain numpy
version that evaluates the models directly, used by the tests and the
benchmark. Missing pieces (no warm-up section, no reflectivity term) are
skipped.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from rimproc.calib.distance import DistanceCalibration
from rimproc.calib.warmup import WarmupModel
from rimproc.errors import input_error

__all__ = ["CorrectionTables", "load_correction", "correction_from_calibration", "correct_distance",
           "correct_distance_reference", "correct_intensity", "time_since_power_on_s", "power_on_times"]


@dataclass(frozen=True)
class CorrectionTables:
    """Everything the correction kernel needs, as plain arrays.

    Attributes
    ----------
    distance : DistanceCalibration or None
    warmup : WarmupModel or None
    table_x0_m, table_step_m : float
        Grid of the sampled cyclic model.
    table_m : (n,) float64
        ``g`` on the grid.
    fpn_m : (H, W) float32
    refl_ref : float
        ``ln A_ref``.
    refl_coefs_m : (K,) float64
        Reflectivity polynomial (empty when absent).
    unwrap_below_m : float
        Readings below this [m] get ``unambiguous_m`` added (-inf: none).
    unambiguous_m : float
    """

    distance: DistanceCalibration | None
    warmup: WarmupModel | None
    table_x0_m: float
    table_step_m: float
    table_m: np.ndarray
    fpn_m: np.ndarray | None
    refl_ref: float
    refl_coefs_m: np.ndarray
    unwrap_below_m: float = -np.inf
    unambiguous_m: float = 0.0

    @classmethod
    def build(cls, distance: DistanceCalibration | None, warmup: WarmupModel | None) -> "CorrectionTables":
        """Sample the models into tables."""
        unwrap, u = -np.inf, 0.0
        if distance is not None:
            from rimproc.calib.distance import unambiguous_range_m
            u = unambiguous_range_m(distance.modulation_hz)
            if distance.cyclic.domain_m[1] > u:
                unwrap = distance.cyclic.domain_m[1] - u
            x0, step, tab = distance.cyclic.dense_table()
            fpn = np.asarray(distance.fpn_m, dtype=np.float32)
            refl = distance.reflectivity
            ref, coefs = (refl.log_amplitude_ref, np.asarray(refl.coefficients_m)) if refl else (0.0, np.zeros(0))
        else:
            x0, step, tab, fpn, ref, coefs = 0.0, 1.0, np.zeros(1), None, 0.0, np.zeros(0)
        return cls(distance, warmup, x0, step, tab, fpn, float(ref), np.asarray(coefs, dtype=np.float64),
                   float(unwrap), float(u))


def load_correction(calibration, shape: tuple[int, int] | None = None) -> CorrectionTables:
    """The ``distance`` and ``warmup`` models of a calibration (path or object) as :class:`CorrectionTables`.

    Raises
    ------
    InputError
        No such file, neither model present, malformed sections, or an FPN map
        whose shape differs from ``shape`` (H, W).
    """
    from rimproc.calibration import Calibration
    cal = calibration if isinstance(calibration, Calibration) else Calibration.read(calibration)
    return correction_from_calibration(cal, shape)


def correction_from_calibration(cal, shape: tuple[int, int] | None = None) -> CorrectionTables:
    """:func:`load_correction` of a :class:`~rimproc.calibration.Calibration`."""
    if not cal.has_correction:
        raise input_error(cal.path, "has neither a distance nor a warmup section")
    dist = cal.distance
    if dist is not None and shape is not None and tuple(dist.fpn_m.shape) != tuple(shape):
        raise input_error(cal.path, f"FPN map is {dist.fpn_m.shape[1]}x{dist.fpn_m.shape[0]} pixels, "
                                    f"the recording {shape[1]}x{shape[0]}")
    return CorrectionTables.build(dist, cal.warmup)


def power_on_times(rec, first_frame_s: float | None = None):
    """Time since power-on [s] of each frame, and where it came from; ``(None, reason)`` when unknown.

    In order: ``first_frame_s`` (the first frame's; later frames follow
    ``time_s``); ``/meta/time_since_power_on_s`` (per frame, as the simulator
    and importers that know it write it); the root attribute
    ``time_since_power_on_s`` (the first frame's).
    """
    t = rec.time_s - rec.time_s[0] if rec.num_frames else rec.time_s
    if first_frame_s is not None:
        return t + float(first_frame_s), "given"
    if rec.has_meta("time_since_power_on_s"):
        t_on = np.asarray(rec.read("meta/time_since_power_on_s"), dtype=float)
        if t_on.shape != (rec.num_frames,) or not np.all(np.isfinite(t_on)):
            raise input_error(rec.path, "/meta/time_since_power_on_s must hold one finite time a frame")
        return t_on, "meta/time_since_power_on_s"
    if "time_since_power_on_s" in rec.attrs:
        return t + float(rec.attrs["time_since_power_on_s"]), "attribute time_since_power_on_s"
    return None, "unknown"


def time_since_power_on_s(rec, override_s: float | None = None) -> np.ndarray | None:
    """Time since power-on [s] of each frame of a recording, or None when unknown ("assume warmed up").

    See :func:`power_on_times` for the order of the sources.
    """
    return power_on_times(rec, override_s)[0]


def _check(distance_m, amplitude, time_s):
    d = np.asarray(distance_m)
    if d.ndim != 3:
        raise ValueError(f"distance must be [T,H,W], got {d.shape}")
    if amplitude is not None and np.shape(amplitude) != d.shape:
        raise ValueError(f"amplitude shape {np.shape(amplitude)} differs from distance {d.shape}")
    if time_s is not None and np.shape(time_s) != (d.shape[0],):
        raise ValueError(f"time_s must be [T], got {np.shape(time_s)}")
    return d


def correct_distance_reference(distance_m: np.ndarray, amplitude: np.ndarray | None, time_s: np.ndarray | None,
                               tables: CorrectionTables) -> np.ndarray:
    """Plain numpy correction evaluating each model directly (reference for :func:`correct_distance`).

    Parameters and result are those of :func:`correct_distance`.
    """
    d = _check(distance_m, amplitude, time_s).astype(np.float64)
    d = np.where(d < tables.unwrap_below_m, d + tables.unambiguous_m, d)
    g = tables.distance.cyclic(d) if tables.distance is not None else 0.0
    if tables.warmup is not None and time_s is not None:
        d = d - tables.warmup.distance.transient(time_s)[:, None, None]     # steps 1-2: D - g(D) - w(t)
    if tables.distance is not None:
        d = d - g
        d = d - tables.distance.fpn_m[None]
        if tables.distance.reflectivity is not None and amplitude is not None:
            d = d - tables.distance.reflectivity(amplitude)
    return d.astype(np.float32)


@functools.lru_cache(maxsize=1)
def _kernel():
    """Compile (once per process, cached on disk) the fused numba correction kernel."""
    import numba

    @numba.njit(parallel=True, cache=True)
    def kernel(dist, amp, has_amp, warm, x0, step, table, fpn, has_dist, refl_ref, coefs, unwrap_below,
               unambiguous, out):
        n, npx = dist.shape
        nt = table.shape[0]
        for j in numba.prange(n * npx):
            f = j // npx
            p = j - f * npx
            d = np.float64(dist[f, p])
            if d != d:
                out[f, p] = np.float32(np.nan)
                continue
            if d < unwrap_below:
                d += unambiguous
            if has_dist:
                s = (d - x0) / step
                if s <= 0.0:
                    g = table[0]
                elif s >= nt - 1:
                    g = table[nt - 1]
                else:
                    i = int(s)
                    fr = s - i
                    g = table[i] * (1.0 - fr) + table[i + 1] * fr
                d = d - g - fpn[p]
                if has_amp and coefs.shape[0] > 0:
                    u = np.log(max(np.float64(amp[f, p]), 1e-6)) - refl_ref
                    h = 0.0
                    uk = 1.0
                    for k in range(coefs.shape[0]):
                        uk *= u
                        h += coefs[k] * uk
                    d = d - h
            out[f, p] = np.float32(d - warm[f])
    return kernel


def correct_distance(distance_m: np.ndarray, amplitude: np.ndarray | None, time_s: np.ndarray | None,
                     tables: CorrectionTables) -> np.ndarray:
    """Correct a batch of frames (fused numba kernel, parallel over pixels).

    Parameters
    ----------
    distance_m : (T, H, W) float
        Measured radial distance [m], NaN where invalid.
    amplitude : (T, H, W) float or None
        Amplitude [DN] for the reflectivity term.
    time_s : (T,) float or None
        Time since power-on [s]; None skips the warm-up step.
    tables : CorrectionTables

    Returns
    -------
    (T, H, W) float32
        Corrected distance [m]; NaN stays NaN.

    Notes
    -----
    Order and equations in the module docstring; ``g`` by linear interpolation
    in the 1 mm table, clamped at its ends like the model itself.
    """
    d = _check(distance_m, amplitude, time_s)
    n, h, w = d.shape
    flat = np.ascontiguousarray(d, dtype=np.float32).reshape(n, h * w)
    has_amp = amplitude is not None and tables.refl_coefs_m.size > 0
    amp = (np.ascontiguousarray(amplitude, dtype=np.float32).reshape(n, h * w) if has_amp
           else np.zeros((1, 1), np.float32))
    warm = (tables.warmup.distance.transient(time_s) if tables.warmup is not None and time_s is not None
            else np.zeros(n))
    has_dist = tables.fpn_m is not None
    if has_dist and tables.fpn_m.shape != (h, w):
        raise ValueError(f"FPN map {tables.fpn_m.shape} does not match frames {(h, w)}")
    fpn = tables.fpn_m.reshape(-1) if has_dist else np.zeros(1, np.float32)
    out = np.empty((n, h * w), np.float32)
    _kernel()(flat, amp, has_amp, np.ascontiguousarray(warm, dtype=np.float64), float(tables.table_x0_m),
              float(tables.table_step_m), np.ascontiguousarray(tables.table_m, dtype=np.float64),
              np.ascontiguousarray(fpn, dtype=np.float32), has_dist, float(tables.refl_ref),
              np.ascontiguousarray(tables.refl_coefs_m, dtype=np.float64), float(tables.unwrap_below_m),
              float(tables.unambiguous_m), out)
    return out.reshape(n, h, w)


def correct_intensity(intensity: np.ndarray, time_s: np.ndarray | None, tables: CorrectionTables) -> np.ndarray:
    """Remove the intensity warm-up transient: ``I - b_I exp(-t / tau_I)`` (unchanged without a model)."""
    i = np.asarray(intensity, dtype=np.float32)
    if tables.warmup is None or tables.warmup.intensity is None or time_s is None:
        return i
    return (i - tables.warmup.intensity.transient(time_s)[:, None, None]).astype(np.float32)
