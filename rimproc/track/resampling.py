"""Resampling of weighted particle sets (systematic resampling, the Condensation default).

References
----------
Seed paper, section 4.3.2; Kitagawa (1996) for the systematic scheme.
"""

from __future__ import annotations

import numpy as np

__all__ = ["normalise_weights", "systematic_resample"]


def normalise_weights(weights: np.ndarray) -> np.ndarray:
    """Weights scaled to sum 1; uniform when they are all zero or not finite.

    Parameters
    ----------
    weights : (n,) float, >= 0

    Returns
    -------
    (n,) float
    """
    w = np.asarray(weights, dtype=np.float64)
    w = np.where(np.isfinite(w) & (w > 0), w, 0.0)
    total = w.sum()
    if not total > 0:
        return np.full(w.shape, 1.0 / w.size)
    return w / total


def systematic_resample(weights: np.ndarray, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Indices of a systematic resample.

    Parameters
    ----------
    weights : (n,) float
        Particle weights (normalised here; all-zero weights resample uniformly).
    rng : numpy.random.Generator
    n : int, optional
        Number of indices to draw (default: as many as weights).

    Returns
    -------
    (n,) int
        Indices into the particle set, non-decreasing, each in ``[0, len(weights))``.

    Notes
    -----
    One uniform draw ``u0 ~ U[0, 1)``; positions ``(u0 + i) / n``, i = 0..n-1,
    are located in the cumulative weights, so particle j is copied
    ``floor(n w_j)`` or ``ceil(n w_j)`` times.
    """
    w = normalise_weights(weights)
    n = w.size if n is None else int(n)
    cum = np.cumsum(w)
    cum[-1] = 1.0  # round-off must not leave positions beyond the last particle
    positions = (rng.random() + np.arange(n)) / n
    idx = np.searchsorted(cum, positions, side="right")
    return np.minimum(idx, w.size - 1)
