"""Least-squares fit of a sharply imaged disc (an LED seen without blur) to its pixels.

The intensity-weighted centroid of a flat disc only a few pixels wide locks
to the pixel grid: each pixel on the rim reports the light of the part it
covers at its own centre, not at the centre of that part. Fitting the
disc's pixel-coverage model instead -- an ellipse of unknown centre, size
and orientation, integrated over every pixel's area -- takes the position of
the rim inside the rim pixels into account and removes that error.

References
----------
Luhmann, Robson, Kyle, Boehm: "Close-Range Photogrammetry and 3D Imaging",
sec. 5.4.2 (centroid operators and their errors, least-squares template
matching of target images).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DiscFitParams", "disc_coverage", "fit_disc"]


@dataclass(frozen=True)
class DiscFitParams:
    """Settings of :func:`fit_disc`.

    Attributes
    ----------
    subsamples : int
        Sub-pixel samples a side of the pixel-coverage integral (``n**2`` a pixel).
    max_shift_px : float
        A fit whose centre moved further than this from the starting centroid
        is rejected (the starting centroid is kept) [px].
    min_radius_px : float
        Smallest semi-axis the fit may reach [px].
    max_sigma_px : float
        A fit whose centre's standard deviation (its own estimate,
        ``sqrt(trace(C) / 2)``) exceeds this is rejected [px]: an
        ill-determined fit (a plain centroid errs by a few hundredths of a pixel).
    min_semi_axis_px : float
        A fit whose smaller semi-axis is below this is rejected [px]: the
        parameters are then hardly determined by the few pixels the
        disc covers. On simulated discs (32 x 32 sub-sampled, 500 e- flux,
        1 e- noise) the fit beats the centroid from 0.8 px on (0.006 against
        0.019 px RMS) and loses to it below 0.6 px (0.022 against 0.019).
    """

    subsamples: int = 8
    max_shift_px: float = 0.5
    min_radius_px: float = 0.2
    min_semi_axis_px: float = 0.7
    max_sigma_px: float = 0.1


def disc_coverage(shape_hw: tuple[int, int], origin_vu: tuple[int, int], centre_uv, axes,
                  subsamples: int = 8) -> np.ndarray:
    """Fraction of each pixel of a patch that an ellipse covers.

    Parameters
    ----------
    shape_hw : (2,) int
        Patch shape (rows, columns).
    origin_vu : (2,) int
        Image row and column of the patch's first pixel.
    centre_uv : (2,) float
        Ellipse centre (u, v) [px]; pixel centres at integers.
    axes : (2, 2) float
        ``A``: the ellipse is ``{c + A y : |y| <= 1}`` [px].
    subsamples : int
        Sub-samples a side of each pixel.

    Returns
    -------
    (H, W) float in [0, 1]

    Notes
    -----
    Each sub-sample counts ``clip(0.5 - d / h, 0, 1)``, ``d`` its radial
    distance outside the rim (``|x - c| (1 - 1 / |A^-1 (x - c)|)``) and ``h``
    the sub-sample spacing: a box-filtered rim, so the coverage changes
    continuously with the parameters (a least-squares fit needs derivatives).
    """
    h, w = shape_hw
    n = int(subsamples)
    off = (np.arange(n) + 0.5) / n - 0.5
    u = origin_vu[1] + np.arange(w)[:, None] + off[None, :]  # (W, n)
    v = origin_vu[0] + np.arange(h)[:, None] + off[None, :]  # (H, n)
    du = (u - centre_uv[0]).reshape(1, 1, w, n)
    dv = (v - centre_uv[1]).reshape(h, n, 1, 1)
    inv = np.linalg.inv(np.asarray(axes, float))
    y0 = inv[0, 0] * du + inv[0, 1] * dv
    y1 = inv[1, 0] * du + inv[1, 1] * dv
    rho = np.sqrt(y0 * y0 + y1 * y1)
    dist = np.sqrt(du * du + dv * dv) * (1.0 - 1.0 / np.maximum(rho, 1e-12))
    cov = np.clip(0.5 - dist * n, 0.0, 1.0)
    return cov.mean(axis=(1, 3))


def _axes(a11: float, a21: float, a22: float) -> np.ndarray:
    return np.array([[a11, 0.0], [a21, a22]])


def fit_disc(patch: np.ndarray, origin_vu: tuple[int, int], centre_uv, second_moments_px2: np.ndarray,
             flux: float, params: DiscFitParams = DiscFitParams(), mask: np.ndarray | None = None,
             with_covariance: bool = False):
    """Centre of a flat disc image by least squares on its pixel-coverage model.

    Parameters
    ----------
    patch : (H, W) float
        Background-subtracted intensity around the spot (other spots excluded).
    origin_vu : (2,) int
        Image row and column of ``patch[0, 0]``.
    centre_uv : (2,) float
        Starting centre (the intensity-weighted centroid) [px].
    second_moments_px2 : (2, 2) float
        Light-weighted second moments of the spot about its centroid [px^2]
        (start of the shape: a flat ellipse ``A`` has moments ``A A^T / 4``,
        plus 1/12 px^2 of the pixel box).
    flux : float
        Sum of the spot's light (start of the amplitude).
    params : DiscFitParams
    mask : (H, W) bool, optional
        Pixels the fit uses (default all): leave out those of neighbouring spots.
    with_covariance : bool
        Also return the centre's covariance.

    Returns
    -------
    centre : (2,) float or None
        Fitted ellipse centre (u, v) [px]; None when the fit fails, leaves
        the ``max_shift_px`` neighbourhood of the start, ends smaller than
        ``min_semi_axis_px`` or less precise than ``max_sigma_px``.
    covariance : (2, 2) float or None
        Only with ``with_covariance``: the centre's a-posteriori covariance
        ``s^2 (J^T J)^-1`` [px^2], ``s^2`` the residuals' variance over
        their degrees of freedom (pixels less the nine parameters) and ``J``
        the Jacobian at the solution. It holds the fit's noise only: the
        sensor's fixed pattern (PRNU) and the model's approximations add to
        the centre's real error (the bundle adjustment's variance components
        take that up).

    Notes
    -----
    Model: ``I_i = b_0 + b_u du_i + b_v dv_i + F c_i(u, v, A) / (pi |det A|)``,
    ``c_i`` the coverage of pixel i (:func:`disc_coverage`), ``F`` the flux
    and ``b`` a residual background plane (a closely lit board slopes
    steeply under a spot); nine parameters by a trust-region least-squares
    fit (SciPy).
    The disc's own perspective (its far half imaged smaller than its near
    half) shifts the ellipse's centre from the image of the disc's centre by
    ``~ f (r / Z)^2 tan(theta)`` (a few thousandths of a pixel for a 10 mm
    LED at 1 m); that is left to the adjustment's residuals.
    """
    from scipy.optimize import least_squares

    fail = (None, None) if with_covariance else None
    patch = np.asarray(patch, dtype=float)
    use = np.ones(patch.shape, bool) if mask is None else np.asarray(mask, bool)
    if use.sum() < 8:
        return fail
    c0 = np.asarray(centre_uv, dtype=float)
    m = 4.0 * (np.asarray(second_moments_px2, float) - np.eye(2) / 12.0)
    try:
        L = np.linalg.cholesky(m)
    except np.linalg.LinAlgError:
        r = max(np.sqrt(max(np.trace(m), 0.0) / 2.0), 0.5)
        L = np.diag([r, r])
    L[0, 0], L[1, 1] = max(L[0, 0], params.min_radius_px), max(L[1, 1], params.min_radius_px)
    x0 = np.array([c0[0], c0[1], L[0, 0], L[1, 0], L[1, 1], max(flux, 1e-12), 0.0, 0.0, 0.0])
    scale = max(float(np.abs(patch).max()), 1e-12)
    n = params.subsamples
    vv, uu = np.mgrid[0:patch.shape[0], 0:patch.shape[1]]
    du, dv = uu + origin_vu[1] - c0[0], vv + origin_vu[0] - c0[1]

    def residual(x):
        A = _axes(x[2], x[3], x[4])
        disc = x[5] * disc_coverage(patch.shape, origin_vu, x[:2], A, n) / (np.pi * abs(x[2] * x[4]))
        return (x[6] + x[7] * du + x[8] * dv + disc - patch)[use] / scale

    inf = np.inf
    lo = np.array([c0[0] - 2.0, c0[1] - 2.0, params.min_radius_px, -inf, params.min_radius_px, 0.0, -inf, -inf, -inf])
    hi = np.array([c0[0] + 2.0, c0[1] + 2.0, inf, inf, inf, inf, inf, inf, inf])
    try:
        res = least_squares(residual, np.clip(x0, lo + 1e-9, hi - 1e-9), bounds=(lo, hi), method="trf",
                            x_scale="jac", diff_step=1e-4, xtol=1e-10, ftol=1e-12, gtol=1e-12)
    except (ValueError, np.linalg.LinAlgError):
        return fail
    if not res.success or not np.all(np.isfinite(res.x)):
        return fail
    c = res.x[:2]
    if np.linalg.norm(c - c0) > params.max_shift_px:
        return fail
    if np.linalg.svd(_axes(*res.x[2:5]), compute_uv=False)[-1] < params.min_semi_axis_px:
        return fail
    dof = res.fun.size - res.x.size
    try:
        # residuals and Jacobian share the 1 / scale, which cancels
        cov = np.linalg.inv(res.jac.T @ res.jac)[:2, :2] * (float(res.fun @ res.fun) / dof if dof > 0 else np.nan)
    except np.linalg.LinAlgError:
        return fail
    if not (np.all(np.isfinite(cov)) and cov[0, 0] > 0 and cov[1, 1] > 0
            and np.trace(cov) / 2.0 <= params.max_sigma_px ** 2):
        return fail
    return (c, cov) if with_covariance else c
