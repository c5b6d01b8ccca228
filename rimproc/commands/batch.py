"""rimproc batch INPUTS... --pipeline PIPE.yaml -o OUT_DIR [--workers N | --scheduler ADDR] -- process many inputs.

PIPE.yaml lists the stages in order (import, decode, correct, calibrate
distance|warmup|geometry, track, score), each with the options of the rimproc
command of that name, underscores for dashes (true switches a flag on;
plots: true puts a calibration's figures into the input's folder):

    stages:
      - import: {kind: rosbag, distance_topic: /tof/depth}
      - track: {method: condensation}

An unknown stage or option, a wrong type, a missing file or a stage whose
inputs no earlier stage makes is refused in one line before anything runs.

Each input gets its own folder OUT_DIR/<name>, which appears only when all its
stages succeeded (built in a hidden temporary folder, stamp.json written last,
then renamed). OUT_DIR/summary.json gives every input's status: ok, or error
with its one-line reason; a bad input never stops the others. A rerun skips
inputs whose stamp matches the input's and the pipeline's SHA-256 and removes
what an interrupted run left, so a killed batch can simply be started again.
Local worker processes by default; --scheduler runs on a Dask cluster (the
output folder must be shared with its workers). Exit 0 when every input is ok,
2 when some failed on bad input, 1 when a stage failed internally.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``rimproc batch``."""
    parser.add_argument("inputs", nargs="+", help="input recordings, bags, MKV files, image folders or NumPy files")
    parser.add_argument("--pipeline", required=True, metavar="PIPE.yaml", help="stages and their options")
    parser.add_argument("-o", "--output", required=True, metavar="OUT_DIR", help="output folder (one folder an input)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, help="local worker processes (default: one a CPU)")
    where.add_argument("--scheduler", default=None, metavar="ADDR", help="Dask scheduler address, e.g. tcp://host:8786")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """Run the batch and report: one line per failed input, then the counts."""
    import sys

    from rimproc.batch import SUMMARY, run_batch
    from rimproc.commands._outputs import refuse_overwriting_inputs

    refuse_overwriting_inputs(args.output, args.pipeline, *args.inputs)
    summary = run_batch(args.inputs, args.pipeline, args.output, workers=args.workers, scheduler=args.scheduler,
                        quiet=args.quiet)
    failed = [r for r in summary["inputs"] if r["status"] != "ok"]
    for r in failed:
        print(f"failed: {r['error']}", file=sys.stderr)
    c = summary["counts"]
    print(f"batch: {c['ok']} of {c['inputs']} inputs ok ({c['resumed']} already done), {c['error']} failed; "
          f"see {args.output}/{SUMMARY}")
    if not failed:
        return 0
    return 1 if any(r.get("exit_code") == 1 for r in failed) else 2
