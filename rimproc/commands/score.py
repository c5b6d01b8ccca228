"""rimproc score REC.h5 (--tracks TRACKS_DIR | --calibration CAL.yaml) -o SCORES.json | rimproc score --mot-gt GT.txt --mot-tracks TRACKS.txt -o SCORES.json

Score results against ground truth and write SCORES.json. With a recording
and --calibration: every section the recording's truth and the calibration
allow -- "distance" (track line or wall: systematic error, FPN residual,
precision), "warmup" (stable-after time, drift residual), "geometry" (LED
field: intrinsics against the true camera, precision, significance, OpenCV
side by side); score on a recording not used for the fit. With a recording
and --tracks: the "tracking" section (MOTA, MOTP, IDF1 and ID switches with
motmetrics, HOTA with TrackEval, boxes matched at IoU >= 0.5 against the
recording's /truth/people/box_px, and the 3D RMSE of the tracks' body centres
against /truth/people/position_m over the matched frames). With --mot-gt and
--mot-tracks: the same box scores of two plain MOTChallenge files (no
recording). MOTP is the mean IoU of matched pairs (MOTChallenge convention).
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Command-line options of ``rimproc score``."""
    parser.add_argument("recording", metavar="REC.h5", nargs="?", help="recording with /truth")
    parser.add_argument("--tracks", metavar="TRACKS_DIR", help="output directory of 'rimproc track'")
    parser.add_argument("--calibration", metavar="CAL.yaml", help="calibration file to score on the recording")
    parser.add_argument("--mot-gt", metavar="GT.txt", help="MOTChallenge ground-truth file")
    parser.add_argument("--mot-tracks", metavar="TRACKS.txt", help="MOTChallenge tracker file")
    parser.add_argument("-o", "--output", metavar="SCORES.json", required=True, help="scores file to write")
    parser.add_argument("--quiet", action="store_true", help="no summary lines")


def run(args: argparse.Namespace) -> int:
    """Compute the scores and write SCORES.json (merged into an existing file's other sections)."""
    from pathlib import Path

    from rimproc.errors import input_error

    from rimproc.commands._outputs import refuse_overwriting_inputs

    refuse_overwriting_inputs(args.output, args.recording, args.calibration, args.mot_gt, args.mot_tracks,
                              args.tracks and Path(args.tracks) / "tracks.csv")
    sections: dict = {}
    if args.mot_gt or args.mot_tracks:
        if not (args.mot_gt and args.mot_tracks):
            raise input_error(None, "--mot-gt and --mot-tracks go together")
        if args.recording or args.tracks:
            raise input_error(None, "--mot-gt/--mot-tracks score files without a recording; drop REC.h5/--tracks")
        from rimproc.score.tracking import score_mot_files

        sections["tracking"] = score_mot_files(args.mot_gt, args.mot_tracks)
    else:
        if not args.recording:
            raise input_error(None, "give REC.h5 with --tracks, or --mot-gt and --mot-tracks")
        if not (args.tracks or args.calibration):
            raise input_error(None, "give --tracks TRACKS_DIR or --calibration CAL.yaml to score a recording")
        if args.tracks and not (Path(args.tracks) / "tracks.csv").exists():
            raise input_error(args.tracks, "has no tracks.csv (run 'rimproc track' first)")
        if args.tracks:
            from rimproc.score.tracking import score_tracking

            sections["tracking"] = score_tracking(args.recording, args.tracks)
        if args.calibration:
            from rimproc.score.calibration import score_calibration

            sections.update(score_calibration(args.recording, args.calibration))
    from rimproc.score.scores_file import write_scores

    write_scores(args.output, sections)
    for name, sec in sections.items() if not args.quiet else ():
        print(f"{name}: " + ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                                      for k, v in sec.items() if not isinstance(v, (dict, list))))
    return 0
