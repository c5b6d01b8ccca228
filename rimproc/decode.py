"""Four-tap demodulation: taps -> phase, amplitude, offset (intensity), radial distance, validity.

Tap model (seed paper eq. 1 and 2): ``c_i = B + A cos(phi + i pi/2)``, i = 0..3;
``phi = atan2(c3 - c1, c0 - c2)`` wrapped to [0, 2 pi);
``A = sqrt((c3 - c1)^2 + (c0 - c2)^2) / 2``; ``B = (c0 + c1 + c2 + c3) / 4``;
``D = (lambda_mod / 2) * phi / (2 pi)`` with ``lambda_mod = c / f_mod``.

:func:`decode` is the batched kernel (numba, parallel over pixels, compiled on
first use and cached); :func:`decode_reference` is the plain numpy version it
is tested and benchmarked against.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from rimproc.model import SPEED_OF_LIGHT_M_S

__all__ = ["DecodeParams", "Decoded", "decode", "decode_reference", "ADC_MAX"]

#: Largest value of the 16-bit ADC: a tap at this value is saturated.
ADC_MAX = 65535


@dataclass(frozen=True)
class DecodeParams:
    """Decoder settings.

    Attributes
    ----------
    modulation_hz : float
        Modulation frequency [Hz] (20 MHz gives lambda_mod = 14.99 m).
    min_amplitude : float
        Pixels whose amplitude [DN] is below this are invalid.
    adc_max : int
        A tap at or above this value [DN] marks the pixel saturated.
    """

    modulation_hz: float = 20e6
    min_amplitude: float = 5.0
    adc_max: int = ADC_MAX

    @property
    def distance_per_rad_m(self) -> float:
        """lambda_mod / (4 pi): metres of distance per radian of phase."""
        return SPEED_OF_LIGHT_M_S / self.modulation_hz / (4.0 * np.pi)


@dataclass
class Decoded:
    """Decoder output, each ``float32 [..., H, W]`` (``valid`` bool, ``saturated`` bool).

    ``distance_m`` is NaN where ``valid`` is False.
    """

    phase_rad: np.ndarray
    amplitude: np.ndarray
    offset: np.ndarray
    distance_m: np.ndarray
    valid: np.ndarray
    saturated: np.ndarray


def _check_taps(taps: np.ndarray) -> np.ndarray:
    taps = np.asarray(taps)
    if taps.ndim not in (3, 4) or taps.shape[-3] != 4:
        raise ValueError(f"taps must be [4,H,W] or [T,4,H,W], got shape {taps.shape}")
    return taps


def decode_reference(taps: np.ndarray, params: DecodeParams = DecodeParams()) -> Decoded:
    """Plain numpy decoder (one expression per output), the reference for :func:`decode`.

    Parameters, result and validity rule are those of :func:`decode`.
    """
    taps = _check_taps(taps)
    c = taps.astype(np.float32)
    c0, c1, c2, c3 = (c[..., i, :, :] for i in range(4))
    i_part, q_part = c0 - c2, c3 - c1
    phase = np.arctan2(q_part, i_part)
    phase = np.where(phase < 0, phase + np.float32(2 * np.pi), phase).astype(np.float32)
    phase = np.where(phase >= np.float32(2 * np.pi), np.float32(0), phase)
    amplitude = (0.5 * np.hypot(i_part, q_part)).astype(np.float32)
    offset = (0.25 * (c0 + c1 + c2 + c3)).astype(np.float32)
    saturated = np.any(taps >= params.adc_max, axis=-3)
    valid = ~saturated & (amplitude >= params.min_amplitude)
    distance = np.where(valid, phase * np.float32(params.distance_per_rad_m), np.float32(np.nan)).astype(np.float32)
    return Decoded(phase, amplitude, offset, distance, valid, saturated)


def atan_coefficients(terms: int = 8) -> np.ndarray:
    """Odd-polynomial coefficients of atan(t) on [0, 1] (least squares on Chebyshev nodes).

    ``atan(t) ~ sum_i c_i t^(2i+1)``; with 8 terms the approximation error is
    below 1e-7 rad, far under the float32 resolution of a phase near 2 pi.
    """
    t = np.cos(np.linspace(0.0, np.pi, 2000)) * 0.5 + 0.5
    a = np.stack([t ** (2 * i + 1) for i in range(terms)], axis=1)
    return np.linalg.lstsq(a, np.arctan(t), rcond=None)[0].astype(np.float32)


@functools.lru_cache(maxsize=1)
def _kernel():
    """Compile (once per process, cached on disk) the fused numba decoder.

    The arctangent is an octant-reduced odd polynomial (:func:`atan_coefficients`)
    so the loop vectorises; its error is tested against ``numpy.arctan2``.
    """
    import numba

    @numba.njit(parallel=True, fastmath=True, cache=True)
    def kernel(taps, k, coef, min_amp, adc_max, phase, amp, off, dist, valid, sat):
        n, _, npx = taps.shape
        two_pi = np.float32(2.0 * np.pi)
        half_pi = np.float32(0.5 * np.pi)
        pi = np.float32(np.pi)
        nan = np.float32(np.nan)
        for f in numba.prange(n):
            for p in range(npx):
                t0 = taps[f, 0, p]
                t1 = taps[f, 1, p]
                t2 = taps[f, 2, p]
                t3 = taps[f, 3, p]
                a0 = np.float32(t0)
                a1 = np.float32(t1)
                a2 = np.float32(t2)
                a3 = np.float32(t3)
                x = a0 - a2
                y = a3 - a1
                ax = abs(x)
                ay = abs(y)
                hi = max(ax, ay)
                lo = min(ax, ay)
                t = lo / hi if hi > 0 else np.float32(0.0)
                tt = t * t
                r = t * (coef[0] + tt * (coef[1] + tt * (coef[2] + tt * (coef[3] + tt * (
                    coef[4] + tt * (coef[5] + tt * (coef[6] + tt * coef[7])))))))
                if ay > ax:
                    r = half_pi - r
                if x < 0:
                    r = pi - r
                if y < 0:
                    r = two_pi - r
                if r >= two_pi:
                    r = np.float32(0.0)
                am = np.float32(0.5) * np.sqrt(x * x + y * y)
                top = max(max(t0, t1), max(t2, t3))  # branch-free so the loop vectorises
                s = top >= adc_max
                ok = (top < adc_max) & (am >= min_amp)
                phase[f, p] = r
                amp[f, p] = am
                off[f, p] = np.float32(0.25) * (a0 + a1 + a2 + a3)
                dist[f, p] = r * k if ok else nan
                valid[f, p] = ok
                sat[f, p] = s
    return kernel, atan_coefficients()


def decode(taps: np.ndarray, params: DecodeParams = DecodeParams()) -> Decoded:
    """Decode taps to phase [rad], amplitude [DN], offset [DN], distance [m] and validity.

    Parameters
    ----------
    taps : uint16 [4, H, W] or [T, 4, H, W]
        Tap samples c(tau_0..tau_3) [DN].
    params : DecodeParams

    Returns
    -------
    Decoded
        float32 arrays shaped like ``taps`` without the tap axis. A pixel is
        invalid when saturated (any tap at ``adc_max``) or when its amplitude is
        below ``min_amplitude``; its distance is then NaN.

    Notes
    -----
    Seed paper eq. (1)-(2); ``phi = atan2(c3 - c1, c0 - c2)`` in [0, 2 pi),
    ``D = lambda_mod / (4 pi) * phi``.
    """
    taps = _check_taps(taps)
    single = taps.ndim == 3
    t4 = taps[None] if single else taps
    n, _, h, w = t4.shape
    flat = np.ascontiguousarray(t4).reshape(n, 4, h * w)
    if flat.dtype != np.uint16:
        flat = flat.astype(np.uint16)
    out = [np.empty((n, h * w), np.float32) for _ in range(4)]
    valid = np.empty((n, h * w), np.bool_)
    sat = np.empty((n, h * w), np.bool_)
    kernel, coef = _kernel()
    kernel(flat, np.float32(params.distance_per_rad_m), coef, np.float32(params.min_amplitude),
              np.uint16(min(params.adc_max, ADC_MAX)), *out, valid, sat)
    shape = (h, w) if single else (n, h, w)
    phase, amp, off, dist = (a.reshape(shape) for a in out)
    return Decoded(phase, amp, off, dist, valid.reshape(shape), sat.reshape(shape))
