"""simbench dataset-baselines DIR -o CALS_ROOT [--workers N | --scheduler ADDR | --jobs N]

Fit the baseline calibrations of every camera unit of a dataset made by
`simbench generate --units` on its fit recordings: rim's geometric
self-calibration of the LED field with equal and with variance-component image
weights, rim's checkerboard calibration, OpenCV's calibrateCameraExtended on
the same detections (as OpenCV FileStorage files), each rim file with the
unit's distance and warm-up model. Writes CALS_ROOT/<method>/<unit>.yaml,
scores each method with `simbench score-dataset` into
CALS_ROOT/<method>.scores.json and puts the table of median and worst errors
under "Baselines" in DIR/README.md. --resume keeps the units already fitted
into CALS_ROOT (a rerun after a kill). Exit 1 when a unit's fit failed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from simbench.commands._executor import add_executor_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", type=Path, metavar="DIR", help="dataset folder of simbench generate --units")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="CALS_ROOT",
                   help="folder for one calibration folder a method")
    add_executor_arguments(p)
    p.add_argument("--resume", action="store_true",
                   help="keep the calibrations of units whose files are all in CALS_ROOT already (a rerun)")
    p.add_argument("--methods", metavar="M1,M2", help="only these methods (default all: "
                   "rim_ledfield_equal, rim_ledfield_components, opencv_ledfield, rim_checkerboard, opencv_checkerboard)")
    p.add_argument("--no-distance", action="store_true", help="camera models only (no distance and warm-up fits)")
    p.add_argument("--quiet", action="store_true", help="no summary")


def run(args: argparse.Namespace) -> int:
    from rimproc.score.scores_file import write_scores
    from simbench.commands._executor import executor_from_args
    from simbench.dataset_baselines import METHODS, baseline_table, calibrate_baselines
    from simbench.dataset_card import write_baselines
    from simbench.dataset_score import score_dataset

    from rimproc.errors import input_error

    methods = METHODS if args.methods is None else tuple(m.strip() for m in args.methods.split(","))
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise input_error(None, f"--methods: unknown method(s) {', '.join(bad)} (methods: {', '.join(METHODS)})")
    fits = calibrate_baselines(args.dataset, args.output, executor_from_args(args), resume=args.resume,
                               methods=methods, distance=not args.no_distance)
    failed = [f"{k.split('/', 1)[1]}: {v['error']}" for k, v in sorted(fits.items()) if "error" in v]
    failed += [f"{k.split('/', 1)[1]} {m}: {r['error']}" for k, v in sorted(fits.items()) if "error" not in v
               for m, r in v.items() if isinstance(r, dict)]
    scores = {}
    for method in METHODS:             # every method fitted into CALS_ROOT so far, this run's or before
        folder = args.output / method
        if folder.is_dir():
            scores[method] = score_dataset(args.dataset, folder)
            write_scores(args.output / f"{method}.scores.json", scores[method])
    table = baseline_table(scores)
    opts = "".join([f" --methods {','.join(methods)}" if args.methods else "",
                    " --no-distance" if args.no_distance else ""])
    cmd = (f"    simbench dataset-baselines DIR -o CALS_ROOT{opts}\n"
           f"    simbench score-dataset DIR --calibrations CALS_ROOT/<method> -o SCORES.json\n\n")
    write_baselines(args.dataset, table, cmd)
    for line in failed:
        print(f"FAILED {line}", file=sys.stderr)
    if not args.quiet:
        print(table)
    return 1 if failed else 0
