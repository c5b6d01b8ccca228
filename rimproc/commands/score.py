"""rimproc score REC.h5 --tracks TRACKS_DIR -o SCORES.json | rimproc score --mot-gt GT.txt --mot-tracks TRACKS.txt -o SCORES.json

Score results against ground truth and write SCORES.json. With a recording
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
    parser.add_argument("--mot-gt", metavar="GT.txt", help="MOTChallenge ground-truth file")
    parser.add_argument("--mot-tracks", metavar="TRACKS.txt", help="MOTChallenge tracker file")
    parser.add_argument("-o", "--output", metavar="SCORES.json", required=True, help="scores file to write")


def run(args: argparse.Namespace) -> int:
    """Compute the scores and write SCORES.json (merged into an existing file's other sections)."""
    import json
    from pathlib import Path

    from rimproc.errors import input_error
    from rimproc.io import atomic_output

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
        if not args.tracks:
            raise input_error(None, "give --tracks TRACKS_DIR to score a recording's tracks")
        if not (Path(args.tracks) / "tracks.csv").exists():
            raise input_error(args.tracks, "has no tracks.csv (run 'rimproc track' first)")
        from rimproc.io import open_recording
        from rimproc.score.tracking import score_tracking

        with open_recording(args.recording) as rec:
            sections["tracking"] = score_tracking(rec, args.tracks)
    out = Path(args.output)
    scores = {}
    if out.exists():
        try:
            scores = json.loads(out.read_text())
        except (OSError, ValueError):
            raise input_error(out, "exists but is not a JSON scores file") from None
        if not isinstance(scores, dict):
            raise input_error(out, "exists but is not a JSON object")
    scores.update(sections)
    with atomic_output(out) as tmp:
        Path(tmp).write_text(json.dumps(scores, indent=2) + "\n")
    for name, sec in sections.items():
        print(f"{name}: " + ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in sec.items()))
    return 0
