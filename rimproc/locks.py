"""Advisory file locks (``flock``): released by the operating system when their process dies, even by SIGKILL.

* :func:`exclusive_folder` -- one run at a time on an output folder
  (``rimproc batch``, ``simbench generate``): a second run is refused at once.
* :func:`file_lock` -- a read-modify-write of one file (a calibration YAML that
  several stages update): the second writer waits for the first.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from rimproc.errors import input_error

__all__ = ["exclusive_folder", "file_lock", "LOCK_NAME"]

#: The lock file of an output folder.
LOCK_NAME = ".lock"


@contextlib.contextmanager
def exclusive_folder(folder, what: str = "run"):
    """Hold ``folder/.lock`` for the block; InputError at once when another process holds it."""
    import fcntl

    fd = os.open(Path(folder) / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise input_error(folder, f"another {what} is running on this output folder") from None
        yield
    finally:
        os.close(fd)


@contextlib.contextmanager
def file_lock(path):
    """Hold the lock of ``path`` (a hidden ``.NAME.lock`` beside it, kept) for the block, waiting for it."""
    import fcntl

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path.with_name(f".{path.name}.lock"), os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)
