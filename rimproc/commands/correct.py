"""rimproc correct REC.h5 --calibration CAL.yaml -o OUT.h5 -- apply a distance calibration.

Writes a recording whose /distance is corrected, in this order: warm-up
transient (by time since power-on), cyclic error, per-pixel offset (FPN),
reflectivity term; /amplitude is kept and /intensity has its warm-up
transient removed; /camera and /truth are copied. Distances come from
/distance, or from decoding /raw. Time since power-on: ``--time-since-power-on``
(of the first frame), else the root attribute ``time_since_power_on_s``, else
/truth/time_since_power_on_s, else the sensor is taken as warmed up (no warm-up
step).
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``rimproc correct``."""
    parser.add_argument("recording", help="input recording (/raw or /distance)")
    parser.add_argument("--calibration", required=True, help="calibration YAML with distance and/or warmup")
    parser.add_argument("-o", "--output", required=True, help="output recording (written atomically)")
    parser.add_argument("--time-since-power-on", type=float, default=None,
                        help="time since power-on of the first frame [s]")
    parser.add_argument("--keep-raw", action="store_true", help="copy /raw into the output")
    parser.add_argument("--batch", type=int, default=64, help="frames corrected at a time (default 64)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """Correct the recording block by block."""
    from rimproc.calib.trackline import frames_from_blocks
    from rimproc.correct import correct_distance, correct_intensity, load_correction, time_since_power_on_s
    from rimproc.errors import input_error
    from rimproc.io import derive_recording, open_recording
    from rimproc.progress import progress_wanted

    if args.batch < 1:
        raise input_error(None, f"--batch must be at least 1, got {args.batch}")
    with open_recording(args.recording) as rec:
        if "corrected_with" in rec.attrs:
            raise input_error(args.recording, f"is already corrected (with {rec.attrs['corrected_with']}); "
                                              f"correct the original recording")
        tables = load_correction(args.calibration, (rec.height, rec.width))
        t_on = time_since_power_on_s(rec, args.time_since_power_on)

        def block(start, blocks):
            n = next(iter(blocks.values())).shape[0]
            dist, amp, inten = frames_from_blocks(blocks, rec.sensor.modulation_hz)
            t = t_on[start:start + n] if t_on is not None else None
            out = {"distance": correct_distance(dist, amp, t, tables)}
            if amp is not None:
                out["amplitude"] = amp
            if inten is not None:
                out["intensity"] = correct_intensity(inten, t, tables)
            return out

        derive_recording(rec, args.output, block, keep=("raw",) if args.keep_raw else (), batch=args.batch,
                         attrs={"corrected_with": str(args.calibration)},
                         progress=progress_wanted(args.quiet), desc="correct")
    return 0
