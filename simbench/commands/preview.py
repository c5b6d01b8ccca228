"""simbench preview REC.h5 -o OUT.png|OUT.gif -- look at a recording: range and intensity with the true boxes.

Uses /distance (else decodes /raw) and /intensity (else /amplitude, as a
depth-only import has it, else the decoded offset) and draws, for a
few frames spread over the recording (PNG) or for every frame (GIF, at most
--max-frames), the radial distance and the intensity (offset B) side by side,
with the people's true boxes (truth/people/box_px) and the LEDs' true
projected centres (truth/targets/center_px) on top when the recording has
them. The distance colours span 0 to the unambiguous range, or the data's
1st to 99th percentile when the modulation frequency is unknown.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``simbench preview``."""
    parser.add_argument("recording", help="recording (HDF5)")
    parser.add_argument("-o", "--output", required=True, help="OUT.png (a few frames) or OUT.gif (animation)")
    parser.add_argument("--max-frames", type=int, default=None,
                        help="frames shown (default 4 for PNG, 60 for GIF), spread evenly")
    parser.add_argument("--quiet", action="store_true", help="no summary line")


def run(args: argparse.Namespace) -> int:
    """Draw the preview."""
    from pathlib import Path

    from rimproc.errors import input_error
    from rimproc.io import open_recording
    from simbench.preview import write_preview

    out = Path(args.output)
    if out.suffix.lower() not in (".png", ".gif"):
        raise input_error(out, "output must end in .png or .gif")
    if args.max_frames is not None and args.max_frames < 1:
        raise input_error(None, f"--max-frames must be at least 1, got {args.max_frames}")
    from rimproc.commands._outputs import refuse_overwriting_inputs

    refuse_overwriting_inputs(out, args.recording)
    with open_recording(args.recording) as rec:
        write_preview(rec, out, args.max_frames)
    if not args.quiet:
        print(f"wrote {out}")
    return 0
