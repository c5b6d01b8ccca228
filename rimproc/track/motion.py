"""Constant-acceleration motion model of the box state s = (x, y, vx, vy, ax, ay, lx, ly).

x, y [px] box centre in the image; vx, vy [px/s]; ax, ay [px/s^2]; lx, ly [m]
half box sizes in the object space.

References
----------
Seed paper, section 4.3.3.2 (state vector) and 4.3.3.3 (transition function).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["STATE_NAMES", "MotionNoise", "transition_matrix", "propagate"]

#: Names of the state components, in order.
STATE_NAMES = ("x", "y", "vx", "vy", "ax", "ay", "lx", "ly")


@dataclass(frozen=True)
class MotionNoise:
    """Standard deviations of the independent process noise w, per sqrt(second).

    The per-step standard deviation of component i is ``sigma_i * sqrt(dt)``
    (a random walk of each component, so 5 Hz and 25 Hz data see the same
    spread per second).

    Attributes
    ----------
    x_px, y_px : float   [px / sqrt(s)]
    vx_px_s, vy_px_s : float   [px/s / sqrt(s)]
    ax_px_s2, ay_px_s2 : float   [px/s^2 / sqrt(s)]
    lx_m, ly_m : float   [m / sqrt(s)]
    """

    x_px: float = 12.0
    y_px: float = 12.0
    vx_px_s: float = 40.0
    vy_px_s: float = 40.0
    ax_px_s2: float = 60.0
    ay_px_s2: float = 60.0
    lx_m: float = 0.03
    ly_m: float = 0.06

    def sigmas(self) -> np.ndarray:
        """(8,) standard deviations in state order."""
        return np.array([self.x_px, self.y_px, self.vx_px_s, self.vy_px_s, self.ax_px_s2, self.ay_px_s2,
                         self.lx_m, self.ly_m])


def transition_matrix(dt_s: float) -> np.ndarray:
    """The seed's 8x8 transition F(dt): constant acceleration, constant box size.

    Notes
    -----
    ``x_t = x + vx dt + ax dt^2 / 2``, ``vx_t = vx + ax dt``, ``ax_t = ax``,
    ``lx_t = lx`` (and likewise for y, ly).
    """
    f = np.eye(8)
    for p, v, a in ((0, 2, 4), (1, 3, 5)):
        f[p, v] = dt_s
        f[p, a] = 0.5 * dt_s * dt_s
        f[v, a] = dt_s
    return f


def propagate(particles: np.ndarray, dt_s: float, noise: MotionNoise, rng: np.random.Generator,
              min_half_size_m: float = 0.05) -> np.ndarray:
    """Propagate particles one step: ``s_t = F(dt) s_{t-1} + w``, ``w ~ N(0, diag(sigma^2 dt))``.

    Parameters
    ----------
    particles : (n, 8) float
        States s_{t-1}.
    dt_s : float
        Time since the previous frame [s] (from the recording's time stamps).
    noise : MotionNoise
    rng : numpy.random.Generator
    min_half_size_m : float
        Half sizes are kept at or above this [m] (a box cannot shrink to nothing).

    Returns
    -------
    (n, 8) float
        States s_t.
    """
    if particles.ndim != 2 or particles.shape[1] != 8:
        raise ValueError(f"particles must be (n, 8), got {particles.shape}")
    out = particles @ transition_matrix(dt_s).T
    out += rng.standard_normal(out.shape) * (noise.sigmas() * np.sqrt(max(dt_s, 0.0)))
    np.maximum(out[:, 6:8], min_half_size_m, out=out[:, 6:8])
    return out
