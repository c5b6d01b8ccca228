"""The ``--keep-flags`` option of the commands that read distances (correct, track, calibrate)."""

from __future__ import annotations

import argparse

KEEP_FLAGS_HELP = ("use pixels that /flags marks (default: pixels flagged saturated, low_amplitude, "
                   "tap_inconsistent or invalid are left out; near_wrap is kept). Alone: keep every flagged "
                   "pixel; with a comma-separated list of flag names: keep only those")


def add_keep_flags(parser: argparse.ArgumentParser) -> None:
    """Add ``--keep-flags [NAMES]``."""
    parser.add_argument("--keep-flags", nargs="?", const="all", default=None, metavar="NAMES", help=KEEP_FLAGS_HELP)


def skip_flags(args: argparse.Namespace) -> int:
    """The bits to skip that ``--keep-flags`` leaves (InputError for an unknown flag name)."""
    from rimproc.errors import input_error
    from rimproc.flags import DEFAULT_SKIP, FLAG_BITS

    keep = getattr(args, "keep_flags", None)
    if keep is None:
        return DEFAULT_SKIP
    if keep == "all":
        return 0
    names = [n.strip() for n in keep.split(",") if n.strip()]
    unknown = [n for n in names if n not in FLAG_BITS]
    if unknown:
        raise input_error(None, f"--keep-flags: unknown flag {unknown[0]!r} (flags: {', '.join(FLAG_BITS)})")
    bits = 0
    for n in names:
        bits |= FLAG_BITS[n]
    return DEFAULT_SKIP & ~bits
