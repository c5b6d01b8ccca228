"""Per-pixel quality flags of decoded four-tap data: the bits, their tests, and skipping flagged pixels.

A recording's ``/flags`` (``uint8 [T, H, W]``) holds one bit a reason; the
dataset names its bits in its own attributes (attribute = flag name, value =
the bit), so a file explains itself:

==================  ===  ==========================================================
name                bit  set when
==================  ===  ==========================================================
saturated             1  a tap is at the ADC's top code
low_amplitude         2  the amplitude's signal-to-noise ratio is below ``snr_min``
                         (with no noise model: the amplitude is below ``min_amplitude``)
tap_inconsistent      4  the four-tap redundancy ``c0 + c2 = c1 + c3`` is violated
                         beyond ``z`` of its noise (motion between the taps, interference)
near_wrap             8  the phase lies within ``wrap_sigmas`` phase standard deviations
                         of the wrap (0 = 2 pi), so noise may have wrapped it
invalid              16  the decoder gave no distance (NaN: saturated or amplitude below
                         ``min_amplitude``)
==================  ===  ==========================================================

The noise model is that of the photon statistics through the ADC
(:class:`NoiseModel`): a tap of ``c`` DN holds ``g c`` electrons (``g`` the
conversion gain [e-/DN]), so its variance is
``v = c / g + (sigma_read / g)^2 + q^2 / 12`` [DN^2].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["FLAG_BITS", "SATURATED", "LOW_AMPLITUDE", "TAP_INCONSISTENT", "NEAR_WRAP", "INVALID",
           "DEFAULT_SKIP", "TRACK_DEFAULT_SKIP", "NoiseModel", "FlagParams", "pixel_flags", "tap_residual_sigma", "flag_counts",
           "skip_flagged", "flag_bits_of", "skip_bits", "variance_scale_map"]

SATURATED = 1
LOW_AMPLITUDE = 2
TAP_INCONSISTENT = 4
NEAR_WRAP = 8
INVALID = 16

#: Flag name -> bit value; written as the attributes of ``/flags``.
FLAG_BITS = {"saturated": SATURATED, "low_amplitude": LOW_AMPLITUDE, "tap_inconsistent": TAP_INCONSISTENT,
             "near_wrap": NEAR_WRAP, "invalid": INVALID}

#: Bits that ``correct`` and ``calibrate`` skip unless told to keep them: every reason the
#: distance is unreliable. ``near_wrap`` is kept (the reading is likely right, only ambiguous).
DEFAULT_SKIP = SATURATED | LOW_AMPLITUDE | TAP_INCONSISTENT | INVALID
#: What ``track`` skips by default: ``tap_inconsistent`` marks the pixels where something moved
#: during the frame, the very edges and limbs of a walking person; leaving them out split the person
#: into fragments (walk_one_25hz_motion: MOTA 1.00 with them, below 0 without; see the README).
TRACK_DEFAULT_SKIP = SATURATED | LOW_AMPLITUDE | INVALID


@dataclass(frozen=True)
class NoiseModel:
    """Noise of a tap sample (photon transfer): conversion gain, read noise, ADC step.

    Attributes
    ----------
    gain_e_per_dn : float
        Conversion gain [e-/DN].
    read_noise_e : float
        Read noise [e- rms] per tap.
    quantisation_step_dn : float
        ADC step [DN] (its uniform error adds ``q^2 / 12``).

    Notes
    -----
    Charge removed before the ADC (the SR-3000's background suppression) is
    not in the tap, but its shot noise is, and the taps cannot tell how much
    was removed (``B - A / C`` is ill-conditioned: the odd harmonics move the
    fundamental's amplitude by several per cent). The model leaves it out, so
    under ambient light an SR-3000's residual is noisier than predicted and the
    consistency test flags more than its nominal rate (see the README).
    """

    gain_e_per_dn: float
    read_noise_e: float = 0.0
    quantisation_step_dn: float = 1.0

    def __post_init__(self):
        if not (math.isfinite(self.gain_e_per_dn) and self.gain_e_per_dn > 0):
            raise ValueError(f"gain_e_per_dn must be positive, got {self.gain_e_per_dn}")
        if not (self.read_noise_e >= 0 and self.quantisation_step_dn >= 0):
            raise ValueError("read_noise_e and quantisation_step_dn must be >= 0")

    def tap_variance_dn2(self, taps_dn: np.ndarray) -> np.ndarray:
        """Variance [DN^2] of taps of the given value [DN] (shot + read + quantisation)."""
        g = self.gain_e_per_dn
        return (np.maximum(taps_dn, 0.0) / g + (self.read_noise_e / g) ** 2
                + self.quantisation_step_dn ** 2 / 12.0)

    def as_attrs(self) -> dict:
        """As ``/meta`` attributes (``noise_gain_e_per_dn``, ``noise_read_e``, ``noise_quantisation_step_dn``)."""
        return {"noise_gain_e_per_dn": float(self.gain_e_per_dn), "noise_read_e": float(self.read_noise_e),
                "noise_quantisation_step_dn": float(self.quantisation_step_dn)}

    @classmethod
    def from_attrs(cls, attrs) -> "NoiseModel | None":
        """The model stored by :meth:`as_attrs`, or None when ``attrs`` has no conversion gain."""
        if "noise_gain_e_per_dn" not in attrs:
            return None
        return cls(float(attrs["noise_gain_e_per_dn"]), float(attrs.get("noise_read_e", 0.0)),
                   float(attrs.get("noise_quantisation_step_dn", 1.0)))


@dataclass(frozen=True)
class FlagParams:
    """Thresholds of :func:`pixel_flags`.

    Attributes
    ----------
    tap_alpha : float
        Nominal false-flag rate of the tap-consistency test on a static pixel
        (two-sided Gaussian; 1e-4 gives z = 3.89).
    snr_min : float
        Amplitude signal-to-noise ratio ``2 A / sigma_component`` below which a
        pixel is ``low_amplitude``; pure noise exceeds 5 with probability
        ``exp(-12.5) = 4e-6`` (Rayleigh), and at 5 the phase's standard
        deviation is 0.2 rad (0.24 m at 20 MHz).
    wrap_sigmas : float
        ``near_wrap`` margin in phase standard deviations.
    wrap_margin_rad : float
        ``near_wrap`` margin [rad] without a noise model.
    """

    tap_alpha: float = 1e-4
    snr_min: float = 5.0
    wrap_sigmas: float = 3.0
    wrap_margin_rad: float = 0.05

    @property
    def tap_z(self) -> float:
        """The consistency test's threshold in standard deviations, ``Phi^-1(1 - alpha / 2)``."""
        from scipy.stats import norm

        return float(norm.isf(self.tap_alpha / 2.0))


def tap_residual_sigma(taps: np.ndarray, noise: NoiseModel, variance_scale=None) -> tuple[np.ndarray, np.ndarray]:
    """The four-tap redundancy residual and its standard deviation, both [DN].

    Parameters
    ----------
    taps : [..., 4, H, W]
        Tap samples [DN].
    noise : NoiseModel
    variance_scale : float [H, W], optional
        Per-pixel factor on the model's variance (see :func:`variance_scale_map`).

    Returns
    -------
    residual, sigma : float32 [..., H, W]
        ``(c0 + c2) - (c1 + c3)`` and ``sqrt(v0 + v1 + v2 + v3)``.

    Notes
    -----
    With ``c_i = B + A g(phi + i pi/2)`` and only odd harmonics in ``g``,
    ``c0 + c2 = c1 + c3 = 2 B`` exactly (each odd harmonic k gives
    ``1 - i^k + (-1)^k - (-i)^k = 0``); only noise, or a scene that changed
    between the taps' acquisitions, breaks it.
    """
    c = np.asarray(taps, dtype=np.float32)
    residual = (c[..., 0, :, :] + c[..., 2, :, :]) - (c[..., 1, :, :] + c[..., 3, :, :])
    var = noise.tap_variance_dn2(c).sum(axis=-3)
    if variance_scale is not None:
        var = var * np.asarray(variance_scale, np.float32)
    return residual, np.sqrt(var).astype(np.float32)


def variance_scale_map(taps: np.ndarray, noise: NoiseModel) -> np.ndarray:
    """Per-pixel factor (>= 1) by which the residual's variance exceeds the model, from a recording.

    Parameters
    ----------
    taps : [T, 4, H, W]
        Frames of one camera pose (a still camera), T >= 8; saturated taps are left out.
    noise : NoiseModel

    Returns
    -------
    float32 [H, W]
        ``max(median(z^2) / 0.4549, 1)`` over the frames and the pixel's 3 x 3
        neighbourhood (9 T samples), z the residual over the model's sigma
        (0.4549 is the median of chi-square with one degree of freedom): robust
        to the minority of frames in which something moves through a pixel.

    Notes
    -----
    For the noise the model leaves out (the shot noise of charge removed by
    background suppression under ambient light, :class:`NoiseModel`). It is
    the still scene's factor: on a person in front, whose share of ambient
    light differs, it is only approximate.
    """
    taps = np.asarray(taps)
    if taps.ndim != 4 or taps.shape[1] != 4 or taps.shape[0] < 8:
        raise ValueError(f"variance_scale_map needs [T >= 8, 4, H, W] taps, got shape {taps.shape}")
    residual, sigma = tap_residual_sigma(taps, noise)
    z2 = np.where(np.any(taps >= 65535, axis=1), np.nan, (residual / sigma) ** 2).astype(np.float32)
    pad = np.pad(z2, ((0, 0), (1, 1), (1, 1)), constant_values=np.nan)
    h, w = z2.shape[1:]
    pooled = np.concatenate([pad[:, dv:dv + h, du:du + w] for dv in range(3) for du in range(3)])   # [9T, H, W]
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        med = np.nanmedian(pooled, axis=0)
    return np.maximum(np.nan_to_num(med / 0.4549, nan=1.0), 1.0).astype(np.float32)


def pixel_flags(taps: np.ndarray, decoded, noise: NoiseModel | None = None,
                params: FlagParams = FlagParams(), variance_scale=None) -> np.ndarray:
    """Flags of every pixel (see the module's table).

    Parameters
    ----------
    taps : uint16 [4, H, W] or [T, 4, H, W]
        Tap samples [DN].
    decoded : rimproc.decode.Decoded
        :func:`rimproc.decode.decode` of ``taps`` (phase, amplitude, validity, saturation).
    noise : NoiseModel, optional
        Without it ``tap_inconsistent`` is never set, ``low_amplitude`` is the
        decoder's amplitude threshold and ``near_wrap`` uses ``wrap_margin_rad``.
    params : FlagParams
    variance_scale : float [H, W], optional
        Per-pixel factor on the model's variance (:func:`variance_scale_map`).

    Returns
    -------
    uint8 [H, W] or [T, H, W]
    """
    taps = np.asarray(taps)
    if taps.ndim not in (3, 4) or taps.shape[-3] != 4:
        raise ValueError(f"taps must be [4,H,W] or [T,4,H,W], got shape {taps.shape}")
    saturated = np.asarray(decoded.saturated, bool)
    invalid = ~np.asarray(decoded.valid, bool)
    phase = np.asarray(decoded.phase_rad, np.float32)
    flags = np.where(saturated, np.uint8(SATURATED), np.uint8(0))
    flags |= np.where(invalid, np.uint8(INVALID), np.uint8(0))
    if noise is None:
        low = invalid & ~saturated
        margin = np.float32(params.wrap_margin_rad)
    else:
        residual, sigma = tap_residual_sigma(taps, noise, variance_scale)
        flags |= np.where(~saturated & (np.abs(residual) > np.float32(params.tap_z) * sigma),
                          np.uint8(TAP_INCONSISTENT), np.uint8(0))
        # |I + iQ| = 2 A; each of I, Q has variance ~ sum(v) / 2
        sigma_component = sigma / np.float32(math.sqrt(2.0))
        snr = 2.0 * np.asarray(decoded.amplitude, np.float32) / sigma_component
        low = ~saturated & (snr < np.float32(params.snr_min))
        margin = np.float32(params.wrap_sigmas) / np.maximum(snr, np.float32(1e-6))   # sigma_phi ~ 1 / snr
    flags |= np.where(low, np.uint8(LOW_AMPLITUDE), np.uint8(0))
    near = ~saturated & ((phase < margin) | (phase > np.float32(2 * np.pi) - margin))
    flags |= np.where(near, np.uint8(NEAR_WRAP), np.uint8(0))
    return flags.astype(np.uint8)


def flag_counts(flags: np.ndarray, bits: dict | None = None) -> dict[str, int]:
    """Pixels (over all frames) with each bit set, by flag name, and ``any``."""
    bits = FLAG_BITS if bits is None else bits
    f = np.asarray(flags)
    out = {name: int(np.count_nonzero(f & np.uint8(bit))) for name, bit in bits.items()}
    out["any"] = int(np.count_nonzero(f))
    return out


def flag_bits_of(attrs) -> dict[str, int]:
    """Flag name -> bit from a ``/flags`` dataset's attributes (the integer ones that are powers of two)."""
    out = {}
    for k, v in attrs.items():
        if isinstance(v, (bool, np.bool_)) or np.asarray(v).dtype.kind not in "iu":
            continue
        try:
            b = int(np.asarray(v).item())
        except (TypeError, ValueError):
            continue
        if b > 0 and b & (b - 1) == 0 and b < 256:
            out[str(k)] = b
    return out


def skip_bits(keep: str | None, default: int = DEFAULT_SKIP) -> int:
    """The bits to skip that a ``keep`` choice leaves of ``default``: None = ``default``, ``"all"`` = 0,
    else a comma-separated list of flag names kept (ValueError naming an unknown one)."""
    if keep is None:
        return default
    if keep == "all":
        return 0
    names = [n.strip() for n in keep.split(",") if n.strip()]
    unknown = [n for n in names if n not in FLAG_BITS]
    if unknown:
        raise ValueError(f"unknown flag {unknown[0]!r} (flags: {', '.join(FLAG_BITS)})")
    bits = 0
    for n in names:
        bits |= FLAG_BITS[n]
    return default & ~bits


def skip_flagged(distance_m: np.ndarray, flags: np.ndarray | None, skip: int = DEFAULT_SKIP) -> np.ndarray:
    """``distance_m`` with NaN where any of the ``skip`` bits is set (a copy; unchanged without flags)."""
    d = np.asarray(distance_m)
    if flags is None or not skip:
        return d
    return np.where((np.asarray(flags) & np.uint8(skip)) != 0, np.asarray(np.nan, d.dtype), d)
