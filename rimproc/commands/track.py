"""rimproc track REC.h5 [--calibration CAL.yaml] [--method condensation|threshold] -o TRACKS_DIR

Detect and track people in a range recording: background subtraction (per-pixel
mean and variance), the threshold filter with range-continuous clusters, and
the Condensation particle filter on kernel-weighted reduced range histograms
(Bhattacharyya likelihood), one particle set per person. Writes TRACKS_DIR
whole (built beside it, then swapped in; a failure leaves nothing):
tracks.csv (MOTChallenge: frame,id,bb_left,bb_top,bb_w,bb_h,conf,x,y,z; frames
1-based; x, y, z the body centre in metres, world frame when the recording has
/meta/camera_pose), trajectories_3d.csv, params.json and, unless --no-plots,
trajectories.png and overlay.gif. CAL.yaml gives the intrinsics and
distortion and, when it has them, the distance and warmup sections, which
correct every frame first as ``rimproc correct`` does (a recording already
corrected is refused then); a calibration for another image size or sensor is
refused. A background model needs at least two frames.
"""

from __future__ import annotations

import argparse

from rimproc.commands._flags import add_keep_flags


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Command-line options of ``rimproc track``."""
    parser.add_argument("recording", metavar="REC.h5", help="recording with /distance or /raw")
    parser.add_argument("-o", "--output", metavar="TRACKS_DIR", required=True, help="output directory")
    parser.add_argument("--calibration", metavar="CAL.yaml",
                        help="calibrated intrinsics and distortion (default: the recording's /camera); "
                             "its distance and warmup sections, when present, correct every frame first")
    parser.add_argument("--method", choices=("condensation", "threshold"), default="condensation",
                        help="tracker (default: condensation)")
    parser.add_argument("--particles", type=int, default=1028, help="particles per person (default 1028)")
    parser.add_argument("--background-frames", type=int, metavar="N",
                        help="background from the first N frames (an empty scene) instead of the whole sequence")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the particle filter (default 0)")
    parser.add_argument("--no-plots", action="store_true", help="skip trajectories.png and overlay.gif")
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no summary line")
    add_keep_flags(parser, track=True)


def run(args: argparse.Namespace) -> int:
    """Run the tracker and write TRACKS_DIR."""
    from rimproc.commands._outputs import refuse_overwriting_inputs
    from rimproc.progress import progress_wanted
    from rimproc.commands._flags import skip_flags
    from rimproc.stages.track import TrackParams, track_recording, write_tracks

    refuse_overwriting_inputs(args.output, args.recording, args.calibration, replaces_folder=True)
    progress = None
    if progress_wanted(args.quiet):
        from tqdm import tqdm

        progress = lambda it: tqdm(it, desc="track", unit="frame")  # noqa: E731
    tracks = track_recording(args.recording, args.calibration,
                             TrackParams(args.method, args.particles, args.background_frames, args.seed,
                                         skip_flags=skip_flags(args, track=True)),
                             progress=progress)
    out = write_tracks(tracks, args.output, plots=not args.no_plots)
    if not args.quiet:
        print(f"{tracks.summary()} -> {out}")
    return 0
