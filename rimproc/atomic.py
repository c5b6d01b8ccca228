"""Atomic outputs: a temporary file or folder beside the target, renamed onto it only on success.

A failed or killed writer never leaves a half-written output under its name;
the temporary files a killed run leaves (a dot, the output's file name, the random part
``tempfile`` adds, the suffix and ``.tmp``, e.g. ``.walk.h5.k3x9q1.h5.tmp``) are
removed by the next write to the same name. A full disk is bad circumstance,
not a crash: writers check the free space before they write and turn
``ENOSPC`` into an :class:`~rimproc.errors.InputError` naming the output.
"""

from __future__ import annotations

import glob
import os
import tempfile
import time
from pathlib import Path

from rimproc.errors import InputError, input_error

__all__ = ["atomic_output", "atomic_directory", "remove_stale_temps", "check_free_space", "free_bytes",
           "WRITE_RESERVE_BYTES", "PROCESS_START"]


#: When this process started (about: when rimproc.io was first imported) [s since the epoch].
PROCESS_START = time.time()


def remove_stale_temps(path, suffix: str | None = None) -> int:
    """Remove temporary files of our naming for ``path`` (``.<file name>.<random><suffix>.tmp``) left by killed runs.

    Only those last modified before this process started go (a writer that is
    alive keeps touching its own); returns how many were removed.
    """
    path = Path(path)
    suffix = path.suffix if suffix is None else suffix
    n = 0
    for p in path.parent.glob(f".{glob.escape(path.name)}.*{glob.escape(suffix)}.tmp"):
        try:
            if p.is_file() and p.stat().st_mtime < PROCESS_START - 1.0:
                p.unlink()
                n += 1
        except OSError:
            pass
    return n


class atomic_output:
    """Context manager giving a temporary path beside ``path``, renamed onto it on success.

    On an exception the temporary file is removed and the target is untouched.

    Examples
    --------
    >>> with atomic_output("out.json") as tmp:          # doctest: +SKIP
    ...     Path(tmp).write_text("{}")
    """

    def __init__(self, path: str | os.PathLike, suffix: str | None = None):
        self.path = Path(path)
        self.suffix = suffix if suffix is not None else self.path.suffix

    def __enter__(self) -> Path:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temps(self.path, self.suffix)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=self.suffix + ".tmp",
                                   dir=self.path.parent)
        os.close(fd)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; outputs follow the umask like any file
        self.tmp = Path(tmp)
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            try:
                os.replace(self.tmp, self.path)
            except OSError as err:
                self.tmp.unlink(missing_ok=True)
                raise _as_input_error(err, self.path) from None
            return
        self.tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError) and _disk_full(exc):
            raise _as_input_error(exc, self.path) from None


def _disk_full(exc: BaseException) -> bool:
    import errno

    return isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


def _as_input_error(exc: OSError, path) -> BaseException:
    """A write error as bad circumstance (exit 2, one line) when the disk is full; else ``exc`` itself."""
    if _disk_full(exc):
        return input_error(path, f"cannot write: {os.strerror(exc.errno)} (nothing was written)")
    return exc


#: Free space a recording writer keeps in hand for HDF5's own bookkeeping (its metadata cache is
#: flushed when the file closes, and a write error there cannot be reported cleanly) [bytes].
WRITE_RESERVE_BYTES = 128 * 1024


def free_bytes(folder) -> int:
    """Bytes an unprivileged writer may still write in ``folder``'s file system."""
    st = os.statvfs(folder)
    return int(st.f_bavail) * int(st.f_frsize)


def check_free_space(path, needed_bytes: int) -> None:
    """InputError naming ``path`` when its folder's file system has less than ``needed_bytes`` free."""
    free = free_bytes(Path(path).parent)
    if free < needed_bytes:
        raise input_error(path, f"not enough free space on the device ({free / 1e6:.1f} MB free, "
                                f"about {needed_bytes / 1e6:.1f} MB needed; nothing was written)")


class atomic_directory:
    """Context manager giving a temporary folder beside ``path``, swapped in whole on success.

    On success an existing folder at ``path`` is replaced (moved aside, the
    new one renamed in, the old one removed); on an exception the temporary
    folder is removed and ``path`` is untouched, so a failed or killed writer
    never leaves a half-written folder under the output name.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)

    def __enter__(self) -> Path:
        if self.path.exists() and not self.path.is_dir():
            raise input_error(self.path, "exists and is not a folder")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=self.path.parent))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self.tmp, 0o777 & ~umask)
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> None:
        import shutil

        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            if _disk_full(exc):
                raise _as_input_error(exc, self.path) from None
            if isinstance(exc, InputError) and str(self.tmp) in str(exc):   # name the output, not the temporary
                raise InputError(str(exc).replace(str(self.tmp), str(self.path))) from None
            return
        old = None
        if self.path.exists():
            old = self.path.with_name(f".{self.path.name}.old.{os.getpid()}.tmp")
            os.replace(self.path, old)
        os.replace(self.tmp, self.path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
