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
def normal_table32() -> np.ndarray:
    """:func:`normal_table` in float32 (what the kernel reads)."""
    t = normal_table().astype(np.float32)
    t.setflags(write=False)
    return t


@functools.lru_cache(maxsize=1)
def _kernels():
    """Compile (once per process, cached on disk) the tap-mean and the noise/ADC kernels."""
    import numba

    @numba.njit(cache=True, nogil=True, inline="always")
    def _lerp(gtab, i, n, f):
        a = gtab[i, n]
        return a + f * (gtab[i, n + 1] - a)

    # fastmath without nnan / ninf: NaN ranges (no return) must still compare false
    fm = {"nsz", "arcp", "contract", "afn", "reassoc"}

    @numba.njit(cache=True, nogil=True, fastmath=fm)
    def log_f32(a, out):
        """ln(a) for a >= 1, float32 [P] (out must not alias a), vectorisable: exponent bits + atanh series."""
        ai = a.view(np.int32)
        mi = out.view(np.int32)
        for p in range(a.shape[0]):
            mi[p] = (ai[p] & 0x007FFFFF) | 0x3F800000           # mantissa m in [1, 2)
        for p in range(a.shape[0]):
            e = np.float32((ai[p] >> 23) - 127)
            m = out[p]
            big = m > np.float32(1.4142135)
            m = m * np.float32(0.5) if big else m
            e = e + np.float32(1.0) if big else e
            t = (m - np.float32(1.0)) / (m + np.float32(1.0))  # |t| <= 0.172
            t2 = t * t
            out[p] = e * np.float32(0.6931472) + np.float32(2.0) * t * (
                np.float32(1.0) + t2 * (np.float32(1.0 / 3.0) + t2 * (np.float32(0.2) + t2 * np.float32(1.0 / 7.0))))

    @numba.njit(cache=True, nogil=True, fastmath=fm)
    def means_one_a(r, rho, cosi, amb, emit, sig_gain, amb_gain, prnu, intensity, contrast, use_amb, dark_e, eta,
                    s_tot, a_e, b_out, rem_out):
        """Pass 1 (one sub-sample a pixel): signal s_tot, amplitude a_e (>= 1), offset b, removed charge."""
        for p in range(r.shape[0]):
            rr = r[p]
            ok = rr > np.float32(0.0) and rr < np.float32(1e30)
            ci = cosi[p]
            ci = ci if ci > np.float32(0.0) else np.float32(0.0)
            w = rho[p] * ci / (rr * rr) if ok else np.float32(0.0)
            st = sig_gain[p] * np.float32(intensity) * w
            s_tot[p] = st
            av = np.float32(contrast) * st
            a_e[p] = av if av > np.float32(1.0) else np.float32(1.0)
            unmod = prnu[p] * emit[p]
            if use_amb:
                unmod += amb_gain[p] * rho[p] * amb[p] if ok else np.float32(0.0)
            rem_out[p] = np.float32(eta) * unmod
            b_out[p] = st + unmod + np.float32(dark_e)

    @numba.njit(cache=True, nogil=True, fastmath=fm)
    def means_one_b(r, fpn_phase, kph, drift_phase, gtab4, amp_coef_rad, ln_amp_ref, use_amp, contrast,
                    s_tot, ln_a, b_in, mean_out):
        """Pass 2: phase + offsets, the correlation waveform sampled at the four taps (interpolated)."""
        ntab = gtab4.shape[0] - 1
        tab_per_rad = np.float32(ntab / (2.0 * np.pi))
        mask = ntab - 1
        for p in range(r.shape[0]):
            rr = r[p]
            ok = rr > np.float32(0.0) and rr < np.float32(1e30)
            st = s_tot[p]
            delta = fpn_phase[p] + np.float32(drift_phase)
            if use_amp:
                delta += np.float32(amp_coef_rad) * (np.float32(ln_amp_ref) - ln_a[p]) if st > 0 else np.float32(0.0)
            x = ((rr if ok else np.float32(0.0)) * np.float32(kph) + delta) * tab_per_rad
            fl = np.floor(x)
            f = x - fl
            n = np.int32(fl) & mask
            b = b_in[p]
            ms = np.float32(contrast) * st
            for i in range(4):
                g0 = gtab4[n, i]
                g = g0 + f * (gtab4[n + 1, i] - g0)
                m = b + ms * g
                mean_out[i, p] = m if m > np.float32(0.0) else np.float32(0.0)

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

    @numba.njit(cache=True, nogil=True, fastmath=fm)
    def gauss(b16, table, z):
        """z = table[16-bit index]: standard-normal deviates by table look-up."""
        for q in range(z.shape[0]):
            z[q] = table[b16[q]]

    @numba.njit(cache=True, nogil=True, fastmath=fm)
    def adc(mean, rem, z, use_noise, shot, read_var, inv_gain_step, step, top_e, taps):
        """Noise, full-well clamp, conversion gain, rounding to the ADC step, 16-bit clip -> uint16."""
        npx = mean.shape[1]
        shot = np.float32(shot)
        read_var = np.float32(read_var)
        ig = np.float32(inv_gain_step)
        stp = np.float32(step)
        top = np.float32(top_e)
        for i in range(4):
            for p in range(npx):
                m = mean[i, p]
                e = m - rem[p]
                if use_noise:
                    e += np.sqrt(shot * m + read_var) * z[i * npx + p]
                e = e if e > np.float32(0.0) else np.float32(0.0)
                e = e if e < top else top
                q = np.floor(e * ig + np.float32(0.5)) * stp
                q = q if q < np.float32(65535.0) else np.float32(65535.0)
                taps[i, p] = np.uint16(np.int32(q))

    return log_f32, means_one_a, means_one_b, means_mixed, gauss, adc


@functools.lru_cache(maxsize=16)
def _tables(sensor):
    """Per-sensor constant: the correlation table (cached; read-only)."""
    tab = correlation_table(sensor)
    tab4 = np.ascontiguousarray(tab.T, np.float32)       # [N + 1, 4]: the four taps of one phase together
    tab.setflags(write=False)
    tab4.setflags(write=False)
    return tab, tab4


def _convert(e: np.ndarray, sensor) -> np.ndarray:
    from simbench.sensor import _electrons_to_dn

    return _electrons_to_dn(e, sensor)


def run_frame(r, rho, cosi, amb, emit, time_s, sensor, static, rng, noise):
    """Taps of one frame (see :func:`simbench.sensor.simulate_taps`); inputs [H, W, S], per-pixel [P]."""
    from simbench.sensor import GAUSSIAN_MIN_ELECTRONS

    h, w, nsub = r.shape
    npx = h * w
    log_f32, means_one_a, means_one_b, means_mixed, gauss, adc = _kernels()
    shape = (npx,) if nsub == 1 else (npx, nsub)
    r2 = np.ascontiguousarray(r, np.float32).reshape(shape)
    rho2 = np.ascontiguousarray(rho, np.float32).reshape(shape)
    cos2 = np.ascontiguousarray(cosi, np.float32).reshape(shape)
    tab, tab4 = _tables(sensor)
    decay = math.exp(-max(time_s, 0.0) / sensor.warmup_time_constant_s) if sensor.warmup else 0.0
    intensity = 1.0 + sensor.warmup_intensity_fraction * decay            # = warmup_intensity_factor
    drift_phase = sensor.warmup_offset_m * decay * sensor.phase_per_m      # = warmup_offset_m * phase_per_m
    dark_e = float(sensor.dark_current_e_per_s * sensor.integration_time_s) if sensor.dark else 0.0
    amp_coef = float(sensor.amplitude_offset_m * sensor.phase_per_m)
    ln_ref = math.log(sensor.amplitude_reference_e)
    mean = np.empty((4, npx), np.float32)
    rem = np.empty(npx, np.float32)
    if nsub == 1:
        s_tot, a_e, b = (np.empty(npx, np.float32) for _ in range(3))
        means_one_a(r2, rho2, cos2, amb, emit, static.signal_gain, static.ambient_gain, static.prnu, intensity,
                    float(sensor.demodulation_contrast), bool(sensor.ambient), dark_e,
                    float(sensor.background_suppression), s_tot, a_e, b, rem)
        ln_a = np.empty(npx, np.float32)
        if sensor.amplitude_offset:
            log_f32(a_e, ln_a)
        means_one_b(r2, static.fpn_phase, float(sensor.phase_per_m), drift_phase, tab4, amp_coef, ln_ref,
                    bool(sensor.amplitude_offset), float(sensor.demodulation_contrast), s_tot, ln_a, b, mean)
    else:
        means_mixed(r2, rho2, cos2, amb, emit, static.signal_gain, static.ambient_gain, static.prnu,
                    static.fpn_phase, float(sensor.phase_per_m), intensity, float(sensor.demodulation_contrast),
                    drift_phase, tab, amp_coef, ln_ref, bool(sensor.amplitude_offset), bool(sensor.ambient),
                    dark_e, float(sensor.background_suppression), mean, rem)
    read_var = sensor.read_noise_e ** 2 if sensor.read_noise else 0.0
    has_noise = sensor.shot_noise or read_var > 0.0
    step = float(sensor.quantisation_step_dn)
    if has_noise and noise == "exact":
        m64 = mean.astype(np.float64)
        e = rng.poisson(m64).astype(np.float64) if sensor.shot_noise else m64.copy()
        if read_var > 0.0:
            e += math.sqrt(read_var) * rng.standard_normal(m64.shape)
        return _convert(e - rem[None].astype(np.float64), sensor).reshape(4, h, w)
    z = np.empty(4 * npx, np.float32)
    if has_noise:
        bits = rng.bit_generator.random_raw(npx)            # 64 random bits a pixel, 16 a tap
        gauss(bits.view(np.uint16), normal_table32(), z)
    taps = np.empty((4, npx), np.uint16)
    top_e = float(sensor.full_well_e) if sensor.saturation else 3e38
    adc(mean, rem, z, has_noise, 1.0 if sensor.shot_noise else 0.0, float(read_var),
        1.0 / (sensor.adc_gain_e_per_dn * step), step, top_e, taps)
    if sensor.shot_noise and mean.min() < GAUSSIAN_MIN_ELECTRONS:
        idx = np.nonzero(mean < GAUSSIAN_MIN_ELECTRONS)
        m64 = mean[idx].astype(np.float64)
        e = rng.poisson(m64).astype(np.float64)
        if read_var > 0.0:
            e += math.sqrt(read_var) * rng.standard_normal(m64.shape)
        taps[idx] = _convert(e - rem[idx[1]].astype(np.float64), sensor)
    return taps.reshape(4, h, w)
