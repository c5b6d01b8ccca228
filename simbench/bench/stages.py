"""The bench's stages: each calls the rimproc library on a rendered recording and scores against its truth.

A stage function takes the recording it processes (a path), its work
directory and what else it reads (a held-out recording, a wall, another
scene's calibration), and returns::

    {"sections": {SECTION: {...}}, "timing": {"<step>_s": ...}, "artifacts": {NAME: path}}

``sections`` are the DESIGN result keys (``tracking`` per method);
:class:`StageFailure` (or a rimproc :class:`~rimproc.errors.InputError`)
says why a stage could not give them. simbench may read the recordings'
truth; the processing it calls never does: the distance stage hands rimproc
the true camera model (``/truth/sensor``), as if the geometry had been
calibrated perfectly.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

from rimproc.io import atomic_output

__all__ = ["StageFailure", "STAGE_FUNCTIONS", "stage_decode", "stage_distance", "stage_warmup", "stage_geometry",
           "stage_tracking", "true_camera"]


class StageFailure(RuntimeError):
    """A stage ran and failed (no truth to score against, nothing usable written)."""


def _scored(scorer: Callable, recording, other, section: str, timing: dict) -> dict:
    """Call the rimproc scorer as ``scorer(recording, other)``; its section must be a dict."""
    t0 = time.perf_counter()
    result = scorer(recording, other)
    timing["score_s"] = timing.get("score_s", 0.0) + time.perf_counter() - t0
    if not isinstance(result, dict):
        name = getattr(recording, "path", recording)
        raise StageFailure(f"rimproc.{scorer.__name__} gave no {section!r} scores for {Path(name).name} "
                           f"(the recording lacks the truth or the calibration the section)")
    return result


def stage_decode(rec: str, workdir: Path) -> dict:
    """Decode the raw taps (rimproc.decode) and score the distance against truth ``range_m``.

    Returns
    -------
    dict
        ``{"sections": {"decode": {rms_error_m, mean_error_m, median_abs_error_m, valid_fraction,
        wrapped_fraction, precision_m, num_frames}}, "timing": {"decode_s"}, "artifacts": {"maps": npz}}``.

    Notes
    -----
    The error of a pixel is the decoded distance minus the true range, taken
    modulo the unambiguous range ``U = c / (2 f_mod)`` into ``[-U/2, U/2)``
    (a target beyond U decodes to its wrapped distance: that is the sensor's
    ambiguity, counted in ``wrapped_fraction``, not a distance error), over
    pixels where both are finite. ``precision_m`` is the median over pixels
    of the standard deviation over frames of that error (for a static scene,
    the single-frame precision); ``median_abs_error_m`` the median over
    pixels of the absolute mean error (the systematic part).
    """
    import numpy as np

    from rimproc.decode import DecodeParams, decode
    from rimproc.io import open_recording

    t0 = time.perf_counter()
    with open_recording(rec) as r:
        if r.raw is None:
            raise StageFailure(f"{rec}: no /raw taps to decode")
        if not r.has_truth or "range_m" not in r.truth:
            raise StageFailure(f"{rec}: no /truth/range_m to score against")
        params = DecodeParams(modulation_hz=r.sensor.modulation_hz)
        u_m = r.sensor.unambiguous_range_m
        n = r.num_frames
        sum_e = np.zeros((r.height, r.width))
        sum_e2 = np.zeros_like(sum_e)
        cnt = np.zeros_like(sum_e)
        valid_px = truth_px = wrapped_px = 0
        for start, taps in r.iter_frames("raw", 32):
            dec = decode(taps, params)
            truth = r.read("truth/range_m", slice(start, start + taps.shape[0])).astype(np.float64)
            raw_e = dec.distance_m.astype(np.float64) - truth
            ok = np.isfinite(raw_e)
            e = np.where(ok, np.mod(raw_e + u_m / 2, u_m) - u_m / 2, 0.0)  # shape (n, H, W)
            sum_e += e.sum(0)
            sum_e2 += (e * e).sum(0)
            cnt += ok.sum(0)
            valid_px += int(ok.sum())
            wrapped_px += int((ok & (np.abs(np.where(ok, raw_e, 0.0)) >= u_m / 2)).sum())
            truth_px += int(np.isfinite(truth).sum())
    decode_s = time.perf_counter() - t0
    if valid_px == 0:
        raise StageFailure(f"{rec}: no pixel has both a valid decoded distance and a true range")
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_err_map = np.where(cnt > 0, sum_e / cnt, np.nan)
        var = np.where(cnt > 1, (sum_e2 - sum_e * sum_e / np.maximum(cnt, 1)) / np.maximum(cnt - 1, 1), np.nan)
    std_map = np.sqrt(np.clip(var, 0, None))
    section = {
        "rms_error_m": float(np.sqrt(sum_e2.sum() / valid_px)),
        "mean_error_m": float(sum_e.sum() / valid_px),
        "median_abs_error_m": float(np.nanmedian(np.abs(mean_err_map))),
        "valid_fraction": float(valid_px / max(truth_px, 1)),
        "wrapped_fraction": float(wrapped_px / valid_px),
        "precision_m": float(np.nanmedian(std_map)) if np.isfinite(std_map).any() else float("nan"),
        "num_frames": int(n),
    }
    maps = workdir / "decode_maps.npz"
    with atomic_output(maps) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, mean_error_m=mean_err_map.astype(np.float32), std_m=std_map.astype(np.float32))
    return {"sections": {"decode": section}, "timing": {"decode_s": decode_s}, "artifacts": {"maps": str(maps)}}


def true_camera(rec_path):
    """The recording's true camera model (``/truth/sensor`` intrinsics and distortion), or None without one."""
    from rimproc import CameraModel
    from rimproc.io import open_recording
    from rimproc.model import Distortion, Intrinsics

    with open_recording(rec_path) as r:
        if not r.has_truth or "sensor" not in r.truth:
            return None
        attrs = dict(r.truth["sensor"].attrs)
        if not {"fx", "fy", "cx", "cy"} <= set(attrs):
            return None
        return CameraModel(Intrinsics.from_mapping(attrs), Distortion.from_mapping(attrs), (r.width, r.height))


def _write_calibration(kind: str, fit, workdir: Path, timing: dict, t0: float) -> Path:
    """Write a fit's calibration and plots into ``workdir``; ``calibrate_<kind>_s`` counts from ``t0``."""
    cal = workdir / "calibration.yaml"
    fit.calibration.write(cal)
    fit.write_plots(workdir / "plots")
    timing[f"calibrate_{kind}_s"] = time.perf_counter() - t0
    return cal


def _calibration_result(kind: str, section: dict, cal: Path, workdir: Path, timing: dict) -> dict:
    return {"sections": {kind: section}, "timing": timing,
            "artifacts": {"calibration": str(cal), "plots": str(workdir / "plots")}}


def stage_distance(rec: str, workdir: Path, holdout: str, wall: str | None = None) -> dict:
    """Distance calibration on the track line (and wall) with the true camera, scored on a held-out recording."""
    from rimproc import calibrate_distance, score_distance

    timing: dict = {}
    t0 = time.perf_counter()
    fit = calibrate_distance(rec, wall=wall, camera=true_camera(rec))
    cal = _write_calibration("distance", fit, workdir, timing, t0)
    section = _scored(score_distance, holdout, fit.calibration, "distance", timing)
    # the selection's own held-out estimate beside the independent score it predicts (rms_corrected_m)
    info = fit.model.info
    section.update({"selected_model": info.get("selected"), "selection_estimate_m": info.get("selection_estimate_m")})
    return _calibration_result("distance", section, cal, workdir, timing)


def stage_warmup(rec: str, workdir: Path, holdout: str) -> dict:
    """Warm-up calibration on the warm-up recording, scored on a held-out one."""
    from rimproc import calibrate_warmup, score_warmup

    timing: dict = {}
    t0 = time.perf_counter()
    fit = calibrate_warmup(rec)
    cal = _write_calibration("warmup", fit, workdir, timing, t0)
    return _calibration_result("warmup", _scored(score_warmup, holdout, fit.calibration, "warmup", timing),
                               cal, workdir, timing)


def stage_geometry(rec: str, workdir: Path) -> dict:
    """Geometric self-calibration on the LED-field recording, scored against its true intrinsics."""
    from rimproc import calibrate_geometry, score_geometry

    timing: dict = {}
    t0 = time.perf_counter()
    fit = calibrate_geometry(rec)
    cal = _write_calibration("geometry", fit, workdir, timing, t0)
    return _calibration_result("geometry", _scored(score_geometry, rec, fit.calibration, "geometry", timing),
                               cal, workdir, timing)


def stage_tracking(rec: str, workdir: Path, method: str, calibration: str | None = None) -> dict:
    """People tracking with ``method`` (and another scene's calibration), scored on the written ``TRACKS_DIR``."""
    from rimproc import Calibration, TrackParams, score_tracking, track_recording, write_tracks
    from rimproc.io import open_recording

    tracks_dir = workdir / "tracks"
    timing: dict = {}
    cal = Calibration.read(calibration) if calibration else None
    with open_recording(rec) as r:
        t0 = time.perf_counter()
        tracks = track_recording(r, cal, TrackParams(method=method))
        write_tracks(tracks, tracks_dir, recording=r)
        timing[f"track_{method}_s"] = time.perf_counter() - t0
        section = _scored(score_tracking, r, tracks_dir, "tracking", timing)
    return {"sections": {"tracking": {method: section}}, "timing": timing, "artifacts": {"tracks": str(tracks_dir)}}


#: stage name -> its function.
STAGE_FUNCTIONS: dict[str, Callable[..., dict]] = {
    "decode": stage_decode,
    "distance": stage_distance,
    "warmup": stage_warmup,
    "geometry": stage_geometry,
    "tracking": stage_tracking,
}
