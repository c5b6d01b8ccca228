"""The ``distance`` section of SCORES.json: systematic error, FPN residual and precision against truth.

Definitions (DESIGN.md "Result files"): for each reference distance (a step
of a track line, or the one distance of a wall) the systematic error is the
mean over the step's frames and valid pixels of ``distance - truth range_m``;
``rms_*``/``max_abs_corrected_m`` are taken over the steps with reference
distance in ``[DISTANCE_RANGE_M]``. ``fpn_residual_rms_m`` is the RMS over
pixels of the corrected per-pixel residual averaged over all frames after
removing each frame's step mean. ``precision_m`` is the median over pixels of
the single-frame standard deviation of the corrected distance at the step
nearest the wall distance (``precision_raw_m`` the same for raw distances).
Undoing the cyclic distortion scales frame noise by ``|1 - g'(D)|`` (the
inverse's slope), so the corrected precision is expected to be the raw one
times ``precision_ratio_expected``, the median of that factor over the pixels:
the correction adds no noise of its own, but it does rescale the noise.

Left out: invalid pixels, pixels without a truth range, and pixels whose true
range is within 5 cm of the unambiguous range or beyond it (they read wrapped
distances).
"""

from __future__ import annotations

import numpy as np

__all__ = ["score_distance", "DISTANCE_RANGE_M", "WALL_DISTANCE_M"]

#: Reference distances scored [m] (issue 5: 0.5 - 7.0 m).
DISTANCE_RANGE_M = (0.5, 7.0)
#: Distance at which ``precision_m`` is taken on a track line [m] (the seed's SR-3000 wall).
WALL_DISTANCE_M = 2.463


def score_distance(recording, calibration_file, progress=None) -> dict | None:
    """Score a distance calibration on a recording with truth (not the one it was fitted on).

    Parameters
    ----------
    recording : path-like or Recording
        With ``/truth/range_m`` and ``/truth/reference_distance_m``.
    calibration_file : path-like or Calibration
        With a ``distance`` section (a ``warmup`` section is applied when present).
    progress : callable, optional
        Called with the number of frames done.

    Returns
    -------
    dict or None
        Keys ``rms_raw_m, rms_corrected_m, max_abs_corrected_m, fpn_residual_rms_m, precision_m,
        per_distance`` (and ``precision_raw_m``, ``frames``, ``steps``); None when the recording has
        no such truth or the calibration no distance section.
    """
    from rimproc.calib.distance import unambiguous_range_m, wrap_residual_m
    from rimproc.calib.trackline import read_frames, step_slices
    from rimproc.calibration import Calibration
    from rimproc.correct import correct_distance, correction_from_calibration, time_since_power_on_s
    from rimproc.io import as_recording

    cal = Calibration.coerce(calibration_file)
    if cal.section("distance") is None:
        return None
    with as_recording(recording) as rec:
        if not (rec.has_truth and "range_m" in rec.truth and "reference_distance_m" in rec.truth):
            return None
        tables = correction_from_calibration(cal, (rec.height, rec.width))
        mod = rec.sensor.modulation_hz
        limit = unambiguous_range_m(mod) - 0.05
        ref = np.asarray(rec.read("truth/reference_distance_m"), dtype=float)
        t_on = time_since_power_on_s(rec)
        steps = step_slices(ref)
        wall_step = int(np.argmin([abs(ref[s.start] - WALL_DISTANCE_M) for s in steps]))
        npix = rec.height * rec.width
        pix_sum, pix_n = np.zeros(npix), np.zeros(npix)
        per_distance, raw_means = [], []
        precision = precision_raw = expected_ratio = float("nan")
        n_frames = 0
        for k, sl in enumerate(steps):
            d_ref = float(ref[sl.start])
            if not DISTANCE_RANGE_M[0] - 1e-9 <= d_ref <= DISTANCE_RANGE_M[1] + 1e-9:
                continue
            dist, amp, _ = read_frames(rec, sl.start, sl.stop)
            corr = correct_distance(dist, amp, t_on[sl] if t_on is not None else None, tables)
            truth = rec.read("truth/range_m", sl).astype(float)
            ok = np.isfinite(truth) & (truth < limit) & np.isfinite(dist) & np.isfinite(corr)
            if not ok.any():
                continue
            n_frames += sl.stop - sl.start
            e_raw = wrap_residual_m(dist - truth, mod)
            e_cor = wrap_residual_m(corr - truth, mod)
            m_cor = float(np.mean(e_cor[ok]))
            per_distance.append([d_ref, m_cor, float(np.std(e_cor[ok]))])
            raw_means.append(float(np.mean(e_raw[ok])))
            dev = np.where(ok, e_cor - m_cor, 0.0)
            pix_sum += dev.sum(axis=0).ravel()
            pix_n += ok.sum(axis=0).ravel()
            if k == wall_step and sl.stop - sl.start >= 3:
                every = ok.all(axis=0)
                if every.any():
                    precision = float(np.median(np.std(e_cor[:, every], axis=0, ddof=1)))
                    precision_raw = float(np.median(np.std(e_raw[:, every], axis=0, ddof=1)))
                    d_mean = np.mean(dist[:, every], axis=0)
                    slope = (tables.distance.cyclic(d_mean + 1e-4) - tables.distance.cyclic(d_mean - 1e-4)) / 2e-4
                    expected_ratio = float(np.median(np.abs(1.0 - slope)))
            if progress is not None:
                progress(sl.stop - sl.start)
        if not per_distance:
            return None
        mean_cor = np.array([p[1] for p in per_distance])
        seen = pix_n > 0
        fpn_res = pix_sum[seen] / pix_n[seen]
        return {"rms_raw_m": float(np.sqrt(np.mean(np.square(raw_means)))),
                "rms_corrected_m": float(np.sqrt(np.mean(mean_cor ** 2))),
                "max_abs_corrected_m": float(np.max(np.abs(mean_cor))),
                "fpn_residual_rms_m": float(np.sqrt(np.mean(fpn_res ** 2))),
                "precision_m": precision,
                "precision_raw_m": precision_raw,
                "precision_ratio_expected": expected_ratio,
                "per_distance": per_distance,
                "per_distance_raw_mean_m": raw_means,
                "steps": len(per_distance),
                "frames": n_frames}
