"""What the Dask workers of a LocalCluster that rimproc starts run on start-up (imports ``distributed``)."""

from __future__ import annotations

from distributed import WorkerPlugin

from rimproc.worker_life import die_with_parent

__all__ = ["DieWithParent"]


class DieWithParent(WorkerPlugin):
    """Each worker process stops when the process that started the cluster dies (see :func:`die_with_parent`).

    Only for clusters rimproc starts itself: workers a user started (``dask worker``) are theirs.
    """

    name = "rim-die-with-parent"

    def __init__(self, parent_pid: int):
        self.parent_pid = int(parent_pid)

    def setup(self, worker) -> None:
        die_with_parent(self.parent_pid, handle_sigterm=False)
