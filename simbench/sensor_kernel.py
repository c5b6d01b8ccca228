"""Compiled per-frame kernels of the sensor model (numba, single-threaded): tap means, noise, ADC.

They compute the chain of :func:`simbench.sensor.tap_means` (the numpy
reference they are tested against) in float32, in a few simple passes over
the pixels that the compiler can vectorise, and fuse the noise draw and the
conversion to uint16. Choices made for speed, each with its error bound:

* the correlation waveform g is sampled at the four tap phases from a table of
  ``TABLE_SIZE`` points per period with linear interpolation (phase error
  below 1e-6 rad, ~1 um); with odd harmonics only, g(x + pi) = -g(x), so taps
  2 and 3 mirror taps 0 and 1 (exact);
* ln(amplitude) of the amplitude-dependent offset from the float32 exponent
  bits and an atanh series of the mantissa (relative error < 1e-7);
* shot + read noise as one Gaussian of the exact variance per tap, the
  standard-normal deviate looked up in a 65536-entry quantile table with 16
  bits of the generator's raw bit stream (64 bits a pixel); taps whose mean
  is below ``GAUSSIAN_MIN_ELECTRONS`` are redrawn with exact Poisson draws.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from simbench.sensor_model import GAUSSIAN_MIN_ELECTRONS, electrons_to_dn, harmonic_table

__all__ = ["run_frame", "run_frame_instants", "normal_table", "correlation_table", "TABLE_SIZE"]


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
    orders, amps, phases = harmonic_table(sensor)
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
    return normal_table().astype(np.float32)     # shared, never modified; writeable: one kernel signature


#: fastmath flags of the kernels, without nnan / ninf: NaN ranges (no return) must still compare false
_FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}


@functools.lru_cache(maxsize=1)
def _single_sample_kernels():
    """Compile the passes of the one-sub-sample chain: ln(amplitude), signal and offset, the four taps."""
    import numba

    fm = _FASTMATH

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
    def means_one_b(r, fpn_phase, kph, drift_phase, gtab, odd, amp_coef_rad, ln_amp_ref, use_amp, contrast,
                    s_tot, ln_a, b_in, mean_out):
        """Pass 2: phase + offsets, the correlation waveform gtab [4, N + 1] sampled at the four taps.

        Two loops: table position (vectorised), then the interpolated look-ups. With odd harmonics
        only, g(x + pi) = -g(x): taps 2 and 3 mirror taps 0 and 1."""
        npx = r.shape[0]
        ntab = gtab.shape[1] - 1
        tab_per_rad = np.float32(ntab / (2.0 * np.pi))
        mask = ntab - 1
        zero = np.float32(0.0)
        nn = np.empty(npx, np.int32)
        ff = np.empty(npx, np.float32)
        for p in range(npx):
            rr = r[p]
            ok = rr > zero and rr < np.float32(1e30)
            amp = np.float32(amp_coef_rad) * (np.float32(ln_amp_ref) - ln_a[p])
            delta = fpn_phase[p] + np.float32(drift_phase) + (amp if (use_amp and s_tot[p] > zero) else zero)
            x = ((rr if ok else zero) * np.float32(kph) + delta) * tab_per_rad
            fl = np.floor(x)
            ff[p] = x - fl
            nn[p] = np.int32(fl) & mask
        for p in range(npx):
            n = nn[p]
            f = ff[p]
            b = b_in[p]
            ms = np.float32(contrast) * s_tot[p]
            a0 = gtab[0, n]
            a1 = gtab[1, n]
            m0 = ms * (a0 + f * (gtab[0, n + 1] - a0))
            m1 = ms * (a1 + f * (gtab[1, n + 1] - a1))
            if odd:
                m2 = -m0
                m3 = -m1
            else:
                a2 = gtab[2, n]
                a3 = gtab[3, n]
                m2 = ms * (a2 + f * (gtab[2, n + 1] - a2))
                m3 = ms * (a3 + f * (gtab[3, n + 1] - a3))
            v = b + m0
            mean_out[0, p] = v if v > zero else zero
            v = b + m1
            mean_out[1, p] = v if v > zero else zero
            v = b + m2
            mean_out[2, p] = v if v > zero else zero
            v = b + m3
            mean_out[3, p] = v if v > zero else zero

    return log_f32, means_one_a, means_one_b


@functools.lru_cache(maxsize=1)
def _mixed_kernel():
    """Compile the tap means of mixed pixels (S sub-samples a pixel)."""
    import numba

    fm = _FASTMATH

    @numba.njit(cache=True, nogil=True, fastmath=fm)
    def means_mixed(r, rho, cosi, amb, emit, sig_gain, amb_gain, prnu, fpn_phase,
                    kph, intensity, contrast, drift_phase, gtab4, odd,
                    amp_coef_rad, ln_amp_ref, use_amp, use_amb, dark_e, eta, mean_out, rem_out):
        """Tap means [e-] of S sub-samples per pixel (r, rho, cosi [P, S]): returns summed before the taps."""
        npx, nsub = r.shape
        ntab = gtab4.shape[0] - 1
        tab_per_rad = np.float32(ntab / (2.0 * np.pi))
        mask = ntab - 1
        inv_sub = np.float32(1.0 / nsub)
        zero = np.float32(0.0)
        w = np.empty(nsub, np.float32)
        for p in range(npx):
            sw = zero
            srho = zero
            for j in range(nsub):
                rr = r[p, j]
                ok = rr > zero and rr < np.float32(1e30)
                ci = cosi[p, j]
                ci = ci if ci > zero else zero
                wj = rho[p, j] * ci * inv_sub / (rr * rr) if ok else zero
                w[j] = wj
                sw += wj
                srho += rho[p, j] if ok else zero
            scale = sig_gain[p] * np.float32(intensity)
            s_tot = scale * sw
            delta = fpn_phase[p] + np.float32(drift_phase)
            if use_amp and s_tot > zero:
                a_e = np.float32(contrast) * s_tot
                a_e = a_e if a_e > np.float32(1.0) else np.float32(1.0)
                delta += np.float32(amp_coef_rad) * (np.float32(ln_amp_ref) - np.float32(math.log(a_e)))
            g0 = zero
            g1 = zero
            g2 = zero
            g3 = zero
            for j in range(nsub):
                rr = r[p, j]
                ok = rr > zero and rr < np.float32(1e30)
                x = ((rr if ok else zero) * np.float32(kph) + delta) * tab_per_rad
                fl = np.floor(x)
                f = x - fl
                n = np.int32(fl) & mask
                wj = w[j]
                a0 = gtab4[n, 0]
                a1 = gtab4[n, 1]
                g0 += wj * (a0 + f * (gtab4[n + 1, 0] - a0))
                g1 += wj * (a1 + f * (gtab4[n + 1, 1] - a1))
                if not odd:
                    a2 = gtab4[n, 2]
                    a3 = gtab4[n, 3]
                    g2 += wj * (a2 + f * (gtab4[n + 1, 2] - a2))
                    g3 += wj * (a3 + f * (gtab4[n + 1, 3] - a3))
            if odd:
                g2 = -g0
                g3 = -g1
            unmod = prnu[p] * emit[p]
            if use_amb:
                unmod += amb_gain[p] * srho * inv_sub * amb[p]
            rem_out[p] = np.float32(eta) * unmod
            b = s_tot + unmod + np.float32(dark_e)
            ms = np.float32(contrast) * scale
            v = b + ms * g0
            mean_out[0, p] = v if v > zero else zero
            v = b + ms * g1
            mean_out[1, p] = v if v > zero else zero
            v = b + ms * g2
            mean_out[2, p] = v if v > zero else zero
            v = b + ms * g3
            mean_out[3, p] = v if v > zero else zero

    return means_mixed


@functools.lru_cache(maxsize=1)
def _adc_kernels():
    """Compile the noise look-up and the noise/ADC conversion to uint16."""
    import numba

    fm = _FASTMATH

    @numba.njit(cache=True, nogil=True, fastmath=fm)
    def gauss(b16, table, z):
        """z = table[16-bit index]: standard-normal deviates by table look-up."""
        for q in range(z.shape[0]):
            z[q] = table[b16[q]]

    @numba.njit(cache=True, nogil=True, fastmath=fm)
    def adc(mean, rem, z, use_noise, shot, read_var, inv_gain_step, step, top_e, taps):
        """Noise, full-well clamp, conversion gain, rounding to the ADC step, 16-bit clip -> uint16.

        rem [1, P] (the same for the four taps) or [4, P] (taps from four instants)."""
        npx = mean.shape[1]
        shot = np.float32(shot)
        read_var = np.float32(read_var)
        ig = np.float32(inv_gain_step)
        stp = np.float32(step)
        top = np.float32(top_e)
        for i in range(4):
            row = i if rem.shape[0] == 4 else 0
            for p in range(npx):
                m = mean[i, p]
                e = m - rem[row, p]
                if use_noise:
                    e += np.sqrt(shot * m + read_var) * z[i * npx + p]
                e = e if e > np.float32(0.0) else np.float32(0.0)
                e = e if e < top else top
                q = np.floor(e * ig + np.float32(0.5)) * stp
                q = q if q < np.float32(65535.0) else np.float32(65535.0)
                taps[i, p] = np.uint16(np.int32(q))

    return gauss, adc


@functools.lru_cache(maxsize=1)
def _kernels():
    """Compile (once per process, cached on disk) the tap-mean and the noise/ADC kernels."""
    import numba

    log_f32, means_one_a, means_one_b = _single_sample_kernels()
    gauss, adc = _adc_kernels()

    @numba.njit(cache=True, nogil=True)
    def frame_one(r, rho, cosi, amb, emit, sig_gain, amb_gain, prnu, fpn_phase, intensity, contrast, use_amb,
                  dark_e, eta, kph, drift_phase, gtab, odd, amp_coef_rad, ln_amp_ref, use_amp,
                  b16, table, use_noise, shot, read_var, inv_gain_step, step, top_e, convert, mean, rem, taps):
        """One frame, one sub-sample a pixel: all passes in one call (no per-pass dispatch).

        rem [1, P]; with convert False only the tap means (mean, rem) are computed."""
        npx = r.shape[0]
        s_tot = np.empty(npx, np.float32)
        a_e = np.empty(npx, np.float32)
        b = np.empty(npx, np.float32)
        ln_a = np.empty(npx, np.float32)
        means_one_a(r, rho, cosi, amb, emit, sig_gain, amb_gain, prnu, intensity, contrast, use_amb, dark_e, eta,
                    s_tot, a_e, b, rem[0])
        if use_amp:
            log_f32(a_e, ln_a)
        means_one_b(r, fpn_phase, kph, drift_phase, gtab, odd, amp_coef_rad, ln_amp_ref, use_amp, contrast,
                    s_tot, ln_a, b, mean)
        if convert:
            z = np.empty(4 * npx if use_noise else 1, np.float32)
            if use_noise:
                gauss(b16, table, z)
            adc(mean, rem, z, use_noise, shot, read_var, inv_gain_step, step, top_e, taps)

    return frame_one, _mixed_kernel(), gauss, adc


@functools.lru_cache(maxsize=16)
def _tables(sensor):
    """Per-sensor constants (cached, never modified): float32 tables [4, N + 1] and [N + 1, 4], odd flag."""
    tab = np.ascontiguousarray(correlation_table(sensor), np.float32)
    tab4 = np.ascontiguousarray(tab.T)                                      # the four taps of one phase together
    odd = bool(np.all(harmonic_table(sensor)[0] % 2 == 1))   # then g(x + pi) = -g(x)
    return tab, tab4, odd


def _convert(e: np.ndarray, sensor) -> np.ndarray:
    return electrons_to_dn(e, sensor)


def _kernel_array(a, shape) -> np.ndarray:
    """Contiguous, writeable float32 of ``shape`` (so the kernels are compiled for one array type only)."""
    a = np.ascontiguousarray(a, np.float32).reshape(shape)
    return a if a.flags.writeable else a.copy()


class _Frame:
    """Per-call scalars of the chain for one sensor and time (see :func:`run_frame`)."""

    def __init__(self, sensor, time_s: float, noise: str):
        decay = math.exp(-max(time_s, 0.0) / sensor.warmup_time_constant_s) if sensor.warmup else 0.0
        self.intensity = 1.0 + sensor.warmup_intensity_fraction * decay          # = warmup_intensity_factor
        self.drift_phase = sensor.warmup_offset_m * decay * sensor.phase_per_m    # = warmup_offset_m * phase_per_m
        self.dark_e = float(sensor.dark_current_e_per_s * sensor.integration_time_s) if sensor.dark else 0.0
        self.amp_coef = float(sensor.amplitude_offset_m * sensor.phase_per_m)
        self.ln_ref = math.log(sensor.amplitude_reference_e)
        self.read_var = float(sensor.read_noise_e ** 2 if sensor.read_noise else 0.0)
        self.has_noise = sensor.shot_noise or self.read_var > 0.0
        self.fast = self.has_noise and noise == "fast"
        self.exact = self.has_noise and noise == "exact"
        self.step = float(sensor.quantisation_step_dn)
        self.top_e = float(sensor.full_well_e) if sensor.saturation else 3e38
        self.inv_gain_step = 1.0 / (sensor.adc_gain_e_per_dn * self.step)
        self.shot = 1.0 if sensor.shot_noise else 0.0
        self.tab, self.tab4, self.odd = _tables(sensor)


def _means_and_maybe_taps(r, rho, cosi, amb, emit, sensor, static, fr, rng, convert):
    """Tap means [4, P], removed charge [1, P] and, for S = 1 with ``convert``, the fast-noise taps [4, P]."""
    h, w, nsub = r.shape
    npx = h * w
    frame_one, means_mixed, _, _ = _kernels()
    shape = (npx,) if nsub == 1 else (npx, nsub)
    r2, rho2, cos2, amb, emit = (_kernel_array(a, s) for a, s in
                                 ((r, shape), (rho, shape), (cosi, shape), (amb, (npx,)), (emit, (npx,))))
    mean = np.empty((4, npx), np.float32)
    rem = np.empty((1, npx), np.float32)
    taps = np.empty((4, npx), np.uint16)
    if nsub == 1:
        convert = convert and not fr.exact
        # 64 random bits a pixel, 16 a tap, from the generator's bit stream
        b16 = (rng.bit_generator.random_raw(npx) if convert and fr.fast else np.zeros(1, np.uint64)).view(np.uint16)
        frame_one(r2, rho2, cos2, amb, emit, static.signal_gain, static.ambient_gain, static.prnu,
                  static.fpn_phase, fr.intensity, float(sensor.demodulation_contrast), bool(sensor.ambient), fr.dark_e,
                  float(sensor.background_suppression), float(sensor.phase_per_m), fr.drift_phase, fr.tab, fr.odd,
                  fr.amp_coef, fr.ln_ref, bool(sensor.amplitude_offset), b16, normal_table32(), fr.fast, fr.shot,
                  fr.read_var, fr.inv_gain_step, fr.step, fr.top_e, convert, mean, rem, taps)
        return mean, rem, (taps if convert else None)
    means_mixed(r2, rho2, cos2, amb, emit, static.signal_gain, static.ambient_gain, static.prnu,
                static.fpn_phase, float(sensor.phase_per_m), fr.intensity, float(sensor.demodulation_contrast),
                fr.drift_phase, fr.tab4, fr.odd, fr.amp_coef, fr.ln_ref, bool(sensor.amplitude_offset),
                bool(sensor.ambient), fr.dark_e, float(sensor.background_suppression), mean, rem[0])
    return mean, rem, None


def _noise_and_adc(mean, rem, sensor, fr, rng, taps=None):
    """Taps [4, P] from tap means [4, P] and removed charge [R, P] (R = 1 or 4): noise, then the ADC."""
    _, _, gauss, adc = _kernels()
    npx = mean.shape[1]
    if fr.exact:
        m64 = mean.astype(np.float64)
        e = rng.poisson(m64).astype(np.float64) if sensor.shot_noise else m64.copy()
        if fr.read_var > 0.0:
            e += math.sqrt(fr.read_var) * rng.standard_normal(m64.shape)
        return _convert(e - rem.astype(np.float64), sensor)
    if taps is None:
        z = np.empty(4 * npx if fr.fast else 1, np.float32)
        if fr.fast:
            gauss(rng.bit_generator.random_raw(npx).view(np.uint16), normal_table32(), z)
        taps = np.empty((4, npx), np.uint16)
        adc(mean, rem, z, fr.fast, fr.shot, fr.read_var, fr.inv_gain_step, fr.step, fr.top_e, taps)
    if sensor.shot_noise and mean.min() < GAUSSIAN_MIN_ELECTRONS:
        idx = np.nonzero(mean < GAUSSIAN_MIN_ELECTRONS)
        m64 = mean[idx].astype(np.float64)
        e = rng.poisson(m64).astype(np.float64)
        if fr.read_var > 0.0:
            e += math.sqrt(fr.read_var) * rng.standard_normal(m64.shape)
        taps[idx] = _convert(e - rem[idx[0] % rem.shape[0], idx[1]].astype(np.float64), sensor)
    return taps


def run_frame(r, rho, cosi, amb, emit, time_s, sensor, static, rng, noise):
    """Taps of one frame (see :func:`simbench.sensor.simulate_taps`); inputs [H, W, S], per-pixel [P]."""
    h, w, _ = r.shape
    fr = _Frame(sensor, time_s, noise)
    mean, rem, taps = _means_and_maybe_taps(r, rho, cosi, amb, emit, sensor, static, fr, rng, convert=True)
    return _noise_and_adc(mean, rem, sensor, fr, rng, taps).reshape(4, h, w)


def run_frame_instants(inputs, time_s, sensor, static, rng, noise):
    """Taps of one frame whose tap i is integrated at instant i: inputs = 4 x (r, rho, cosi, amb, emit)."""
    h, w, _ = inputs[0][0].shape
    fr = _Frame(sensor, time_s, noise)
    mean = np.empty((4, h * w), np.float32)
    rem = np.empty((4, h * w), np.float32)
    for i, (r, rho, cosi, amb, emit) in enumerate(inputs):
        m, rm, _ = _means_and_maybe_taps(r, rho, cosi, amb, emit, sensor, static, fr, rng, convert=False)
        mean[i], rem[i] = m[i], rm[0]
    return _noise_and_adc(mean, rem, sensor, fr, rng).reshape(4, h, w)
