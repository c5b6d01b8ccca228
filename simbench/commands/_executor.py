"""Where a command runs its tasks: the ``--workers`` / ``--scheduler`` / ``--jobs`` options and their executor."""

from __future__ import annotations

import argparse

from rimproc.errors import input_error


def add_executor_arguments(p: argparse.ArgumentParser) -> None:
    """Add the mutually exclusive ``--workers N``, ``--scheduler ADDR`` and ``--jobs N``."""
    grp = p.add_mutually_exclusive_group()
    grp.add_argument("--workers", type=int, metavar="N", help="start a Dask LocalCluster of N worker processes")
    grp.add_argument("--scheduler", metavar="ADDR", help="run on the Dask scheduler at ADDR (tcp://host:port)")
    grp.add_argument("--jobs", type=int, metavar="N",
                     help="local worker processes (default: CPU count; 0 runs everything in this process)")


def executor_from_args(args: argparse.Namespace):
    """The executor of ``--workers N`` (Dask LocalCluster), ``--scheduler ADDR``, ``--jobs N`` (0: in process)."""
    from rimproc.executor import Executor

    for opt in ("workers", "jobs"):
        v = getattr(args, opt)
        if v is not None and v < (1 if opt == "workers" else 0):
            raise input_error(None, f"--{opt} must be >= {1 if opt == 'workers' else 0}, got {v}")
    if args.workers or args.scheduler:
        return Executor("dask", args.workers, args.scheduler)
    if args.jobs == 0:
        return Executor("serial")
    return Executor("processes", args.jobs)
