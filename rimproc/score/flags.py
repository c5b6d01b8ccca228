"""Scores of the per-pixel flags against the simulator's truth: motion detection and false-flag rates."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rimproc.errors import input_error
from rimproc.flags import TAP_INCONSISTENT
from rimproc.io import as_recording

__all__ = ["MotionTruthRule", "score_motion_flags", "flag_rates"]


@dataclass(frozen=True)
class MotionTruthRule:
    """Which pixels count as motion-mixed and which as still when scoring the tap-consistency flag.

    Attributes
    ----------
    min_fraction : float
        A positive has at least this share of its footprint's rays changing
        instance between the taps' instants (``/truth/motion_mixed_fraction``).
    min_range_span_m : float
        ... and surfaces more than this apart in range (``/truth/motion_range_span_m``;
        5 cm is five times the SR-3000's range noise at 3 m).
    still_range_span_m : float
        A negative changes instance nowhere in its footprint and no ray's range
        by more than this. Pixels that are neither are left out (moving surfaces
        of one body, slivers of an edge) and counted.
    """

    min_fraction: float = 0.5
    min_range_span_m: float = 0.05
    still_range_span_m: float = 0.01


def score_motion_flags(recording, rule: MotionTruthRule = MotionTruthRule(), bit: int = TAP_INCONSISTENT) -> dict:
    """Precision and recall of a flag bit against ``/truth/motion_mixed`` (a decoded tap-timed render).

    Parameters
    ----------
    recording : path-like or Recording
        With ``/flags`` and the motion truth of a render with ``tap_timing``.
    rule : MotionTruthRule
    bit : int
        The flag scored (default ``tap_inconsistent``).

    Returns
    -------
    dict
        ``precision, recall, positives, negatives, left_out, true_positives,
        false_positives, false_negatives, false_flag_rate`` (flagged negatives
        over negatives), and the rule.
    """
    with as_recording(recording) as rec:
        for name in ("truth/motion_mixed", "truth/motion_mixed_fraction", "truth/motion_range_span_m"):
            if name not in rec.datasets():
                raise input_error(rec.path, f"has no /{name} (render the scene with sensor.tap_timing)")
        if rec.flags is None:
            raise input_error(rec.path, "has no /flags (decode it first)")
        flagged = (rec.read("flags") & np.uint8(bit)) != 0
        mixed = rec.read("truth/motion_mixed").astype(bool)
        frac = rec.read("truth/motion_mixed_fraction")
        span = rec.read("truth/motion_range_span_m")
    with np.errstate(invalid="ignore"):
        pos = mixed & (frac >= rule.min_fraction - 1e-6) & (span > rule.min_range_span_m)
        neg = ~mixed & (span <= rule.still_range_span_m)
    tp, fp = int(np.sum(flagged & pos)), int(np.sum(flagged & neg))
    fn = int(np.sum(~flagged & pos))
    return {"precision": tp / (tp + fp) if tp + fp else None, "recall": tp / (tp + fn) if tp + fn else None,
            "positives": int(pos.sum()), "negatives": int(neg.sum()), "left_out": int((~pos & ~neg).sum()),
            "true_positives": tp, "false_positives": fp, "false_negatives": fn,
            "false_flag_rate": fp / int(neg.sum()) if neg.any() else None,
            "rule": {"min_fraction": rule.min_fraction, "min_range_span_m": rule.min_range_span_m,
                     "still_range_span_m": rule.still_range_span_m}}


def flag_rates(recording) -> dict[str, float]:
    """Share of all pixels of all frames carrying each flag (no truth needed; for still scenes)."""
    with as_recording(recording) as rec:
        counts = rec.flag_counts()
        if counts is None:
            raise input_error(rec.path, "has no /flags (decode it first)")
        total = rec.num_frames * rec.width * rec.height
    return {k: v / total for k, v in counts.items()}
