"""Static background model of a range sequence: per-pixel mean and variance, foreground masks.

References
----------
Kahlmann, Remondino, Guillaume: seed paper, section 4.2 (threshold filter) and
4.3.3.1 (the background is the per-pixel mean range and variance of the sequence).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Background", "BackgroundParams", "background_from_frames", "OnlineBackground", "foreground_mask"]


@dataclass(frozen=True)
class BackgroundParams:
    """Choices of the background model and of the foreground test.

    Attributes
    ----------
    k_sigma : float
        A pixel is foreground when ``|r - mean| > k_sigma * sigma`` ...
    min_difference_m : float
        ... and ``|r - mean| > min_difference_m`` [m].
    clip_sigma : float or None
        None: the seed's plain mean and variance over all frames. A number:
        the mean and variance are re-estimated (twice) from the samples within
        ``clip_sigma`` standard deviations (and within ``min_difference_m``) of
        the current mean, starting from the mean and standard deviation of a
        Gaussian through the ``start_percentile`` and ``start_percentile - 15``
        percentiles of the pixel's ranges (people are in front of the
        background), so people
        passing through or staying on a pixel neither pull its mean nor
        inflate its variance.
    min_sigma_m : float
        Floor on the per-pixel standard deviation [m] (a pixel seen with the
        same value in every frame would otherwise flag any noise).
    start_percentile : float
        Percentile of a pixel's ranges that starts the sigma clipping.
    near_clip_sigma : float or None
        With ``clip_sigma``: samples nearer than the mean by more than this
        many standard deviations are dropped too (the window is one-sided
        towards the camera, where people are), and the mean and variance of
        the kept samples are corrected for that truncation of the Gaussian.
        A person seated for half a sequence 0.2-0.3 m in front of a chair is
        otherwise inside the symmetric window (``max(clip_sigma sigma,
        min_difference_m)``) and pulls the mean towards them while inflating
        sigma, so the person stops being foreground. 1 sigma leaks 2 % of a
        person 3 sigma in front; the start from the percentiles is biased
        towards the person when they hold more than 5 % of the frames, and
        six iterations bring a 40 % share within 1 cm of the background for
        an 8 cm noise (tests). None: symmetric window.
    """

    k_sigma: float = 3.0
    min_difference_m: float = 0.15
    clip_sigma: float | None = 3.0
    min_sigma_m: float = 0.005
    start_percentile: float = 95.0
    near_clip_sigma: float | None = 1.0


@dataclass(frozen=True)
class Background:
    """Per-pixel background range statistics.

    Attributes
    ----------
    mean_m : (H, W) float
        Mean range [m]; NaN where no valid sample was seen.
    var_m2 : (H, W) float
        Variance of the range [m^2].
    count : (H, W) int
        Number of valid samples used.
    """

    mean_m: np.ndarray
    var_m2: np.ndarray
    count: np.ndarray

    @property
    def sigma_m(self) -> np.ndarray:
        """Per-pixel standard deviation [m]."""
        return np.sqrt(self.var_m2)


def _valid(frames: np.ndarray) -> np.ndarray:
    return np.isfinite(frames) & (frames > 0)


def _masked_mean_var(frames: np.ndarray, use: np.ndarray):
    n = use.sum(axis=0)
    x = np.where(use, frames, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = x.sum(axis=0) / n
        var = np.where(use, (frames - mean) ** 2, 0.0).sum(axis=0) / np.maximum(n - 1, 1)
    mean = np.where(n > 0, mean, np.nan)
    return mean, var, n


def background_from_frames(distance_m: np.ndarray, params: BackgroundParams = BackgroundParams()) -> Background:
    """Per-pixel mean and variance of range over a sequence (the seed's background).

    Parameters
    ----------
    distance_m : (T, H, W) float
        Radial distance images [m]; NaN or <= 0 marks an invalid pixel.
    params : BackgroundParams

    Returns
    -------
    Background

    Notes
    -----
    ``mean = sum_t r_t / n``, ``var = sum_t (r_t - mean)^2 / (n - 1)`` over the
    valid samples of each pixel. With ``params.clip_sigma`` the estimate is
    repeated six times over the samples with ``|r - mean| <= max(clip_sigma*sigma,
    min_difference_m)`` (sigma clipping, started from the far
    ``start_percentile`` percentile), which removes people who pass through
    or stay for most of the sequence (up to ``start_percentile`` percent of it).
    With ``near_clip_sigma = c`` samples below ``mean - c sigma`` are dropped
    as well and the kept samples' moments corrected for the truncation:
    ``sigma^2 = var_kept / (1 - c lam - lam^2)``, ``mean = mean_kept - sigma lam``,
    ``lam = phi(c) / Phi(c)``.
    """
    frames = np.asarray(distance_m, dtype=np.float64)
    if frames.ndim != 3:
        raise ValueError(f"distance_m must be (T, H, W), got {frames.shape}")
    use = _valid(frames)
    mean, var, n = _masked_mean_var(frames, use)
    if params.clip_sigma is not None:
        # start from a high percentile: people are in front of the background, so a pixel's background is
        # its far range even when someone stands on it for most of the sequence
        from scipy.stats import norm

        with np.errstate(invalid="ignore"):
            samples = np.where(use, frames, np.nan)
            from rimproc.nanstats import nanpercentile_axis0

            far, mid = nanpercentile_axis0(samples, [params.start_percentile, params.start_percentile - 15.0])
        # the far mode's spread from two of its quantiles, and its mean from the far one (Gaussian noise)
        z_far, z_mid = norm.ppf(params.start_percentile / 100.0), norm.ppf(params.start_percentile / 100.0 - 0.15)
        sigma0 = (far - mid) / (z_far - z_mid)
        sigma0 = np.where(np.isfinite(sigma0), np.maximum(sigma0, params.min_sigma_m), params.min_sigma_m)
        far = far - z_far * sigma0
        mean = np.where(np.isfinite(far), far, mean)
        var = sigma0 ** 2
        c = params.near_clip_sigma
        if c is not None:
            # lower truncation of a Gaussian at mean - c sigma: kept mean mu + sigma lam, variance
            # sigma^2 (1 - c lam - lam^2), lam = phi(c) / Phi(c)
            lam = norm.pdf(c) / norm.cdf(c)
            var_factor = 1.0 - c * lam - lam ** 2
        for _ in range(6):
            sigma = np.sqrt(np.maximum(var, params.min_sigma_m ** 2))
            tol = np.maximum(params.clip_sigma * sigma, params.min_difference_m)
            with np.errstate(invalid="ignore"):
                keep = use & (np.abs(frames - mean) <= tol)
                if c is not None:
                    keep &= frames - mean >= -c * sigma
            m_k, v_k, n = _masked_mean_var(frames, keep)
            if c is not None:
                v_k = v_k / var_factor
                m_k = m_k - np.sqrt(v_k) * lam
            mean = np.where(n > 0, m_k, mean)
            var = np.where(n > 1, v_k, var)
    var = np.maximum(var, params.min_sigma_m ** 2)
    return Background(mean, var, n.astype(np.int64))


class OnlineBackground:
    """Running (Welford) mean and variance over the first frames of a recording.

    For real recordings whose first ``N`` frames show the empty scene.

    Examples
    --------
    >>> acc = OnlineBackground((2, 3))
    >>> acc.update(np.ones((2, 3))); acc.update(np.full((2, 3), 3.0))
    >>> float(acc.result().mean_m[0, 0])
    2.0
    """

    def __init__(self, shape: tuple[int, int], min_sigma_m: float = BackgroundParams.min_sigma_m):
        self._n = np.zeros(shape, dtype=np.int64)
        self._mean = np.zeros(shape)
        self._m2 = np.zeros(shape)
        self._min_sigma_m = min_sigma_m

    def update(self, distance_m: np.ndarray) -> None:
        """Add one frame (H, W) [m]; invalid pixels (NaN, <= 0) are skipped."""
        r = np.asarray(distance_m, dtype=np.float64)
        ok = _valid(r)
        self._n += ok
        delta = np.where(ok, r - self._mean, 0.0)
        self._mean += np.where(ok, delta / np.maximum(self._n, 1), 0.0)
        self._m2 += np.where(ok, delta * (r - self._mean), 0.0)

    def result(self) -> Background:
        """The background of the frames seen so far."""
        n = self._n
        mean = np.where(n > 0, self._mean, np.nan)
        var = np.maximum(self._m2 / np.maximum(n - 1, 1), self._min_sigma_m ** 2)
        return Background(mean, var, n.copy())


def foreground_mask(distance_m: np.ndarray, background: Background,
                    params: BackgroundParams = BackgroundParams()) -> np.ndarray:
    """Pixels that differ from the background: ``|r - mean| > k sigma`` and ``> min difference``.

    Parameters
    ----------
    distance_m : (H, W) float
        One range image [m].
    background : Background
    params : BackgroundParams

    Returns
    -------
    (H, W) bool
        True for foreground. Invalid pixels (NaN, <= 0) and pixels with no
        background estimate are never foreground.

    References
    ----------
    Seed paper, section 4.2.
    """
    r = np.asarray(distance_m, dtype=np.float64)
    diff = np.abs(r - background.mean_m)
    with np.errstate(invalid="ignore"):
        fg = (diff > params.k_sigma * background.sigma_m) & (diff > params.min_difference_m)
    return fg & _valid(r) & np.isfinite(background.mean_m)
