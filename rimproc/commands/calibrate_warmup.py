"""rimproc calibrate warmup WARMUP.h5 -o CAL.yaml [--plots DIR] -- warm-up drift model.

Fits ``y(t) = offset + amplitude * exp(-t / tau)`` in the time since power-on
to the common-mode distance and intensity of a static scene recorded from
power-on, and the time after which the remaining distance drift stays below
2 mm ("stable after"). Adds the ``warmup`` section to CAL.yaml (created when
absent). Time since power-on: ``--time-since-power-on`` (of the first frame),
else /meta/time_since_power_on_s, else the root attribute of that name, else
``time_s`` minus its first value (the recording starts at power-on).

When CAL.yaml already holds a distance calibration (run ``rimproc calibrate
distance`` first), the drift is fitted to ``D - g(D) - F - h``: the drift is a
delay inside the cyclic distortion, so without that the fitted drift is scaled
by the local slope of the cyclic error (up to ~10 %).
"""

from __future__ import annotations

import argparse

from rimproc.commands._flags import add_keep_flags


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``rimproc calibrate warmup``."""
    parser.add_argument("recording", help="static scene from power-on (/raw or /distance)")
    parser.add_argument("-o", "--output", required=True, help="calibration YAML to create or update")
    parser.add_argument("--plots", help="directory for the figure (drift curve with the model)")
    parser.add_argument("--time-since-power-on", type=float, default=None,
                        help="time since power-on of the first frame [s] (default: /meta, else 0)")
    parser.add_argument("--threshold-m", type=float, default=0.002,
                        help="remaining drift that counts as stable [m] (default 0.002)")
    parser.add_argument("--quiet", action="store_true", help="no summary line")
    add_keep_flags(parser)


def run(args: argparse.Namespace) -> int:
    """Fit and write the warm-up model."""
    from rimproc.calibration import Calibration
    from rimproc.commands._outputs import refuse_overwriting_inputs
    from rimproc.commands._flags import skip_flags
    from rimproc.stages.warmup import WarmupOptions, calibrate_warmup

    refuse_overwriting_inputs(args.output, args.recording)
    existing = Calibration.read_or_empty(args.output)
    fit = calibrate_warmup(args.recording, existing,
                           options=WarmupOptions(args.time_since_power_on, args.threshold_m, skip_flags(args)))
    fit.calibration.merge_into(args.output)
    if args.plots:
        fit.write_plots(args.plots)
    if not args.quiet:
        print(f"warm-up tau {fit.model.distance.tau_s:.0f} s, stable after {fit.model.stable_after_s:.0f} s "
              f"-> {args.output}")
    return 0
