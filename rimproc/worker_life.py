"""The life of a worker process: it stops when its parent dies, and SIGTERM interrupts it cleanly.

Used by the local process pool of :mod:`rimproc.executor` (as the pool's
initializer) and by the Dask workers of clusters rimproc starts itself
(:mod:`rimproc.dask_worker`).
"""

from __future__ import annotations

import os

__all__ = ["die_with_parent", "call_in_worker"]


def die_with_parent(parent_pid: int, handle_sigterm: bool = True) -> None:
    """Make this (worker) process stop when the process ``parent_pid`` dies -- even by SIGKILL.

    When it is this process's parent the kernel sends SIGKILL as it goes
    (``PR_SET_PDEATHSIG``, Linux); besides, a watcher thread exits within half a
    second of its death. With ``handle_sigterm`` SIGTERM becomes a
    KeyboardInterrupt, so the task in hand removes its temporary files.
    """
    import signal
    import threading
    import time

    ppid = os.getppid()
    if ppid == parent_pid:
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))    # PR_SET_PDEATHSIG
        except (OSError, AttributeError, TypeError):
            pass
    if not _alive(parent_pid):      # the parent died before this line: nothing to work for
        os._exit(1)
    if handle_sigterm and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _interrupt)

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != ppid or not _alive(parent_pid):
                os._exit(1)
    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


#: In a worker process: SIGTERM came (no further task starts), and whether a task is running now.
_TERMINATING = False
_IN_TASK = False


def _interrupt(signum, frame):
    """SIGTERM in a worker: interrupt the task in hand (its temporary files go), or exit when idle."""
    global _TERMINATING
    _TERMINATING = True
    if not _IN_TASK:
        os._exit(1)
    raise KeyboardInterrupt(f"signal {signum}")


def call_in_worker(fn, *args):
    """Run one task in a worker process (none starts once SIGTERM came)."""
    global _IN_TASK
    if _TERMINATING:
        os._exit(1)
    _IN_TASK = True
    try:
        return fn(*args)
    finally:
        _IN_TASK = False
