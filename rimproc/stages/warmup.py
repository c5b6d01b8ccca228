"""Stage: fit the warm-up drift model to a static scene recorded from power-on."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rimproc.calibration import Calibration, provenance_entry
from rimproc.errors import input_error
from rimproc.flags import DEFAULT_SKIP
from rimproc.io import as_recording

__all__ = ["WarmupOptions", "WarmupFit", "calibrate_warmup"]


@dataclass(frozen=True)
class WarmupOptions:
    """Options of :func:`calibrate_warmup`.

    Attributes
    ----------
    time_since_power_on_s : float or None
        Time since power-on of the first frame [s]; default
        ``/meta/time_since_power_on_s``, else the root attribute, else 0 (the
        recording starts at power-on).
    threshold_m : float
        Remaining drift that counts as stable [m].
    skip_flags : int
        Pixels of a recording's ``/flags`` with any of these bits are left out
        (default :data:`rimproc.flags.DEFAULT_SKIP`; 0 keeps every pixel).
    """

    time_since_power_on_s: float | None = None
    threshold_m: float = 0.002
    skip_flags: int = DEFAULT_SKIP


@dataclass(frozen=True)
class WarmupFit:
    """What :func:`calibrate_warmup` gives: the model, its ``warmup`` section and the fitted series."""

    model: Any
    calibration: Calibration
    time_s: np.ndarray
    series_m: np.ndarray
    intensity_series: np.ndarray | None

    def write_plots(self, directory) -> Path:
        """The drift curve with the model as a PNG in ``directory``."""
        from rimproc.plots_distance import plot_warmup
        plot_warmup(directory, self.time_s, self.series_m, self.intensity_series, self.model)
        return Path(directory)


def calibrate_warmup(recording, calibration=None, *, options: WarmupOptions | None = None) -> WarmupFit:
    """Fit ``y(t) = offset + amplitude exp(-t / tau)`` to the common-mode distance and intensity.

    Parameters
    ----------
    recording : path-like or Recording
        A static scene from power-on (``/raw`` or ``/distance``), at least 8 frames.
    calibration : Calibration or path-like, optional
        An existing calibration; when it holds a distance model, the drift is
        fitted to ``D - g(D) - F - h`` (the drift is a delay inside the cyclic
        distortion: without that, it is scaled by the cyclic error's slope, up to ~10 %).
    options : WarmupOptions, optional

    Returns
    -------
    WarmupFit
        ``calibration`` holds the ``warmup`` section to merge.
    """
    from rimproc.calib.trackline import read_frames
    from rimproc.calib.warmup import drift_series, fit_warmup
    from rimproc.correct import correct_distance, correction_from_calibration, power_on_times

    opts = options or WarmupOptions()
    existing = Calibration.coerce(calibration)
    with as_recording(recording) as rec:
        if rec.num_frames < 8:
            raise input_error(rec.path, f"has {rec.num_frames} frames; a warm-up fit needs at least 8")
        t, t_source = power_on_times(rec, opts.time_since_power_on_s)
        if t is None:
            t, t_source = rec.time_s - rec.time_s[0], "time_s (taken as starting at power-on)"
        dist, amp, inten = read_frames(rec, 0, rec.num_frames, opts.skip_flags)
        linearised = existing is not None and existing.distance is not None
        if linearised:
            existing.check_recording(rec)
            tables = correction_from_calibration(existing, (rec.height, rec.width))
            dist = correct_distance(dist, amp, None, tables)  # no time: the warm-up step is skipped
        try:
            series, inten_series = drift_series(dist, inten)
        except ValueError:
            raise input_error(rec.path, "no pixel has a valid distance in every frame") from None
        try:
            model = fit_warmup(t, series, inten_series, threshold_m=opts.threshold_m)
        except (ValueError, RuntimeError) as exc:
            raise input_error(rec.path, f"the warm-up model does not fit this recording ({exc})") from None
        sensor, size, source = rec.sensor.sensor, [rec.width, rec.height], str(rec.path)
    section = model.as_section()
    section.update({"time_source": t_source, "duration_s": float(t[-1] - t[0]), "frames": int(t.size),
                    "fitted_on": "distance corrected by the distance section" if linearised else "raw distance"})
    cal = Calibration.from_sections({"warmup": section, "provenance": [
        provenance_entry("calibrate warmup", [source], sensor=sensor, image_size=size)]})
    return WarmupFit(model, cal, np.asarray(t), series, inten_series)
