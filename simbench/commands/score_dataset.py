"""simbench score-dataset DIR --calibrations CALS_DIR -o SCORES.json

Score one calibration a camera unit of a dataset made by `simbench generate
--units` against the units' truth (DIR/truth/<unit>.yaml). CALS_DIR holds
<unit>.yaml (.yml, .json or .xml) a unit, e.g. unit0003.yaml, in rim's
CAL.yaml, OpenCV FileStorage (camera_matrix, distortion_coefficients) or ROS
camera_info form. Every file is scored on its camera model (signed relative
focal-length errors fx_error_rel and fy_error_rel, principal point, distortion,
reprojection of the true rays of a pixel grid, error / sigma where the file
gives sigmas); a rim file with a distance section also on the unit's held-out
track line and wall (corrected distance RMS, FPN residual, mm). SCORES.json:
{"units": {"<unit>": {...}}, "aggregate": {"<key>": {median, worst, n}}}.
A unit without a file is listed as missing; a file that cannot be read is
reported on stderr (one line) and the other units are still scored; exit 2
then, else 0.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", type=Path, metavar="DIR", help="dataset folder of simbench generate --units")
    p.add_argument("--calibrations", type=Path, required=True, metavar="CALS_DIR",
                   help="folder with one calibration a unit, named after the unit (unit0000.yaml, ...)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="SCORES.json")
    p.add_argument("--quiet", action="store_true", help="no summary line")


def run(args: argparse.Namespace) -> int:
    import sys

    from rimproc.commands._outputs import refuse_overwriting_inputs
    from rimproc.score.scores_file import write_scores
    from simbench.dataset_score import score_dataset

    refuse_overwriting_inputs(args.output, args.dataset / "manifest.json")
    scores = score_dataset(args.dataset, args.calibrations)
    write_scores(args.output, scores)
    agg = scores["aggregate"]
    for label, u in scores["units"].items():
        if "error" in u:
            print(u["error"], file=sys.stderr)
    if not args.quiet:
        fx = agg.get("fx_error_rel")
        focal = (f"; fx error median {100 * fx['median']:+.3f} %, worst {100 * fx['worst']:+.3f} %"
                 if fx else "")
        print(f"{agg['scored']} of {agg['units']} units scored ({len(agg['missing'])} missing, "
              f"{len(agg['failed'])} unreadable){focal}; wrote {args.output}")
    return 2 if agg["failed"] else 0
