"""Recording-level inputs of the distance calibration: frames, track-line steps, wall averages.

A track line is a plane perpendicular to the optical axis at a known
perpendicular distance ``d`` per frame; a pixel whose unit ray has z component
``z_p`` sees it at radial range ``r_p = d / z_p``. Consecutive frames with the
same reference distance form a *step*; each step is averaged per pixel.
"""

from __future__ import annotations

import warnings

import numpy as np

from rimproc.calib.distance import StepData, WallData, unambiguous_range_m, wrap_residual_m
from rimproc.errors import input_error
from rimproc.flags import DEFAULT_SKIP, skip_flagged

__all__ = ["read_frames", "frames_from_blocks", "step_slices", "ray_z", "aggregate_trackline", "aggregate_wall",
           "OUTLIER_MIN_M", "range_edges"]

#: Points farther than this [m] (or 8 MAD) from their step's median error are dropped.
OUTLIER_MIN_M = 0.5
#: A pixel whose mean reading's second difference exceeds this [m] is at an edge (mixed pixel).
EDGE_JUMP_M = 0.15
#: ... and exceeds this many standard deviations of the second difference's noise (sqrt(6) times the
#: noise of a pixel's mean reading over the step): dark, far pixels are noisy, not edges.
EDGE_NOISE_FACTOR = 5.0
#: Pixels whose expected range is within this of the unambiguous range are left out [m] (their noisy
#: readings wrap to ~0 m, and the few that remain poorly determine the model's end).
WRAP_MARGIN_M = 0.1


def read_frames(rec, start: int, stop: int, skip_flags: int = DEFAULT_SKIP):
    """Distance [m], amplitude and intensity of frames ``start:stop`` of a recording.

    ``/distance`` is used when present (depth-only imports, corrected files),
    otherwise ``/raw`` is decoded. Amplitude and intensity come from their
    datasets, or from the decoder, or are None. Where the recording has
    ``/flags``, pixels with any of the ``skip_flags`` bits read NaN (0 keeps them).

    Returns
    -------
    distance_m : (n, H, W) float32, NaN where invalid
    amplitude : (n, H, W) float32 or None
    intensity : (n, H, W) float32 or None
    """
    sl = slice(start, stop)
    names = [n for n in ("raw", "distance", "amplitude", "intensity", "flags") if getattr(rec, n) is not None]
    if rec.distance is not None and rec.amplitude is not None:
        names = [n for n in names if n != "raw"]
    return frames_from_blocks({n: rec.read(n, sl) for n in names}, rec.sensor.modulation_hz, skip_flags)


def frames_from_blocks(blocks: dict, modulation_hz: float, skip_flags: int = DEFAULT_SKIP):
    """Distance [m], amplitude, intensity from a dict of frame blocks (``"raw"``, ``"distance"``, ...).

    ``/distance`` wins over decoding ``/raw``; a ``"flags"`` block NaNs the
    distance of pixels with any ``skip_flags`` bit; see :func:`read_frames`.
    """
    dec = None
    if "distance" not in blocks or ("amplitude" not in blocks and "raw" in blocks):
        if "raw" not in blocks:
            raise ValueError("neither distance nor raw frames")
        from rimproc.decode import DecodeParams, decode
        dec = decode(blocks["raw"], DecodeParams(modulation_hz=modulation_hz))
    dist = np.asarray(blocks["distance"], dtype=np.float32) if "distance" in blocks else dec.distance_m
    amp = (np.asarray(blocks["amplitude"], dtype=np.float32) if "amplitude" in blocks
           else (dec.amplitude if dec is not None else None))
    inten = (np.asarray(blocks["intensity"], dtype=np.float32) if "intensity" in blocks
             else (dec.offset if dec is not None else None))
    return skip_flagged(dist, blocks.get("flags"), skip_flags), amp, inten


def step_slices(reference_m: np.ndarray, tol_m: float = 1e-6) -> list[slice]:
    """Runs of consecutive frames with the same reference distance, as slices."""
    ref = np.asarray(reference_m, dtype=float)
    if ref.size == 0:
        return []
    cut = np.flatnonzero(np.abs(np.diff(ref)) > tol_m) + 1
    bounds = np.concatenate([[0], cut, [ref.size]])
    return [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]


def ray_z(width: int, height: int, intrinsics, distortion) -> np.ndarray:
    """z component (H, W) of each pixel's unit ray (centre of the pixel)."""
    from rimproc.camera import pixel_rays
    return pixel_rays(width, height, intrinsics, distortion)[:, :, 0, 2]


def _step_stats(rec, sl: slice, expected_m: np.ndarray, modulation_hz: float, skip_flags: int = DEFAULT_SKIP):
    """Per-pixel mean error, its variance, count, mean ln amplitude and mean expected range of a step.

    ``expected_m`` (H, W): the plane's range ``d / z``. Pixels at a range edge
    of the step's own mean reading (a second difference above
    ``EDGE_JUMP_M``: mixed pixels at the target's rim) are left out; what
    else is off the target goes with the outliers of :func:`aggregate_trackline`.
    """
    dist, amp, _ = read_frames(rec, sl.start, sl.stop, skip_flags)
    exp = np.broadcast_to(expected_m[None], dist.shape)
    err = wrap_residual_m(dist.astype(float) - exp, modulation_hz)
    ok = np.isfinite(err)
    with warnings.catch_warnings():           # all-NaN pixels give NaN means, which is what we want
        warnings.simplefilter("ignore", RuntimeWarning)
        reading = np.where(ok, exp + err, np.nan)
        measured = np.nanmean(reading, axis=0)
        # the noise of a pixel's mean reading: an edge must stand out of the second difference's noise
        sigma = np.nanstd(reading, axis=0, ddof=1) / np.sqrt(np.maximum(ok.sum(axis=0), 1))
    threshold = np.maximum(EDGE_JUMP_M, EDGE_NOISE_FACTOR * np.sqrt(6.0) * np.nan_to_num(sigma, nan=0.0))
    ok &= ~range_edges(measured, threshold)[None]
    err = np.where(ok, err, np.nan)
    n = ok.sum(axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(err, axis=0)
        var = np.nanvar(err, axis=0, ddof=1) if sl.stop - sl.start > 2 else np.full(mean.shape, np.nan)
        exp_mean = np.nanmean(np.where(ok, exp, np.nan), axis=0)
        la = None
        if amp is not None:
            la = np.nanmean(np.where(ok, np.log(np.maximum(amp, 1e-6)), np.nan), axis=0)
    return mean, var, n, la, exp_mean


def range_edges(range_m: np.ndarray, threshold_m=EDGE_JUMP_M) -> np.ndarray:
    """Pixels at a range discontinuity: a second difference along rows or columns above the threshold.

    Parameters
    ----------
    range_m : (..., H, W) float
        NaN = no return (a pixel next to one counts as an edge).
    threshold_m : float or (..., H, W) float
        Second difference above which the centre pixel is at an edge [m].

    Returns
    -------
    (..., H, W) bool

    Notes
    -----
    On a plane the second difference ``r[i-1] - 2 r[i] + r[i+1]`` is about
    ``r / f^2`` (f in pixels), a fraction of a millimetre; at a depth edge the
    pixels on both sides of the jump see the jump itself.
    """
    r = np.asarray(range_m, dtype=float)
    thr = np.broadcast_to(np.asarray(threshold_m, dtype=float), r.shape)
    edge = np.zeros(r.shape, bool)
    for ax in (-1, -2):
        a = np.moveaxis(r, ax, -1)
        t = np.moveaxis(thr, ax, -1)
        e = np.moveaxis(edge, ax, -1)
        d2 = np.abs(a[..., :-2] - 2 * a[..., 1:-1] + a[..., 2:])
        bad = ~(d2 < t[..., 1:-1])                     # NaN neighbours count as edges
        e[..., 1:-1] |= bad
        e[..., 0] |= ~np.isfinite(a[..., 1])           # border pixels beside a hole
        e[..., -1] |= ~np.isfinite(a[..., -2])
    return edge


def _weights(var: np.ndarray, n: np.ndarray) -> np.ndarray:
    v = np.where((n >= 3) & np.isfinite(var), var, np.nan)
    if np.isfinite(v).any():
        v = np.maximum(v, 0.25 * np.nanmedian(v))
        v = np.where(np.isfinite(v), v, np.nanmedian(v))
        return n / v
    return n.astype(float)


def aggregate_trackline(rec, reference_m: np.ndarray, z_map: np.ndarray, progress=None,
                        skip_flags: int = DEFAULT_SKIP) -> StepData:
    """Average each track-line step per pixel.

    Parameters
    ----------
    rec : Recording
    reference_m : (T,) float
        Perpendicular reference distance of each frame [m].
    z_map : (H, W) float
        Ray z components of the camera model (see :func:`ray_z`).
    progress : callable, optional
        Called with the number of frames done after each step.

    Returns
    -------
    StepData

    Notes
    -----
    Per step: expected range ``r_p = d / z_p``; error ``e = wrap(D - r_p)``
    averaged over the step's frames; weight ``n / s^2`` with ``s^2`` the
    per-pixel sample variance (floored at a quarter of the step median). Left
    out: invalid pixels, pixels at a range edge of the step's mean reading
    (mixed pixels at the target's rim), pixels
    within ``WRAP_MARGIN_M`` of the unambiguous range, and points farther than
    ``max(OUTLIER_MIN_M, 8 MAD)`` from the step's median error.
    """
    mod = rec.sensor.modulation_hz
    u = unambiguous_range_m(mod)
    h, w = (rec.height, rec.width)
    cols = {k: [] for k in ("step", "pixel", "distance_m", "error_m", "weight", "log_amplitude")}
    refs = []
    has_amp = True
    for s, sl in enumerate(step_slices(reference_m)):
        d = float(reference_m[sl.start])
        refs.append(d)
        mean, var, n, la, expected = _step_stats(rec, sl, d / z_map, mod, skip_flags)
        wts = _weights(var, n)
        ok = np.isfinite(mean) & (n > 0) & np.isfinite(expected) & (expected < u - WRAP_MARGIN_M)
        if ok.any():
            med = np.median(mean[ok])
            mad = 1.4826 * np.median(np.abs(mean[ok] - med))
            ok &= np.abs(mean - med) <= max(OUTLIER_MIN_M, 8.0 * mad)
        if la is None:
            has_amp = False
        else:
            ok &= np.isfinite(la)
        pix = np.flatnonzero(ok.ravel())
        cols["step"].append(np.full(pix.size, s))
        cols["pixel"].append(pix)
        cols["distance_m"].append((expected + mean).ravel()[pix])
        cols["error_m"].append(mean.ravel()[pix])
        cols["weight"].append(wts.ravel()[pix])
        if la is not None:
            cols["log_amplitude"].append(la.ravel()[pix])
        if progress is not None:
            progress(sl.stop - sl.start)
    cat = {k: (np.concatenate(v) if v else np.zeros(0)) for k, v in cols.items()}
    return StepData(cat["step"].astype(int), cat["pixel"].astype(int), cat["distance_m"], cat["error_m"],
                    cat["weight"], cat["log_amplitude"] if has_amp else None, np.asarray(refs), (h, w))


def aggregate_wall(rec, distance_m: float, z_map: np.ndarray, skip_flags: int = DEFAULT_SKIP) -> WallData:
    """Average a wall recording at perpendicular distance ``distance_m`` per pixel (rays ``z_map``).

    Raises
    ------
    InputError
        When no pixel has a valid reading.
    """
    plane = distance_m / z_map
    mean, var, n, la, expected = _step_stats(rec, slice(0, rec.num_frames), plane, rec.sensor.modulation_hz,
                                             skip_flags)
    if not np.isfinite(mean).any():
        raise input_error(rec.path, "the wall recording has no valid distance readings")
    ok = np.isfinite(mean)
    med = np.median(mean[ok])
    mad = 1.4826 * np.median(np.abs(mean[ok] - med))
    ok &= np.abs(mean - med) <= max(OUTLIER_MIN_M, 8.0 * mad)
    mean = np.where(ok, mean, np.nan)
    wts = np.where(ok, _weights(var, n), 0.0)
    return WallData(mean, expected + mean, la, wts)
