"""Whether a recording has ground truth to score against (the batch skips its score stage without)."""

from __future__ import annotations

from rimproc.io import as_recording

__all__ = ["has_ground_truth"]


def has_ground_truth(recording) -> bool:
    """Whether ``recording`` (a path or an open :class:`~rimproc.io.Recording`) has a ``/truth`` group."""
    with as_recording(recording) as rec:
        return bool(rec.has_truth)
