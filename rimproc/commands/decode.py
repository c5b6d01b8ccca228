"""rimproc decode REC.h5 -o OUT.h5 -- decode four-tap raw data.

Writes a recording with /distance [m] (NaN where invalid: saturated or below
the amplitude threshold), /amplitude and /intensity (offset B) decoded from
/raw with the seed paper's eq. (1)-(2), keeping /raw, /camera, /meta and /truth.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``rimproc decode``."""
    parser.add_argument("recording", help="input recording with /raw taps")
    parser.add_argument("-o", "--output", required=True, help="output recording (written atomically)")
    parser.add_argument("--min-amplitude", type=float, default=5.0,
                        help="pixels with amplitude below this [DN] are invalid (default 5)")
    parser.add_argument("--no-raw", action="store_true", help="do not copy /raw into the output")
    parser.add_argument("--batch", type=int, default=64, help="frames decoded at a time (default 64)")
    parser.add_argument("--created", metavar="ISO", help="the output's 'created' attribute (default: the input's, so reruns give the same bytes)")
    parser.add_argument("--noise-from-recording", action="store_true",
                        help="scale the flags' noise model per pixel by the recording's own tap residuals "
                             "(noise the model leaves out, e.g. an SR-3000 under ambient light; still camera)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no summary line")


def run(args: argparse.Namespace) -> int:
    """Decode the recording."""
    from rimproc.commands._outputs import refuse_overwriting_inputs
    from rimproc.progress import progress_wanted
    from rimproc.stages.decode import DecodeOptions, decode_recording

    refuse_overwriting_inputs(args.output, args.recording)
    out = decode_recording(args.recording, args.output,
                           options=DecodeOptions(args.min_amplitude, not args.no_raw, args.batch,
                                                 noise_from_recording=args.noise_from_recording),
                           created=args.created, progress=progress_wanted(args.quiet))
    if not args.quiet:
        print(f"wrote {out}")
    return 0
