"""The ``warmup`` section of SCORES.json: "stable after" and drift residual against the simulator's truth.

``stable_after_s_true``: the time after which the true drift
(``/truth/sensor/drift_m``, columns time since power-on [s] and offset [m])
stays within the threshold (2 mm) of its last value. ``stable_after_s_est``:
the calibration's model. ``drift_residual_rms_m``: RMS over the recording's
frames of the model's transient minus the true drift relative to its last
value. ``drift_residual_measured_rms_m`` (extra): RMS of the recording's own
common-mode distance series (:func:`rimproc.calib.warmup.drift_series`, on
distances corrected by the calibration's distance section when it has one) minus
the model, after removing the mean (the model's offset belongs to the fitted
scene, not this one).
"""

from __future__ import annotations

import numpy as np

__all__ = ["score_warmup"]


def score_warmup(recording, calibration_file) -> dict | None:
    """Score a warm-up calibration on a warm-up recording with truth (another seed than the fit's).

    Parameters
    ----------
    recording : path-like or Recording
        With ``/truth/sensor/drift_m`` and ``/truth/time_since_power_on_s``.
    calibration_file : path-like or Calibration
        With a ``warmup`` section.

    Returns
    -------
    dict or None
        ``{stable_after_s_true, stable_after_s_est, drift_residual_rms_m, drift_residual_measured_rms_m,
        tau_s_est}``; None when not applicable (no such truth, no warmup section, or a scene of
        another kind than ``warmup`` when the recording says its kind).
    """
    from rimproc.calib.trackline import read_frames
    from rimproc.calib.warmup import drift_series, stable_after_from_curve
    from rimproc.calibration import Calibration
    from rimproc.io import as_recording

    cal = Calibration.coerce(calibration_file)
    model = cal.warmup
    if model is None:
        return None
    with as_recording(recording) as rec:
        kind = rec.attrs.get("scene_kind")
        if kind is not None and kind != "warmup":
            return None
        if not (rec.has_truth and "sensor" in rec.truth and "drift_m" in rec.truth["sensor"]
                and "time_since_power_on_s" in rec.truth):
            return None
        table = np.asarray(rec.read("truth/sensor/drift_m"), dtype=float)
        t_true, drift_true = table[:, 0], table[:, 1]
        t = np.asarray(rec.read("truth/time_since_power_on_s"), dtype=float)
        thr = model.threshold_m
        true_rel = np.interp(t, t_true, drift_true) - drift_true[-1]
        resid = model.distance.transient(t) - true_rel
        dist, amp, _ = read_frames(rec, 0, rec.num_frames)
        if cal.section("distance") is not None:     # the drift sits inside the cyclic distortion: undo it first
            from rimproc.correct import correct_distance, correction_from_calibration
            tables = correction_from_calibration(cal, (rec.height, rec.width))
            dist = correct_distance(dist, amp, None, tables)  # no time: the warm-up step is skipped
        series, _ = drift_series(dist)
        meas = series - model.distance(t)
        return {"stable_after_s_true": stable_after_from_curve(t_true, drift_true, thr),
                "stable_after_s_est": float(model.stable_after_s),
                "drift_residual_rms_m": float(np.sqrt(np.mean(resid ** 2))),
                "drift_residual_measured_rms_m": float(np.sqrt(np.mean((meas - meas.mean()) ** 2))),
                "tau_s_est": float(model.distance.tau_s)}
