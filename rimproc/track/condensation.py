"""The Condensation filter loop for one target: propagate, weigh by the histogram likelihood, estimate, resample.

The model pieces live elsewhere (:mod:`.motion` for the transition,
:mod:`.histogram` for the observation model, :mod:`.resampling`); this module
only runs them. A filter is a small object stepped frame by frame
(:meth:`Condensation.step`), or iterated over a sequence with :func:`iterate`.

References
----------
Seed paper, section 4.3.2 (Condensation) and 4.3.3 (initialisation, updating
procedure: ``pi_j = exp(-d^2 / (2 sigma^2)) / (sqrt(2 pi) sigma)``, estimate
``sum_j pi_j s_j``); Isard and Blake (1998).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Iterator

import numpy as np

from rimproc.track.histogram import HistogramParams, box_half_size_px, reduced_range_histogram, rho_batch
from rimproc.track.motion import MotionNoise, propagate
from rimproc.track.resampling import normalise_weights, systematic_resample

__all__ = ["CondensationParams", "Estimate", "Condensation", "initialise", "iterate"]


@dataclass(frozen=True)
class CondensationParams:
    """Parameters of one Condensation tracker.

    Attributes
    ----------
    particles : int
        Number of particles (the seed uses 1028).
    sigma : float
        Standard deviation of the Gaussian on the Bhattacharyya distance
        (the seed determines it empirically).
    start_rho, start_fraction : float
        Tracking starts when more than ``start_fraction`` of the initial
        particles have ``rho > start_rho`` (seed: 20 %, 0.8).
    init_margin_px : float
        Tolerance added around the non-background pixels' rectangle in which
        the initial particles are drawn [px].
    noise : MotionNoise
    histogram : HistogramParams
    """

    particles: int = 1028
    sigma: float = 0.15
    start_rho: float = 0.8
    start_fraction: float = 0.2
    init_margin_px: float = 3.0
    noise: MotionNoise = field(default_factory=MotionNoise)
    histogram: HistogramParams = field(default_factory=HistogramParams)


@dataclass(frozen=True)
class Estimate:
    """The filter's output for one frame.

    Attributes
    ----------
    state : (8,) float
        ``sum_j pi_j s_j`` (x, y [px], vx, vy [px/s], ax, ay [px/s^2], lx, ly [m]).
    box_px : (4,) float
        u_min, v_min, u_max, v_max [px] of the estimated box (pixel centres).
    rho_max, rho_mean : float
        Largest and weighted mean Bhattacharyya coefficient of the particles.
    ess : float
        Effective sample size ``1 / sum pi^2`` before resampling.
    """

    state: np.ndarray
    box_px: np.ndarray
    rho_max: float
    rho_mean: float
    ess: float


def weights_from_rho(rho: np.ndarray, sigma: float) -> np.ndarray:
    """Normalised weights ``pi_j ∝ exp(-d_j^2 / (2 sigma^2))`` with ``d_j^2 = 1 - rho_j``."""
    log_w = -(1.0 - np.asarray(rho)) / (2.0 * sigma * sigma)
    return normalise_weights(np.exp(log_w - np.max(log_w)))


class Condensation:
    """One target's particle set; step it with each new range image.

    Parameters
    ----------
    target : (m,) float
        Target reduced range histogram q.
    particles : (n, 8) float
        Initial particle states.
    fx, fy : float
        Focal lengths [px] (metre half sizes -> pixels).
    params : CondensationParams
    rng : numpy.random.Generator
    """

    def __init__(self, target: np.ndarray, particles: np.ndarray, fx: float, fy: float,
                 params: CondensationParams, rng: np.random.Generator):
        self.target = np.asarray(target, dtype=float)
        self.particles = np.asarray(particles, dtype=float)
        self.weights = np.full(len(self.particles), 1.0 / len(self.particles))
        self.fx, self.fy = float(fx), float(fy)
        self.params = params
        self.rng = rng

    def rho(self, distance_m: np.ndarray, background: np.ndarray, particles: np.ndarray | None = None):
        """Bhattacharyya coefficient of each particle's box against the target."""
        s = self.particles if particles is None else particles
        return rho_batch(distance_m, background, s[:, 0], s[:, 1], s[:, 6], s[:, 7], self.fx, self.fy,
                         self.target, self.params.histogram)

    def predict(self, dt_s: float) -> None:
        """Propagate the particles by the motion model over ``dt_s`` [s]."""
        self.particles = propagate(self.particles, dt_s, self.params.noise, self.rng)

    def update(self, distance_m: np.ndarray, background: np.ndarray) -> Estimate:
        """Weigh the particles by the likelihood of ``distance_m``, estimate, then resample."""
        rho = self.rho(distance_m, background)
        w = weights_from_rho(rho, self.params.sigma)
        state = w @ self.particles
        ess = 1.0 / float(np.sum(w * w))
        est = Estimate(state, state_box_px(state, distance_m, self.fx, self.fy), float(rho.max()),
                       float(w @ rho), ess)
        idx = systematic_resample(w, self.rng)
        self.particles = self.particles[idx]
        self.weights = np.full(len(idx), 1.0 / len(idx))
        return est

    def step(self, distance_m: np.ndarray, background: np.ndarray, dt_s: float) -> Estimate:
        """One Condensation iteration: predict over ``dt_s``, then :meth:`update`."""
        self.predict(dt_s)
        return self.update(distance_m, background)


def state_box_px(state: np.ndarray, distance_m: np.ndarray, fx: float, fy: float,
                 range_m: float | None = None) -> np.ndarray:
    """Box (u_min, v_min, u_max, v_max) [px] of a state, metre sizes converted at the centre pixel's range.

    When the centre pixel has no valid range, ``range_m`` (or the median valid
    range of the image) is used.
    """
    h, w = distance_m.shape
    ci = int(np.clip(np.floor(state[0] + 0.5), 0, w - 1))
    cj = int(np.clip(np.floor(state[1] + 0.5), 0, h - 1))
    r_c = float(distance_m[cj, ci]) if range_m is None else float(range_m)
    if not (np.isfinite(r_c) and r_c > 0):
        r_c = float(np.nanmedian(distance_m))
    hx, hy = box_half_size_px(state[6], state[7], r_c, fx, fy)
    return np.array([state[0] - hx, state[1] - hy, state[0] + hx, state[1] + hy])


def initialise(distance_m: np.ndarray, background: np.ndarray, box_px, fx: float, fy: float,
               params: CondensationParams, rng: np.random.Generator,
               range_m: float | None = None) -> tuple[Condensation | None, float]:
    """The seed's initialisation from one frame and a box around the target.

    Parameters
    ----------
    distance_m : (H, W) float
        The frame [m].
    background : (H, W) bool
        Background pixels of that frame.
    box_px : (4,) float
        u_min, v_min, u_max, v_max [px] (inclusive pixel centres) around the target.
    fx, fy : float
        Focal lengths [px].
    params : CondensationParams
    rng : numpy.random.Generator
    range_m : float, optional
        Range used to turn the box's pixel size into metres (default: the
        median range of the non-background pixels in the box).

    Returns
    -------
    (Condensation or None, float)
        The filter (None when tracking may not start yet) and the fraction of
        initial particles with ``rho > start_rho``.

    Notes
    -----
    The target histogram q is the reduced range histogram of the box; the box
    size (lx, ly) [m] is the box's half size at the target's range; particles
    are drawn uniformly in the rectangle around the box's non-background
    pixels widened by ``init_margin_px``, with v = a = 0. Tracking starts when
    more than ``start_fraction`` of them have ``rho > start_rho`` (seed 4.3.3.1).
    """
    u0, v0, u1, v1 = (float(b) for b in box_px)
    h, w = distance_m.shape
    iu0, iv0 = max(int(np.ceil(u0)), 0), max(int(np.ceil(v0)), 0)
    iu1, iv1 = min(int(np.floor(u1)), w - 1), min(int(np.floor(v1)), h - 1)
    fg = ~background[iv0:iv1 + 1, iu0:iu1 + 1] & np.isfinite(distance_m[iv0:iv1 + 1, iu0:iu1 + 1])
    if not fg.any():
        return None, 0.0
    if range_m is None:
        range_m = float(np.median(distance_m[iv0:iv1 + 1, iu0:iu1 + 1][fg]))
    x, y = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
    lx = 0.5 * (u1 - u0) * range_m / fx
    ly = 0.5 * (v1 - v0) * range_m / fy
    q = reduced_range_histogram(distance_m, background, x, y, lx, ly, fx, fy, params.histogram)
    if q is None:
        return None, 0.0
    vv, uu = np.nonzero(fg)
    m = params.init_margin_px
    lo = np.array([iu0 + uu.min() - m, iv0 + vv.min() - m])
    hi = np.array([iu0 + uu.max() + m, iv0 + vv.max() + m])
    n = params.particles
    s = np.zeros((n, 8))
    s[:, 0:2] = lo + rng.random((n, 2)) * (hi - lo)
    s[:, 6], s[:, 7] = lx, ly
    f = Condensation(q, s, fx, fy, params, rng)
    rho = f.rho(distance_m, background)
    frac = float(np.mean(rho > params.start_rho))
    if frac <= params.start_fraction:
        return None, frac
    f.update(distance_m, background)
    return f, frac


def iterate(filt: Condensation, frames: Iterable[tuple[float, np.ndarray, np.ndarray]]) -> Iterator[Estimate]:
    """Step a filter over ``(time_s, distance_m, background)`` triples, yielding one estimate a frame.

    The first triple's time is the time of the filter's current particle set
    (its frame is skipped); dt comes from consecutive time stamps.
    """
    it = iter(frames)
    try:
        t_prev, _, _ = next(it)
    except StopIteration:
        return
    for t, distance_m, background in it:
        yield filt.step(distance_m, background, float(t - t_prev))
        t_prev = t
