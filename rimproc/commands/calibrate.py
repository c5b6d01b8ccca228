"""rimproc calibrate KIND ... -- calibrate a range camera (distance, warmup, geometry).

Each kind reads its recording(s) and writes (or updates) the sections of a
calibration file (YAML plus an .npz sidecar); run ``rimproc calibrate KIND --help``.
"""

from __future__ import annotations

import argparse
import importlib

#: kind -> (module with add_arguments/run, one-line help).
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "distance": ("rimproc.commands.calibrate_distance",
                 "cyclic-error model, FPN map and reflectivity term from a track line (and a wall)"),
    "warmup": ("rimproc.commands.calibrate_warmup",
               "warm-up drift model (offset + exponential) from a static recording from power-on"),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """One sub-parser per calibration kind."""
    sub = parser.add_subparsers(dest="calibration", metavar="KIND", parser_class=type(parser))
    sub.required = True
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=help_text, description=module.__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        p.set_defaults(_calibrate_run=module.run)


def run(args: argparse.Namespace) -> int:
    """Run the chosen calibration."""
    return int(args._calibrate_run(args) or 0)
