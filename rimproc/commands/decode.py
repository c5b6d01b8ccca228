"""rimproc decode REC.h5 -o OUT.h5 -- decode four-tap raw data.

Writes a recording with /distance [m] (NaN where invalid: saturated or below
the amplitude threshold), /amplitude and /intensity (offset B) decoded from
/raw with the seed paper's eq. (1)-(2), keeping /raw, /camera and /truth.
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
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """Decode the recording frame block by frame block."""
    from rimproc.decode import DecodeParams, decode
    from rimproc.errors import input_error
    from rimproc.io import derive_recording, open_recording
    from rimproc.progress import progress_wanted

    if args.batch < 1:
        raise input_error(None, f"--batch must be at least 1, got {args.batch}")
    with open_recording(args.recording) as rec:
        if rec.raw is None:
            raise input_error(args.recording, "has no /raw taps to decode (depth-only recording)")
        params = DecodeParams(modulation_hz=rec.sensor.modulation_hz, min_amplitude=args.min_amplitude)
        def decode_block(start, blocks):
            out = decode(blocks["raw"], params)
            return {"distance": out.distance_m, "amplitude": out.amplitude, "intensity": out.offset}

        derive_recording(rec, args.output, decode_block, keep=() if args.no_raw else ("raw",),
                         batch=args.batch, progress=progress_wanted(args.quiet), desc="decode")
    return 0
