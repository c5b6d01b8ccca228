"""The ``--keep-flags`` option of the commands that read distances (correct, track, calibrate)."""

from __future__ import annotations

import argparse

KEEP_FLAGS_HELP = ("use pixels that /flags marks (default: pixels flagged saturated, low_amplitude, "
                   "tap_inconsistent or invalid are left out; near_wrap is kept). Alone: keep every flagged "
                   "pixel; with a comma-separated list of flag names: keep only those")
TRACK_KEEP_FLAGS_HELP = ("use pixels that /flags marks (default: pixels flagged saturated, low_amplitude or "
                         "invalid are left out; tap_inconsistent, the moving edges, and near_wrap are kept). Alone: "
                         "keep every flagged pixel; with a comma-separated list of flag names: keep only those")


def add_keep_flags(parser: argparse.ArgumentParser, track: bool = False) -> None:
    """Add ``--keep-flags [NAMES]`` (``track``: the tracker's default)."""
    parser.add_argument("--keep-flags", nargs="?", const="all", default=None, metavar="NAMES",
                        help=TRACK_KEEP_FLAGS_HELP if track else KEEP_FLAGS_HELP)


def skip_flags(args: argparse.Namespace, track: bool = False) -> int:
    """The bits to skip that ``--keep-flags`` leaves (InputError for an unknown flag name)."""
    from rimproc.errors import input_error
    from rimproc.flags import DEFAULT_SKIP, TRACK_DEFAULT_SKIP, skip_bits

    try:
        return skip_bits(getattr(args, "keep_flags", None), TRACK_DEFAULT_SKIP if track else DEFAULT_SKIP)
    except ValueError as exc:
        raise input_error(None, f"--keep-flags: {exc}") from None
