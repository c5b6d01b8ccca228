"""Variance components of the image observations: what the detector's own precision estimates are worth.

The disc fit (:func:`rimproc.calib.disc_fit.fit_disc`) estimates each LED
centre's standard deviation from its own residuals. That estimate follows
the real error closely in its ratios (a bright, large, near disc is placed
several times better than a faint far one) but not in its scale: the
sensor's fixed pattern (PRNU), the background under the spot and the model's
approximations add an error the fit's residuals cannot see. Centres the fit
refused (the plain centroid kept) have no estimate at all. The image
coordinates' variances are therefore modelled as

    sigma_n^2 = theta_own * s_n^2 + theta_floor        (centres with an estimate s_n)
    sigma_n^2 = theta_unestimated                       (centres without)

and the three components are estimated from the adjustment's own residuals
with Förstner's iterative estimator,

    theta_k <- theta_k * (sum_n p_n^2 q_kn |v_n|^2) / (sum_n r_n p_n q_kn),

``p_n = w_n / sigma_n^2`` the weight (Huber's ``w_n`` included), ``q_kn`` the
component's cofactor of observation n, ``v_n`` its residual and ``r_n`` its
redundancy number (both image coordinates). At convergence each group of
observations has a variance factor of one: weights proportional to the
real precisions, so the estimate is the best linear one the data allow, and
OpenCV's equal-weight estimator is no longer its peer in precision.
It is used with ``BundleOptions(image_weights="components")``.

References
----------
Förstner, W. (1979): "Ein Verfahren zur Schätzung von Varianz- und
Kovarianzkomponenten", Allgemeine Vermessungs-Nachrichten 86, 446-453.
Koch, K.-R.: "Parameter Estimation and Hypothesis Testing in Linear Models",
sec. 3.6 (estimation of variance components).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from rimproc.calib.bundle.opencv_peer import calibrate_opencv
from rimproc.calib.bundle.solution import robust_residual_sigma
from rimproc.calib.bundle.weighted import adjust_with_fixed_weights

__all__ = ["COMPONENTS", "adjust_with_variance_components"]

#: Names of the components, in the order of their cofactor rows.
COMPONENTS = ("own", "floor", "unestimated")


def _cofactors(uv_sigma_px: np.ndarray) -> np.ndarray:
    """(3, N) cofactors ``q_kn`` of the components (zero where a component does not apply)."""
    s = np.asarray(uv_sigma_px, float)
    has = np.isfinite(s)
    return np.stack([np.where(has, s, 0.0) ** 2, has.astype(float), (~has).astype(float)])


def adjust_with_variance_components(obs, options, initial=None, max_iterations: int = 20, tolerance: float = 0.01):
    """Bundle adjustment weighted by the image observations' estimated variance components.

    Parameters
    ----------
    obs : Observations
        With ``uv_sigma_px`` (the detector's own standard deviations, NaN where it has none).
    options : BundleOptions
        ``centroid_sigma_px`` is ignored (the components set the weights).
    initial : OpenCVSolution, optional
    max_iterations : int
        Re-adjustments at most.
    tolerance : float
        Stop when no component changes by more than this fraction.

    Returns
    -------
    BundleSolution
        The last adjustment, with ``variance_components``: the components'
        standard deviations (``own``: the scale of the detector's sigma,
        dimensionless; ``floor_px``, ``unestimated_px`` [px]), the
        observations in each group, the iterations and whether they
        converged.
    """
    t0 = time.perf_counter()
    q = _cofactors(obs.uv_sigma_px)
    used = q.sum(axis=1) > 0
    init = initial if initial is not None else calibrate_opencv(obs)
    # start: the detector's sigma as given, a floor and the unestimated centres at the robust
    # spread of the equal-weight (OpenCV) residuals
    sig = np.asarray(obs.uv_sigma_px, float)
    spread = robust_residual_sigma(obs, init)
    theta = np.array([1.0, (0.5 * spread) ** 2, spread ** 2])
    theta[~used] = 0.0
    theta0 = theta.copy()
    inner = dataclasses.replace(options, image_weights="given", redundancy_numbers=True)

    def solve(sigma):
        opts = dataclasses.replace(inner, centroid_sigma_px=float(np.median(sigma)))
        return adjust_with_fixed_weights(obs.with_uv_sigma(sigma), opts, init)

    converged = False
    it = 0
    for it in range(1, max_iterations + 1):
        var = theta @ q
        sol = solve(np.sqrt(var))
        v2 = np.sum(sol.residuals_px ** 2, axis=1)
        e = np.sqrt(v2 / var)
        k = options.huber_k
        w = np.ones_like(e) if not k else np.where(e <= k, 1.0, k / np.maximum(e, 1e-300))
        p = w / var
        num = (q * p ** 2 * v2).sum(axis=1)
        den = (q * p * sol.image_redundancy).sum(axis=1)
        new = theta.copy()
        ok = used & (den > 0)
        new[ok] = theta[ok] * num[ok] / den[ok]
        # a component may vanish (e.g. no floor beyond the detector's own sigma): keep it positive
        # but negligible, so that the iteration can still bring it back
        new[ok] = np.maximum(new[ok], 1e-6 * theta0[ok])
        change = np.max(np.abs(new[ok] / theta[ok] - 1.0)) if ok.any() else 0.0
        theta = new
        if change < tolerance:
            converged = True
            break
    # the solution weighted by the final components
    sol = solve(np.sqrt(theta @ q))
    has = np.isfinite(sig)
    comps = {
        "own": float(np.sqrt(theta[0])) if used[0] else None,
        "floor_px": float(np.sqrt(theta[1])) if used[1] else None,
        "unestimated_px": float(np.sqrt(theta[2])) if used[2] else None,
        "estimated_observations": int(has.sum()),
        "unestimated_observations": int((~has).sum()),
        "iterations": int(it),
        "converged": bool(converged),
    }
    return dataclasses.replace(sol, variance_components=comps, seconds=time.perf_counter() - t0)

