"""Vectorised NaN-aware statistics along the first axis (numpy's nanpercentile loops in Python per column)."""

from __future__ import annotations

import numpy as np

__all__ = ["nanpercentile_axis0"]


def nanpercentile_axis0(samples: np.ndarray, percentiles) -> np.ndarray:
    """Percentiles over axis 0 ignoring NaN, with numpy's default (linear) interpolation.

    Parameters
    ----------
    samples : (T, ...) float
    percentiles : sequence of float in [0, 100]

    Returns
    -------
    (len(percentiles), ...) float
        NaN where a column has no finite sample. Equals ``np.nanpercentile(samples,
        percentiles, axis=0)`` (to rounding) without its per-column Python loop,
        which takes minutes for a VGA sequence with invalid pixels.
    """
    x = np.sort(np.asarray(samples, dtype=np.float64), axis=0)        # NaN sort to the end
    n = np.sum(np.isfinite(x), axis=0)
    out = []
    for q in np.atleast_1d(np.asarray(percentiles, dtype=float)):
        pos = (q / 100.0) * np.maximum(n - 1, 0)
        lo = np.floor(pos).astype(np.int64)
        hi = np.minimum(lo + 1, np.maximum(n - 1, 0))
        frac = pos - lo
        a = np.take_along_axis(x, lo[None], axis=0)[0]
        b = np.take_along_axis(x, hi[None], axis=0)[0]
        out.append(np.where(n > 0, a + (b - a) * frac, np.nan))
    return np.stack(out)
