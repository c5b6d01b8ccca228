"""Bundle-adjustment observations of a whole LED-field recording: stations, flat field, LEDs, ranges."""

from __future__ import annotations

import numpy as np

from rimproc.calib.targets.board import LedBoard
from rimproc.calib.targets.detection import TargetParams, background_subtracted
from rimproc.calib.targets.station import choose_spot_model_by_fit, find_station, refine_station
from rimproc.errors import input_error

__all__ = ["station_of_frames", "observations_from_recording"]


def station_of_frames(rec) -> np.ndarray:
    """Station index of each frame of an LED-field recording.

    Uses the root attribute ``frames_per_station`` (real and simulated data),
    else the per-frame acquisition metadata ``/meta/station``, else one frame
    a station.

    Returns
    -------
    (T,) int
    """
    fps = rec.attrs.get("frames_per_station")
    if fps is not None:
        fps = int(fps)
        if fps < 1:
            raise input_error(rec.path, f"frames_per_station must be >= 1, got {fps}")
        return np.arange(rec.num_frames) // fps
    if rec.has_meta("station"):
        return np.asarray(rec.read("meta/station"), dtype=int).ravel()
    return np.arange(rec.num_frames)


def _bilinear(img: np.ndarray, uv: np.ndarray) -> float:
    h, w = img.shape
    u, v = float(uv[0]), float(uv[1])
    u0, v0 = int(np.floor(u)), int(np.floor(v))
    if u0 < 0 or v0 < 0 or u0 + 1 >= w or v0 + 1 >= h:
        return float("nan")
    a, b = u - u0, v - v0
    return float((1 - a) * (1 - b) * img[v0, u0] + a * (1 - b) * img[v0, u0 + 1]
                 + (1 - a) * b * img[v0 + 1, u0] + a * b * img[v0 + 1, u0 + 1])


def observations_from_recording(rec, board: LedBoard | None = None, params: TargetParams = TargetParams(),
                                with_ranges: bool = True):
    """Per-station LED observations (and ToF ranges at the centroids) of an LED-field recording.

    Parameters
    ----------
    rec : rimproc.io.Recording
        Intensity from ``/intensity``, else decoded from ``/raw`` (offset B).
    board : LedBoard, optional
    params : TargetParams
    with_ranges : bool
        Also sample the distance image (``/distance`` or decoded) bilinearly at
        each centroid, averaged over the station's frames.

    Returns
    -------
    observations : Observations
        Stations where the board was identified (not validated).
    skipped : list of str
        Names of stations where it was not.
    """
    from rimproc.calib.bundle.observations import Observations

    board = board or LedBoard.default()
    station = station_of_frames(rec)
    if station.shape[0] != rec.num_frames:
        raise input_error(rec.path, "/meta/station does not have one entry a frame")
    if rec.intensity is None and rec.raw is None:
        raise input_error(rec.path, "has neither /intensity nor /raw: no image to find LEDs in")
    names, si, ti, uv, uv_sigma, rng, skipped = [], [], [], [], [], [], []
    stations = []
    for s in np.unique(station):
        inten, dist = _station_images(rec, np.flatnonzero(station == s), with_ranges)
        stations.append((f"station{int(s):03d}", np.nanmean(inten, axis=0), dist))
    # the LEDs are found on the images as recorded (the detection thresholds were set on them)
    # and measured on the flat-fielded ones
    gain = _flat_field(stations, params) if params.flat_field and params.refine else None
    found_at = []
    for name, mean, dist in stations:
        spots = find_station(mean, board, params)
        if spots is None:
            skipped.append(name)
            continue
        found_at.append((name, mean if gain is None else mean / gain, spots, dist))
    # one spot model for the recording: the optics are the same at every station
    model = (choose_spot_model_by_fit([(f[1], f[2]) for f in found_at], board, params)
             if found_at and params.refine else "centroid")
    for k, (name, mean, spots, dist) in enumerate(found_at):
        found, sigma = refine_station(mean, spots, model, params, with_sigma=True)
        names.append(name)
        for t, tid in enumerate(board.ids):
            if tid not in found:        # cut by the border or lost in the dark (a partial board)
                continue
            si.append(k)
            ti.append(t)
            uv.append(found[tid])
            uv_sigma.append(sigma[tid])
            if with_ranges and dist is not None:
                at = np.array([_bilinear(d, found[tid]) for d in dist], dtype=float)
                # a saturated LED has no distance in any frame: NaN, which the adjustment leaves out
                rng.append(float(np.mean(at[np.isfinite(at)])) if np.isfinite(at).any() else np.nan)
    if not names:
        raise input_error(rec.path, "no LED board found in any station (no LEDs above threshold "
                                    "in the intensity image)")
    ranges = np.array(rng, dtype=float) if (with_ranges and len(rng) == len(uv)) else None
    uv_sigma = np.array(uv_sigma, dtype=float)
    obs = Observations((rec.width, rec.height), board.ids, np.array(board.points_m), tuple(names),
                       np.array(si, dtype=int), np.array(ti, dtype=int), np.array(uv, dtype=float), ranges,
                       uv_sigma if np.any(np.isfinite(uv_sigma)) else None)
    return obs, skipped


def _flat_field(stations, params: TargetParams) -> np.ndarray | None:
    """The camera's flat field from the stations' mean images (None with too few stations)."""
    from rimproc.calib.flatfield import estimate_flat_field

    lit, noise = [], []
    for _, mean, _ in stations:
        diff, sig = background_subtracted(mean, params)
        lit.append(diff > params.k_sigma * sig)
        noise.append(float(np.median(sig)))
    gain, _ = estimate_flat_field([m for _, m, _ in stations], lit, noise)
    return gain


def _station_images(rec, idx: np.ndarray, with_ranges: bool):
    """(intensity (F,H,W), distance (F,H,W) or None) of the frames ``idx``."""
    sl = slice(int(idx[0]), int(idx[-1]) + 1) if np.all(np.diff(idx) == 1) else idx
    dist = None
    if rec.intensity is not None:
        inten = np.asarray(rec.read("intensity", sl), dtype=float)
        if with_ranges and rec.distance is not None:
            dist = np.asarray(rec.read("distance", sl), dtype=float)
    if rec.intensity is None or (with_ranges and dist is None and rec.raw is not None):
        from rimproc.decode import DecodeParams, decode
        taps = rec.read("raw", sl)
        dec = decode(taps, DecodeParams(modulation_hz=rec.sensor.modulation_hz))
        if rec.intensity is None:
            inten = np.asarray(dec.offset, dtype=float)
        dist = np.asarray(dec.distance_m, dtype=float) if with_ranges else None
    return inten.reshape(-1, rec.height, rec.width), (None if dist is None else dist.reshape(-1, rec.height, rec.width))
