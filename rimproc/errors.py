"""Exceptions that the command line turns into exit codes.

:class:`InputError` means bad usage or bad input (exit code 2, one line on
stderr, no traceback); anything else escaping a command is an internal failure
(exit code 1).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["InputError", "input_error"]


class InputError(Exception):
    """Bad input or usage: reported as one line on stderr with exit code 2.

    The message should name the file (when there is one) and the problem.
    """


def input_error(path: str | Path | None, problem: str) -> InputError:
    """Build an :class:`InputError` whose message is ``"<path>: <problem>"``.

    Parameters
    ----------
    path : str or Path or None
        The offending file; ``None`` when the problem is not about a file.
    problem : str
        What is wrong, in one line.
    """
    problem = " ".join(str(problem).split())
    return InputError(f"{path}: {problem}" if path is not None else problem)
