"""Variance components per station of a known-target network: what each view's corners are worth.

A chessboard corner detector errs by an amount that is mostly its own and
deterministic: it depends on how the board's X-junctions fall on the pixel
grid, on the size of the squares and on the view's perspective, so the
corners of one station share a precision that differs from station to
station (on the rendered SR-3000 board, noise-free, 0.03 px on oblique
views and 0.06-0.09 px on near, fronto-parallel ones). With equal weights
the poorer stations pull the principal point as far as the good ones, and
the sigmas, which assume one precision for all, are too small for the
parameters those stations move most (cx: RMS of error / sigma 1.46 over 10
seeds, `tests/test_checkerboard_rendered.py`).

Each station s gets its own variance ``theta_s``, estimated from the
adjustment's residuals with Förstner's iterative estimator, which with one
component per group reduces to

    theta_s <- (sum over s of |v_n|^2) / (sum over s of r_n),

``v_n`` the residual and ``r_n`` the redundancy number of observation n
(both image coordinates); the network is re-adjusted with weights
``1 / theta_s`` until no component changes by more than ``tolerance``. At
convergence every station's variance factor is one, the estimate is the best
linear one the data allow and the covariance holds each station's own
precision. :func:`rimproc.stages.geometry.calibrate_geometry` uses it for
known targets with ``GeometryOptions(weights="components")`` (the command's
``--weights components``); OpenCV's equal-weight estimator is then no longer
its exact peer.

References
----------
Förstner, W. (1979): "Ein Verfahren zur Schätzung von Varianz- und
Kovarianzkomponenten", Allgemeine Vermessungs-Nachrichten 86, 446-453.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from rimproc.calib.bundle.known import adjust_known_targets
from rimproc.calib.bundle.observations import Observations
from rimproc.calib.bundle.opencv_peer import OpenCVSolution
from rimproc.calib.bundle.solution import BundleOptions, BundleSolution, robust_residual_sigma

__all__ = ["adjust_known_with_station_components"]


def adjust_known_with_station_components(obs: Observations, options: BundleOptions, initial: OpenCVSolution,
                                         target_sigma_m: float | None = None, max_iterations: int = 20,
                                         tolerance: float = 0.01) -> BundleSolution:
    """Known-target adjustment weighted by each station's estimated variance.

    Parameters
    ----------
    obs : Observations
        Validated observations of a board of known geometry.
    options : BundleOptions
        As for :func:`rimproc.calib.bundle.known.adjust_known_targets`;
        ``centroid_sigma_px`` only sets the first iteration's scale. A Huber
        kernel (``huber_k``) acts inside each adjustment, but the components
        are estimated from the plain residuals (boards are adjusted without
        one: :func:`rimproc.stages.geometry.calibrate_geometry`).
    initial : OpenCVSolution
        Initial values (OpenCV's equal-weight solution with the same fixed set).
    target_sigma_m : float, optional
        Standard deviation of priors on the targets [m]; None: known exactly.
    max_iterations : int
        Re-adjustments at most.
    tolerance : float
        Stop when no station's variance changes by more than this fraction.

    Returns
    -------
    BundleSolution
        The last adjustment, with ``image_sigma_px`` (each observation's
        station sigma [px]) and ``variance_components``: ``groups``
        ("stations"), ``station_sigma_px`` (station name -> sigma [px]),
        ``iterations`` and ``converged``.
    """
    t0 = time.perf_counter()
    station = np.asarray(obs.station_index)
    G = obs.num_stations
    start = options.centroid_sigma_px or robust_residual_sigma(obs, initial)
    theta = np.full(G, float(start) ** 2)
    inner = dataclasses.replace(options, image_weights="given", redundancy_numbers=True)

    def solve(th):
        return adjust_known_targets(obs.with_uv_sigma(np.sqrt(th[station])), inner, initial, target_sigma_m)

    converged = False
    it = 0
    for it in range(1, max_iterations + 1):
        sol = solve(theta)
        # residuals and redundancy numbers depend on the weights' ratios only: theta comes out in px^2
        v2 = np.sum(sol.residuals_px ** 2, axis=1)
        r = sol.image_redundancy
        num = np.bincount(station, v2, G)
        den = np.bincount(station, r, G)
        new = np.where(den > 0, num / np.maximum(den, 1e-300), theta)
        new = np.maximum(new, 1e-6 * float(np.median(new)))
        change = float(np.max(np.abs(new / theta - 1.0)))
        theta = new
        if change < tolerance:
            converged = True
            break
    sol = solve(theta)
    comps = {
        "groups": "stations",
        "station_sigma_px": {name: float(np.sqrt(t)) for name, t in zip(obs.station_names, theta)},
        "iterations": int(it),
        "converged": bool(converged),
    }
    return dataclasses.replace(sol, image_sigma_px=np.sqrt(theta[station]), variance_components=comps,
                               seconds=time.perf_counter() - t0)
