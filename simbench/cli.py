"""simbench -- time-of-flight scene simulator and test bench.

Usage: simbench COMMAND [options]   (simbench COMMAND --help for each command)

Exit codes: 0 success, 2 bad usage or bad input (one line on stderr),
1 internal failure (for `bench`: a regression against the baseline).
"""

from __future__ import annotations

import sys

from rimproc.cli import build_parser, run_cli

#: name -> (module with add_arguments/run, one-line help); modules live in
#: simbench/commands/ and import heavy libraries inside ``run`` only.
COMMANDS: dict[str, tuple[str, str]] = {
    "sensor": ("simbench.commands.sensor", "plot a sensor preset's cyclic error, FPN, warm-up and precision"),
    "render": ("simbench.commands.render", "render a scene to raw four-tap data with ground truth"),
    "preview": ("simbench.commands.preview", "draw range and intensity frames of a recording with the true boxes"),
    "bench": ("simbench.commands.bench", "render a scene suite, process and score it, report and judge against a baseline"),
    "generate": ("simbench.commands.generate", "render a suite for many seeds into a dataset with truth and a manifest (resumable)"),
    "dataset-baselines": ("simbench.commands.dataset_baselines", "fit rim's and OpenCV's calibrations of every unit of a dataset and score them"),
    "score-dataset": ("simbench.commands.score_dataset", "score one calibration a camera unit of a dataset against the units' truth"),
}


def main(argv: list[str] | None = None) -> int:
    """Console-script entry point of ``simbench``."""
    return run_cli(argv, build_parser(COMMANDS, prog="simbench", description=__doc__))


if __name__ == "__main__":
    sys.exit(main())
