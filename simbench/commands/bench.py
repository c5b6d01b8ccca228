"""simbench bench [SUITE.yaml] -o REPORT_DIR [--seeds N] [--baseline FILE] [--update-baseline] [--workers N | --scheduler ADDR]
   simbench bench --compare A/results.json B/results.json

Render the suite's scenes (cached by scene content, seed, frames and code
version), run the rimproc stages each scene names (decode; distance, warm-up and
geometry calibration scored on held-out data; tracking with both methods),
score against ground truth, write REPORT_DIR/results.json and a self-contained
REPORT_DIR/report.html, and compare with the baseline.

--seeds N runs every scene at N seeds (seed, seed + 1, ...; --seed-offset K
shifts them all). results.json then holds each metric's values over the seeds,
their median, worst value and a bootstrap 95 % interval of the median, and the
baseline their distributions. A metric regresses when it is worse than the
baseline by more than its tolerance under a one-sided test at level 0.05
(Wilcoxon signed-rank paired by seed when the seeds are the same,
Mann-Whitney U otherwise; medians against the tolerance with one seed).
--compare A B judges run B against run A the same way (A is the reference)
and prints the regressions and improvements with their test statistics.

Exit 0 when no metric regresses against the baseline, 1 listing
every regression (or failed stage), 2 on bad input. By default the task graph
runs on local processes (--jobs);
--workers N starts a dask.distributed LocalCluster, --scheduler ADDR uses a
running Dask cluster.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rimproc.errors import input_error
from simbench.commands._executor import add_executor_arguments, executor_from_args


def default_suite() -> Path:
    """The default suite: scenes/suite.yaml of the source tree (or of the working directory)."""
    here = Path(__file__).resolve().parents[2] / "scenes" / "suite.yaml"
    return here if here.is_file() else Path("scenes/suite.yaml")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("suite", nargs="?", type=Path, help="suite YAML (default: scenes/suite.yaml)")
    p.add_argument("-o", "--output", type=Path, metavar="REPORT_DIR",
                   help="directory for results.json, report.html and the stages' outputs (required unless --compare)")
    p.add_argument("--seeds", type=int, metavar="N", help="run every scene at N seeds (default: the suite's)")
    p.add_argument("--seed-offset", type=int, default=0, metavar="K",
                   help="add K to every seed (a rerun at other seeds; default 0)")
    p.add_argument("--compare", nargs=2, type=Path, metavar=("A_RESULTS", "B_RESULTS"),
                   help="compare two results.json files (B against A as its baseline) and exit: "
                        "1 when B regresses")
    p.add_argument("--baseline", type=Path, metavar="FILE",
                   help="baseline to compare with (default: baseline.json beside the suite, if it is that suite's)")
    p.add_argument("--update-baseline", action="store_true",
                   help="write a new baseline from this run (atomically) instead of judging against it")
    add_executor_arguments(p)
    p.add_argument("--cache-dir", type=Path, metavar="DIR",
                   help="render cache (default: $SIMBENCH_CACHE or ~/.cache/simbench)")
    p.add_argument("--no-report", action="store_true", help="skip report.html")
    p.add_argument("--quiet", action="store_true", help="no progress output")


def run_compare(a: Path, b: Path) -> int:
    """Print B's regressions and improvements against A; 1 on a regression."""
    from simbench.bench.baseline import compare_results, read_results
    from simbench.bench.stats import VERDICT_LEVEL

    comps = compare_results(read_results(b), read_results(a))
    regs = [c for c in comps if c.kind == "regression"]
    gains = [c for c in comps if c.kind == "improvement"]
    print(f"{b} against {a}: {len(comps)} metrics, one-sided tests at level {VERDICT_LEVEL:g}")
    for c in regs:
        print(f"REGRESSION {c}")
    for c in gains:
        print(f"IMPROVEMENT {c}")
    print(f"verdict: {'FAIL' if regs else 'PASS'} ({len(regs)} regression(s), {len(gains)} improvement(s), "
          f"{len(comps) - len(regs) - len(gains)} unchanged)")
    return 1 if regs else 0


def run(args: argparse.Namespace) -> int:
    from simbench.bench import run_bench
    from simbench.bench.baseline import baseline_for_suite
    from simbench.bench.report import summary_table

    if args.compare:
        return run_compare(*args.compare)
    if args.output is None:
        raise input_error(None, "-o REPORT_DIR is required (unless --compare)")
    if args.seeds is not None and args.seeds < 1:
        raise input_error(None, f"--seeds must be >= 1, got {args.seeds}")
    suite = args.suite or default_suite()
    if not suite.is_file():
        raise input_error(suite, "no such suite file")
    from rimproc.commands._outputs import refuse_overwriting_inputs

    refuse_overwriting_inputs(args.output, suite, args.baseline if not args.update_baseline else None)
    executor = executor_from_args(args)
    baseline = baseline_for_suite(suite, args.baseline)
    if args.update_baseline and baseline is None:
        baseline = suite.parent / "baseline.json"

    progress = None
    if not args.quiet:
        def progress(key: str, result: dict) -> None:
            extra = " (cached)" if result.get("cached") else ""
            reason = f": {result['reason']}" if result.get("reason") else ""
            print(f"  {key:<50s} {result['status']}{extra}{reason}", file=sys.stderr, flush=True)

    run_ = run_bench(suite, args.output, baseline_path=baseline, update_baseline=args.update_baseline,
                     executor=executor, cache_dir=args.cache_dir,
                     report=not args.no_report, progress=progress, seeds=args.seeds,
                     seed_offset=args.seed_offset)
    print(summary_table(run_.results))
    failures = run_.run_info["failures"]
    print(f"\nresults: {run_.results_path}")
    if run_.report_path:
        print(f"report:  {run_.report_path}")
    print(f"wall time: {run_.wall_s:.1f} s")
    if run_.baseline_path:
        print(f"baseline written: {run_.baseline_path}")
    elif baseline is None:
        print("no baseline to compare with")
    for f in failures:
        print(f"FAILED stage {f}")
    for r in run_.regressions:
        print(f"REGRESSION {r}")
    if failures or run_.regressions:
        print(f"verdict: FAIL ({len(run_.regressions)} regression(s), {len(failures)} failed stage(s))")
        if run_.regressions and not failures:
            print(f"(to accept these results as the new baseline: simbench bench {suite} -o DIR "
                  f"--baseline {baseline} --update-baseline)")
        return 1
    print("verdict: PASS" + ("" if baseline else " (no baseline)"))
    return 0
