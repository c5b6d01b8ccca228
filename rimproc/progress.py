"""Progress bars: tqdm on stderr when it is a terminal, nothing when it is not or with ``--quiet``."""

from __future__ import annotations

import sys

__all__ = ["progress_wanted", "progress_bar"]


def progress_wanted(quiet: bool = False) -> bool:
    """Whether to draw a progress bar: not ``quiet`` and stderr is a terminal."""
    return not quiet and sys.stderr.isatty()


def progress_bar(iterable=None, *, total: int | None = None, desc: str | None = None, unit: str = "frame",
                 quiet: bool = False, leave: bool = True):
    """A tqdm bar over ``iterable`` (or, without one, advanced by ``update``).

    It draws nothing unless :func:`progress_wanted`; a disabled bar still
    iterates, updates and closes, so callers need no second code path.
    """
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, unit=unit, leave=leave, disable=not progress_wanted(quiet))
