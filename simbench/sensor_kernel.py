"""Compiled per-frame kernel of the sensor model (numba, one core): tap means, noise, ADC.

Implements exactly the chain of :func:`simbench.sensor.tap_means` (the numpy
reference it is tested against) fused with the noise draw and the conversion
to uint16, so one frame costs one pass over the pixels.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from rimproc.decode import ADC_MAX

__all__ = ["run_frame", "normal_table", "correlation_table", "TABLE_SIZE"]


@functools.lru_cache(maxsize=1)
def normal_table() -> np.ndarray:
    """The 65536 mid-quantiles Phi^-1((j + 1/2) / 65536) of N(0, 1), rescaled to unit variance (float64).

    Indexed by 16 uniform random bits, it gives a symmetric discrete law with
    mean 0 and variance 1 exactly, tails cut at 4.3 sigma.
    """
    from scipy.special import ndtri

    q = ndtri((np.arange(65536) + 0.5) / 65536.0)
    q = q - q.mean()
    q = q / np.sqrt(np.mean(q * q))
    q.setflags(write=False)
    return q


#: Samples of the correlation waveform over one period (power of two): the
#: kernel interpolates g linearly between them; error <= (2 pi / N)^2 / 8 * max|g''|,
#: about 1e-6 of the fundamental (a phase error below 1e-6 rad, 1 um).
TABLE_SIZE = 4096


def correlation_table(sensor) -> np.ndarray:
    """g(psi + i pi/2) for taps i = 0..3 at psi = 2 pi n / N, n = 0..N (float64 [4, N + 1]).

    g(x) = sum_k a_k cos(k x + theta_k), the fundamental (1, 1, 0) included; the
    last column repeats the first so that interpolation needs no wrap.
    """
    from simbench.sensor import _harmonic_table

    orders, amps, phases = _harmonic_table(sensor)
    psi = 2.0 * np.pi * np.arange(TABLE_SIZE + 1) / TABLE_SIZE
    tab = np.zeros((4, TABLE_SIZE + 1))
    for i in range(4):
        x = psi + i * np.pi / 2.0
        for k, a, t in zip(orders, amps, phases):
            tab[i] += a * np.cos(k * x + t)
    return tab



@functools.lru_cache(maxsize=1)
def _kernels():
    """Compile (once per process, cached on disk) the tap-mean and the noise/ADC kernels."""
    import numba

    @numba.njit(cache=True, nogil=True, inline="always")
    def _lerp(gtab, i, n, f):
        a = gtab[i, n]
        return a + f * (gtab[i, n + 1] - a)

    @numba.njit(cache=True, nogil=True)
    def means_one(r, rho, cosi, amb, emit, sig_gain, amb_gain, prnu, fpn_phase,
                  kph, intensity, contrast, drift_phase, gtab,
                  amp_coef_rad, ln_amp_ref, use_amp, use_amb, dark_e, eta, mean_out, rem_out):
        """Tap means [e-] of one sub-sample per pixel (r, rho, cosi [P])."""
        npx = r.shape[0]
        ntab = gtab.shape[1] - 1
        tab_per_rad = ntab / (2.0 * np.pi)
        mask = ntab - 1
        for p in range(npx):
            rr = np.float64(r[p])
            rj = np.float64(rho[p])
            ok = rr > 0.0 and rr < 1e30
            w = rj * max(np.float64(cosi[p]), 0.0) / (rr * rr) if ok else 0.0
            scale = np.float64(sig_gain[p]) * intensity
            s_tot = scale * w
            delta = np.float64(fpn_phase[p]) + drift_phase
            if use_amp and s_tot > 0.0:
                delta += amp_coef_rad * (ln_amp_ref - math.log(max(contrast * s_tot, 1.0)))
            x = ((rr if ok else 0.0) * kph + delta) * tab_per_rad
            fl = math.floor(x)
            f = x - fl
            n = np.int64(fl) & mask
            unmod = np.float64(prnu[p]) * np.float64(emit[p])
            if use_amb and ok:
                unmod += np.float64(amb_gain[p]) * rj * np.float64(amb[p])
            rem_out[p] = eta * unmod
            b = s_tot + unmod + dark_e
            ms = contrast * s_tot
            mean_out[0, p] = max(b + ms * _lerp(gtab, 0, n, f), 0.0)
            mean_out[1, p] = max(b + ms * _lerp(gtab, 1, n, f), 0.0)
            mean_out[2, p] = max(b + ms * _lerp(gtab, 2, n, f), 0.0)
            mean_out[3, p] = max(b + ms * _lerp(gtab, 3, n, f), 0.0)

    @numba.njit(cache=True, nogil=True)
    def means_mixed(r, rho, cosi, amb, emit, sig_gain, amb_gain, prnu, fpn_phase,
                    kph, intensity, contrast, drift_phase, gtab,
                    amp_coef_rad, ln_amp_ref, use_amp, use_amb, dark_e, eta, mean_out, rem_out):
        """Tap means [e-] of S sub-samples per pixel (r, rho, cosi [P, S]): returns summed before the taps."""
        npx, nsub = r.shape
        ntab = gtab.shape[1] - 1
        tab_per_rad = ntab / (2.0 * np.pi)
        mask = ntab - 1
        inv_sub = 1.0 / nsub
        for p in range(npx):
            sw = 0.0
            srho = 0.0
            for j in range(nsub):
                rr = np.float64(r[p, j])
                if rr > 0.0 and rr < 1e30:
                    rj = np.float64(rho[p, j])
                    sw += rj * max(np.float64(cosi[p, j]), 0.0) * inv_sub / (rr * rr)
                    srho += rj
            scale = np.float64(sig_gain[p]) * intensity
            s_tot = scale * sw
            delta = np.float64(fpn_phase[p]) + drift_phase
            if use_amp and s_tot > 0.0:
                delta += amp_coef_rad * (ln_amp_ref - math.log(max(contrast * s_tot, 1.0)))
            g0 = 0.0
            g1 = 0.0
            g2 = 0.0
            g3 = 0.0
            for j in range(nsub):
                rr = np.float64(r[p, j])
                if rr > 0.0 and rr < 1e30:
                    w = np.float64(rho[p, j]) * max(np.float64(cosi[p, j]), 0.0) * inv_sub / (rr * rr)
                    x = (rr * kph + delta) * tab_per_rad
                    fl = math.floor(x)
                    f = x - fl
                    n = np.int64(fl) & mask
                    g0 += w * _lerp(gtab, 0, n, f)
                    g1 += w * _lerp(gtab, 1, n, f)
                    g2 += w * _lerp(gtab, 2, n, f)
                    g3 += w * _lerp(gtab, 3, n, f)
            unmod = np.float64(prnu[p]) * np.float64(emit[p])
            if use_amb:
                unmod += np.float64(amb_gain[p]) * srho * inv_sub * np.float64(amb[p])
            rem_out[p] = eta * unmod
            b = s_tot + unmod + dark_e
            ms = contrast * scale
            mean_out[0, p] = max(b + ms * g0, 0.0)
            mean_out[1, p] = max(b + ms * g1, 0.0)
            mean_out[2, p] = max(b + ms * g2, 0.0)
            mean_out[3, p] = max(b + ms * g3, 0.0)

    @numba.njit(cache=True, nogil=True)
    def adc(mean, rem, bits, table, use_noise, shot, read_var, inv_gain_step, step, top_e, low_thresh, taps):
        """Noise (one 64-bit word a pixel, 16 bits a tap), full-well clamp, conversion, rounding -> uint16.

        Returns the number of taps whose mean is below low_thresh (redrawn exactly by the caller)."""
        npx = mean.shape[1]
        n_low = 0
        for p in range(npx):
            rp = np.float64(rem[p])
            word = bits[p] if use_noise else np.uint64(0)
            for i in range(4):
                m = np.float64(mean[i, p])
                e = m - rp
                if use_noise:
                    z = table[np.int64((word >> np.uint64(16 * i)) & np.uint64(0xFFFF))]
                    e += math.sqrt(shot * m + read_var) * z
                    if m < low_thresh:
                        n_low += 1
                e = min(max(e, 0.0), top_e)
                taps[i, p] = np.uint16(min(math.floor(e * inv_gain_step + 0.5) * step, 65535.0))
        return n_low

    return means_one, means_mixed, adc


@functools.lru_cache(maxsize=16)
def _tables(sensor):
    """Per-sensor constant: the correlation table (cached; read-only)."""
    tab = correlation_table(sensor)
    tab.setflags(write=False)
    return tab


def _convert(e: np.ndarray, sensor) -> np.ndarray:
    from simbench.sensor import _electrons_to_dn

    return _electrons_to_dn(e, sensor)


def run_frame(r, rho, cosi, amb, emit, time_s, sensor, static, rng, noise):
    """Taps of one frame (see :func:`simbench.sensor.simulate_taps`); inputs [H, W, S], per-pixel [P]."""
    from simbench.sensor import GAUSSIAN_MIN_ELECTRONS, warmup_intensity_factor, warmup_offset_m

    h, w, nsub = r.shape
    npx = h * w
    means_one, means_mixed, adc = _kernels()
    shape = (npx,) if nsub == 1 else (npx, nsub)
    r2 = np.ascontiguousarray(r, np.float32).reshape(shape)
    rho2 = np.ascontiguousarray(rho, np.float32).reshape(shape)
    cos2 = np.ascontiguousarray(cosi, np.float32).reshape(shape)
    mean = np.empty((4, npx), np.float32)
    rem = np.empty(npx, np.float32)
    (means_one if nsub == 1 else means_mixed)(
        r2, rho2, cos2, amb, emit, static.signal_gain, static.ambient_gain, static.prnu, static.fpn_phase,
        float(sensor.phase_per_m), float(warmup_intensity_factor(time_s, sensor)),
        float(sensor.demodulation_contrast), float(warmup_offset_m(time_s, sensor)) * sensor.phase_per_m,
        _tables(sensor), float(sensor.amplitude_offset_m * sensor.phase_per_m),
        math.log(sensor.amplitude_reference_e), bool(sensor.amplitude_offset), bool(sensor.ambient),
        float(sensor.dark_current_e_per_s * sensor.integration_time_s) if sensor.dark else 0.0,
        float(sensor.background_suppression), mean, rem)
    read_var = sensor.read_noise_e ** 2 if sensor.read_noise else 0.0
    has_noise = sensor.shot_noise or read_var > 0.0
    step = float(sensor.quantisation_step_dn)
    if has_noise and noise == "exact":
        m64 = mean.astype(np.float64)
        e = rng.poisson(m64).astype(np.float64) if sensor.shot_noise else m64.copy()
        if read_var > 0.0:
            e += math.sqrt(read_var) * rng.standard_normal(m64.shape)
        return _convert(e - rem[None].astype(np.float64), sensor).reshape(4, h, w)
    bits = (rng.integers(0, np.iinfo(np.uint64).max, size=npx, dtype=np.uint64, endpoint=True)
            if has_noise else np.zeros(1, np.uint64))
    low_thresh = GAUSSIAN_MIN_ELECTRONS if sensor.shot_noise else -1.0
    taps = np.empty((4, npx), np.uint16)
    top_e = float(sensor.full_well_e) if sensor.saturation else 1e300
    n_low = adc(mean, rem, bits, normal_table(), has_noise, 1.0 if sensor.shot_noise else 0.0, float(read_var),
                1.0 / (sensor.adc_gain_e_per_dn * step), step, top_e, float(low_thresh), taps)
    if n_low:
        idx = np.nonzero(mean < low_thresh)
        m64 = mean[idx].astype(np.float64)
        e = rng.poisson(m64).astype(np.float64)
        if read_var > 0.0:
            e += math.sqrt(read_var) * rng.standard_normal(m64.shape)
        taps[idx] = _convert(e - rem[idx[1]].astype(np.float64), sensor)
    return taps.reshape(4, h, w)
