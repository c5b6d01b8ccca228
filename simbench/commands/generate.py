"""simbench generate SUITE.yaml --seeds A-B [--units U1-U2] -o DATASET_DIR [--workers N | --scheduler ADDR]

Render every scene of the suite for every seed (recordings with ground truth)
into DATASET_DIR, with DATASET_DIR/manifest.json listing scene, seed, sha256,
size and software version of each. Resumable: a rerun verifies what is done
(checksum and the scene, seed, frames and code it was made from) and renders
only the rest. By default on local processes (--jobs); --workers N starts a
dask.distributed LocalCluster, --scheduler ADDR uses a running Dask cluster.
--units U1-U2 renders every scene for every camera unit too (simbench.units:
each unit its own intrinsics, distortion, cyclic error, fixed pattern, warm-up
and reflectivity bias), into DATASET_DIR/unitNNNN/, with each unit's truth as
a CAL.yaml in DATASET_DIR/truth/ and a dataset card in DATASET_DIR/README.md.
Exit 0 when every item is done, 1 when some failed (the others are kept).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from simbench.commands._executor import add_executor_arguments



def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("suite", type=Path, help="suite YAML whose scenes are rendered")
    p.add_argument("--seeds", required=True, metavar="A-B", help="seeds: A-B, N, or a comma list of those")
    p.add_argument("--units", metavar="U1-U2", help="camera units: U1-U2, N, or a comma list of those")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="DATASET_DIR")
    add_executor_arguments(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from simbench.commands._executor import executor_from_args
    from simbench.generate import generate_dataset, parse_seeds

    from rimproc.commands._outputs import refuse_overwriting_inputs

    refuse_overwriting_inputs(args.output, args.suite)
    seeds = parse_seeds(args.seeds)
    units = parse_seeds(args.units, "--units") if args.units is not None else None
    executor = executor_from_args(args)
    bar = None
    progress = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        from simbench.bench.suite import load_suite
        from simbench.generate import plan_items

        bar = tqdm(total=len(plan_items(load_suite(args.suite), seeds, units)), unit="rec", file=sys.stderr)

        def progress(key: str, result: dict) -> None:
            bar.set_postfix_str(f"{key.split('/', 1)[1]} {result['status']}", refresh=False)
            bar.update(1)
    try:
        res = generate_dataset(args.suite, seeds, args.output, executor, progress, units=units)
    finally:
        if bar is not None:
            bar.close()
    print(f"{res.done} rendered, {res.skipped} already done and verified, {len(res.failed)} failed")
    for f in res.failed:
        print(f"FAILED {f}", file=sys.stderr)
    print(f"manifest: {res.manifest_path}")
    return 1 if res.failed else 0
