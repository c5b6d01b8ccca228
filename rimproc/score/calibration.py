"""Score every section of a calibration that a recording's truth allows (distance, warmup, geometry)."""

from __future__ import annotations

from rimproc.calibration import Calibration
from rimproc.errors import input_error
from rimproc.io import as_recording

__all__ = ["score_calibration"]


def score_calibration(recording, calibration) -> dict:
    """The ``distance``, ``warmup`` and ``geometry`` scores of ``calibration`` on ``recording``.

    Parameters
    ----------
    recording : path-like or Recording
        A recording with truth that the calibration was not fitted on.
    calibration : path-like or Calibration

    Returns
    -------
    dict
        Section name -> scores, for each section the recording's truth and the calibration allow.

    Raises
    ------
    InputError
        A recording without truth, or one whose truth fits no section.
    """
    from rimproc.score.distance import score_distance
    from rimproc.score.geometry import score_geometry
    from rimproc.score.warmup import score_warmup

    cal = Calibration.coerce(calibration)
    with as_recording(recording) as rec:
        if not rec.has_truth:
            raise input_error(rec.path, "has no ground truth (/truth) to score against")
        out = {}
        for name, scorer in (("distance", score_distance), ("warmup", score_warmup), ("geometry", score_geometry)):
            section = scorer(rec, cal)
            if section is not None:
                out[name] = section
        if not out:
            raise input_error(rec.path, f"nothing to score: its truth fits no section of {cal.path or 'the calibration'} "
                                        f"(distance, warmup, geometry)")
    return out
