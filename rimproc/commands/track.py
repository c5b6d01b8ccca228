"""rimproc track REC.h5 [--calibration CAL.yaml] [--method condensation|threshold] -o TRACKS_DIR

Detect and track people in a range recording: background subtraction (per-pixel
mean and variance), the threshold filter with range-continuous clusters, and
the Condensation particle filter on kernel-weighted reduced range histograms
(Bhattacharyya likelihood), one particle set per person. Writes to TRACKS_DIR:
tracks.csv (MOTChallenge: frame,id,bb_left,bb_top,bb_w,bb_h,conf,x,y,z; frames
1-based; x, y, z the body centre in metres, world frame when the camera pose
is known), trajectories_3d.csv, trajectories.png, overlay.gif and params.json.
CAL.yaml gives the intrinsics and distortion and, when it has them, the
distance and warmup sections, which correct every frame first as
``rimproc correct`` does (a recording already corrected is refused then).
"""

from __future__ import annotations

import argparse
from pathlib import Path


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
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """Run the tracker and write TRACKS_DIR."""
    import sys
    from dataclasses import replace

    import numpy as np

    from rimproc.errors import input_error
    from rimproc.io import open_recording
    from rimproc.track.condensation import CondensationParams
    from rimproc.track.multi import TrackerParams
    from rimproc.track.runner import read_distance, track_recording, write_tracks

    if args.particles < 1:
        raise input_error(None, f"--particles must be >= 1, got {args.particles}")
    intr = dist = None
    cal = None
    if args.calibration:
        from rimproc.calibfile import read_calibration
        from rimproc.model import Distortion, Intrinsics

        cal = read_calibration(args.calibration)
        if "intrinsics" not in cal.data and not any(cal.data.get(k) for k in ("distance", "warmup")):
            raise input_error(args.calibration, "has no intrinsics, distance or warmup section")
    if cal is not None and "intrinsics" in cal.data:
        try:
            intr = Intrinsics.from_mapping(cal.data["intrinsics"])
            dist = Distortion.from_mapping(cal.data.get("distortion") or {})
        except (KeyError, TypeError, ValueError) as exc:
            raise input_error(args.calibration, f"bad intrinsics or distortion: {exc}") from None
    params = TrackerParams(method=args.method,
                           condensation=replace(CondensationParams(), particles=args.particles))
    out = Path(args.output)
    with open_recording(args.recording) as rec:
        if rec.num_frames == 0:
            raise input_error(rec.path, "has no frames")
        correction = None
        if cal is not None and any(cal.data.get(k) for k in ("distance", "warmup")):
            from rimproc.correct import load_correction, time_since_power_on_s

            if "corrected_with" in rec.attrs:
                raise input_error(rec.path, f"is already corrected (with {rec.attrs['corrected_with']}); "
                                            f"track it with a calibration without distance and warmup sections")
            correction = (load_correction(args.calibration, (rec.height, rec.width)), time_since_power_on_s(rec))
        progress = None
        if not args.quiet and sys.stderr.isatty():
            from tqdm import tqdm

            progress = lambda it: tqdm(it, total=rec.num_frames, desc="track", unit="frame")  # noqa: E731
        rows, _ = track_recording(rec, params, np.random.default_rng(args.seed), intr, dist,
                                  background_frames=args.background_frames, progress=progress,
                                  correction=correction)
        write_tracks(rows, out, params)
        if not args.no_plots:
            from rimproc.plots_tracking import overlay_gif, plot_trajectories

            truth = None
            truth_boxes = None
            if rec.has_truth and "people" in rec.truth:
                ids = rec.read("truth/people/ids")
                pos = rec.read("truth/people/position_m")
                truth = {int(i): pos[:, k] for k, i in enumerate(ids)}
                truth_boxes = rec.read("truth/people/box_px")
            if rows and rows[0].frame_name != "world":
                truth = None
            plot_trajectories(rows, out / "trajectories.png", truth, title=f"{rec.path.name}: {args.method}")
            fps = min(max(float(rec.sensor.frame_rate_hz or 5.0), 1.0), 25.0)
            overlay_gif(read_distance(rec, correction=correction), rows, out / "overlay.gif", truth_boxes, fps=fps)
    if not args.quiet:
        print(f"{len({r.id for r in rows})} tracks, {len(rows)} boxes -> {out}")
    return 0
