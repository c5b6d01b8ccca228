"""Warm-up drift model: offset plus exponential in the time since power-on, for distance and intensity.

``y(t) = a + b exp(-t / tau)``: ``a`` is the warmed-up level, ``b exp(-t/tau)``
the transient that the correction removes (a warmed-up calibration already
holds ``a``). The sensor is *stable after* ``t_s = tau ln(|b| / eps)``, the
time from which the remaining drift stays below ``eps`` (2 mm).

References
----------
Kahlmann, Remondino, Guillaume, sec. 3.1 and Fig. 3 (warm-up of the SR-2:
12-20 min, ~10 cm; SR-3000: ~6 min, ~5 cm).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["ExpDrift", "WarmupModel", "fit_exponential", "fit_warmup", "drift_series",
           "stable_after_from_curve", "STABLE_THRESHOLD_M"]

#: Remaining drift below which the sensor counts as stable [m].
STABLE_THRESHOLD_M = 0.002


@dataclass(frozen=True)
class ExpDrift:
    """``y(t) = offset + amplitude * exp(-t / tau_s)``; standard deviations beside each value."""

    offset: float
    amplitude: float
    tau_s: float
    offset_std: float = float("nan")
    amplitude_std: float = float("nan")
    tau_s_std: float = float("nan")
    rms: float = float("nan")

    def transient(self, time_s) -> np.ndarray:
        """``amplitude * exp(-t / tau)`` (the part a correction removes)."""
        return self.amplitude * np.exp(-np.asarray(time_s, dtype=float) / self.tau_s)

    def __call__(self, time_s) -> np.ndarray:
        return self.offset + self.transient(time_s)

    def stable_after_s(self, threshold: float) -> float:
        """Time [s] after which ``|transient| < threshold``: ``tau ln(|b| / eps)``, 0 when already below."""
        if abs(self.amplitude) <= threshold:
            return 0.0
        return float(self.tau_s * np.log(abs(self.amplitude) / threshold))


@dataclass(frozen=True)
class WarmupModel:
    """Distance [m] and intensity drift of a sensor after power-on.

    Attributes
    ----------
    distance : ExpDrift
        Units m.
    intensity : ExpDrift or None
        Units of the recording's intensity (DN).
    threshold_m : float
        "Stable" threshold [m].
    """

    distance: ExpDrift
    intensity: ExpDrift | None
    threshold_m: float = STABLE_THRESHOLD_M

    @property
    def stable_after_s(self) -> float:
        """Time since power-on [s] after which the remaining distance drift is below ``threshold_m``."""
        return self.distance.stable_after_s(self.threshold_m)

    def as_section(self) -> dict:
        """The calibration file's ``warmup`` section."""
        d = {"model": "y(t) = offset + amplitude * exp(-t / tau_s), t = time since power-on [s]; "
                      "the correction subtracts amplitude * exp(-t / tau_s)",
             "distance_m": {k: float(v) for k, v in asdict(self.distance).items()},
             "intensity": ({k: float(v) for k, v in asdict(self.intensity).items()}
                           if self.intensity is not None else None),
             "time_constant_s": float(self.distance.tau_s),
             "stable_threshold_m": float(self.threshold_m),
             "stable_after_s": float(self.stable_after_s)}
        return d

    @classmethod
    def from_section(cls, sec: dict, path=None) -> "WarmupModel":
        """Inverse of :meth:`as_section` (InputError when malformed)."""
        from rimproc.errors import input_error
        try:
            dist = _drift(sec["distance_m"], "distance_m")
            inten = sec.get("intensity")
            inten = _drift(inten, "intensity") if inten else None
            threshold = _number(sec.get("stable_threshold_m", STABLE_THRESHOLD_M), "stable_threshold_m")
            if threshold <= 0:
                raise ValueError(f"stable_threshold_m must be positive, got {threshold}")
            return cls(dist, inten, threshold)
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            what = f"missing key {exc}" if isinstance(exc, KeyError) else str(exc)
            raise input_error(path, f"malformed warmup section: {what}") from None


def _number(v, name: str) -> float:
    if isinstance(v, (bool, str, bytes)) or v is None:
        raise ValueError(f"{name} must be a number, got {v!r}")
    return float(v)


def _drift(d, name: str) -> ExpDrift:
    """An :class:`ExpDrift` from its file form: offset, amplitude and tau_s finite (tau_s > 0); stds may be NaN."""
    if not isinstance(d, dict):
        raise ValueError(f"{name} must be a mapping, got {d!r}")
    known = {f for f in ExpDrift.__dataclass_fields__}
    unknown = sorted(set(d) - known)
    if unknown:
        raise ValueError(f"{name} has unknown keys {unknown}")
    values = {k: _number(v, f"{name}.{k}") for k, v in d.items()}
    for k in ("offset", "amplitude", "tau_s"):
        if k not in values or not np.isfinite(values[k]):
            raise ValueError(f"{name}.{k} must be a finite number, got {values.get(k)!r}")
    if values["tau_s"] <= 0:
        raise ValueError(f"{name}.tau_s must be positive, got {values['tau_s']}")
    return ExpDrift(**values)


def fit_exponential(time_s: np.ndarray, y: np.ndarray) -> ExpDrift:
    """Least-squares fit of ``y = a + b exp(-t / tau)`` (scipy ``curve_fit``).

    Parameters
    ----------
    time_s : (n,) float
        Time since power-on [s].
    y : (n,) float
        Drifting quantity.

    Returns
    -------
    ExpDrift
        With standard deviations from the fit covariance and the residual RMS.

    Notes
    -----
    Start values: ``a`` the mean of the last 10 % of the samples, ``b = y_0 - a``,
    ``tau`` the time where ``|y - a|`` first falls below ``|b| / e``. ``tau`` is
    fitted as ``ln tau`` so it stays positive.
    """
    from scipy.optimize import curve_fit

    t = np.asarray(time_s, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(t) & np.isfinite(y)
    t, y = t[ok], y[ok]
    if t.size < 4:
        raise ValueError("at least 4 samples are needed for a warm-up fit")
    n_tail = max(2, t.size // 10)
    a0 = float(np.mean(y[-n_tail:]))
    b0 = float(y[0] - a0)
    below = np.flatnonzero(np.abs(y - a0) < abs(b0) / np.e)
    tau0 = float(max(t[below[0]] - t[0], (t[-1] - t[0]) / 50)) if below.size else float(t[-1] - t[0]) / 3
    tau0 = max(tau0, 1e-3)

    def f(tt, a, b, log_tau):
        return a + b * np.exp(-tt / np.exp(log_tau))

    p, cov = curve_fit(f, t, y, p0=[a0, b0 * np.exp(t[0] / tau0), np.log(tau0)], maxfev=20000)
    std = np.sqrt(np.clip(np.diag(cov), 0, None)) if np.all(np.isfinite(cov)) else np.full(3, np.nan)
    tau = float(np.exp(p[2]))
    rms = float(np.sqrt(np.mean((f(t, *p) - y) ** 2)))
    return ExpDrift(float(p[0]), float(p[1]), tau, float(std[0]), float(std[1]), float(tau * std[2]), rms)


def drift_series(distance_m: np.ndarray, intensity: np.ndarray | None = None):
    """Per-frame common-mode distance (and intensity) of a static scene.

    Parameters
    ----------
    distance_m : (T, H, W) float
        NaN where invalid.
    intensity : (T, H, W) float, optional

    Returns
    -------
    distance_series_m : (T,) float
        Mean over the pixels valid in every frame of ``D_t,p - median_t D_t,p``
        plus the median over those pixels of ``median_t D_t,p`` (so the level
        stays a distance and the pixel set cannot bias it).
    intensity_series : (T,) float or None
        Mean intensity over the same pixels.
    """
    d = np.asarray(distance_m, dtype=float)
    ok = np.all(np.isfinite(d), axis=0)
    if not ok.any():
        raise ValueError("no pixel is valid in every frame")
    px = d[:, ok]
    med = np.median(px, axis=0)
    series = np.mean(px - med[None], axis=1) + float(np.median(med))
    inten = None
    if intensity is not None:
        inten = np.mean(np.asarray(intensity, dtype=float)[:, ok], axis=1)
    return series, inten


def fit_warmup(time_s: np.ndarray, distance_series_m: np.ndarray, intensity_series: np.ndarray | None = None,
               threshold_m: float = STABLE_THRESHOLD_M) -> WarmupModel:
    """Fit the warm-up model to per-frame series (see :func:`drift_series`).

    Parameters
    ----------
    time_s : (T,) float
        Time since power-on [s].
    distance_series_m : (T,) float
    intensity_series : (T,) float, optional
    threshold_m : float

    Returns
    -------
    WarmupModel
    """
    dist = fit_exponential(time_s, distance_series_m)
    inten = fit_exponential(time_s, intensity_series) if intensity_series is not None else None
    return WarmupModel(dist, inten, threshold_m)


def stable_after_from_curve(time_s: np.ndarray, drift_m: np.ndarray, threshold_m: float = STABLE_THRESHOLD_M,
                            final_m: float | None = None) -> float:
    """Time after which ``|drift - final| < threshold`` holds for every later sample, linearly interpolated.

    Parameters
    ----------
    time_s : (n,) float
        Increasing times [s].
    drift_m : (n,) float
        Drift curve [m] (e.g. the simulator's ``truth/sensor/drift_m``).
    threshold_m : float
    final_m : float, optional
        Warmed-up level; the last sample when not given.

    Returns
    -------
    float
        Seconds; 0 when the curve never leaves the band, the last time when it never settles.
    """
    t = np.asarray(time_s, dtype=float)
    dev = np.abs(np.asarray(drift_m, dtype=float) - (drift_m[-1] if final_m is None else final_m))
    outside = np.flatnonzero(dev >= threshold_m)
    if outside.size == 0:
        return float(t[0]) if t[0] > 0 else 0.0
    i = int(outside[-1])
    if i + 1 >= t.size:
        return float(t[-1])
    # crossing between sample i (outside) and i + 1 (inside)
    f = (dev[i] - threshold_m) / (dev[i] - dev[i + 1]) if dev[i] != dev[i + 1] else 0.0
    return float(t[i] + f * (t[i + 1] - t[i]))
