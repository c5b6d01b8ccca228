"""rimproc calibrate warmup WARMUP.h5 -o CAL.yaml [--plots DIR] -- warm-up drift model.

Fits ``y(t) = offset + amplitude * exp(-t / tau)`` in the time since power-on
to the common-mode distance and intensity of a static scene recorded from
power-on, and the time after which the remaining distance drift stays below
2 mm ("stable after"). Adds the ``warmup`` section to CAL.yaml (created when
absent). Time since power-on: /truth/time_since_power_on_s when the recording
has it, else ``time_s`` minus its first value plus ``--time-since-power-on``
(default 0: the recording starts at power-on).

When CAL.yaml already holds a distance calibration (run ``rimproc calibrate
distance`` first), the drift is fitted to ``D - g(D) - F - h``: the drift is a
delay inside the cyclic distortion, so without that the fitted drift is scaled
by the local slope of the cyclic error (up to ~10 %).
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``rimproc calibrate warmup``."""
    parser.add_argument("recording", help="static scene from power-on (/raw or /distance)")
    parser.add_argument("-o", "--output", required=True, help="calibration YAML to create or update")
    parser.add_argument("--plots", help="directory for the figure (drift curve with the model)")
    parser.add_argument("--time-since-power-on", type=float, default=None,
                        help="time since power-on of the first frame [s] (default: truth, else 0)")
    parser.add_argument("--threshold-m", type=float, default=0.002,
                        help="remaining drift that counts as stable [m] (default 0.002)")
    parser.add_argument("--quiet", action="store_true", help="no progress output")


def run(args: argparse.Namespace) -> int:
    """Fit and write the warm-up model."""
    from pathlib import Path

    import numpy as np

    from rimproc.calib.trackline import read_frames
    from rimproc.calib.warmup import drift_series, fit_warmup
    from rimproc.calibfile import read_calibration, write_calibration_sections
    from rimproc.correct import correct_distance, correction_from_calibration
    from rimproc.errors import input_error
    from rimproc.io import open_recording

    with open_recording(args.recording) as rec:
        if rec.num_frames < 8:
            raise input_error(args.recording, f"has {rec.num_frames} frames; a warm-up fit needs at least 8")
        if args.time_since_power_on is not None or not (rec.has_truth and "time_since_power_on_s" in rec.truth):
            t = rec.time_s - rec.time_s[0] + (args.time_since_power_on or 0.0)
            t_source = "time_s"
        else:
            t = np.asarray(rec.read("truth/time_since_power_on_s"), dtype=float)
            t_source = "truth/time_since_power_on_s"
        dist, amp, inten = read_frames(rec, 0, rec.num_frames)
        linearised = False
        existing = read_calibration(args.output) if Path(args.output).exists() else None
        if existing is not None and existing.section("distance") is not None:
            tables = correction_from_calibration(existing, (rec.height, rec.width))
            dist = correct_distance(dist, amp, None, tables)  # no time: the warm-up step is skipped
            linearised = True
        try:
            series, inten_series = drift_series(dist, inten)
        except ValueError:
            raise input_error(args.recording, "no pixel has a valid distance in every frame") from None
        try:
            model = fit_warmup(t, series, inten_series, threshold_m=args.threshold_m)
        except (ValueError, RuntimeError) as exc:
            raise input_error(args.recording, f"the warm-up model does not fit this recording ({exc})") from None
        sensor, size = rec.sensor.sensor, [rec.width, rec.height]
    section = model.as_section()
    section.update({"time_source": t_source, "duration_s": float(t[-1] - t[0]), "frames": int(t.size),
                    "fitted_on": "distance corrected by the distance section" if linearised else "raw distance"})
    write_calibration_sections(args.output, {"warmup": section},
                               provenance={"stage": "calibrate warmup", "inputs": [str(args.recording)],
                                           "sensor": sensor, "image_size": size})
    if args.plots:
        from rimproc.plots_distance import plot_warmup
        plot_warmup(args.plots, t, series, inten_series, model)
    return 0
