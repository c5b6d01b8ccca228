"""Cyclic-error fits: pure 1-D weighted least squares of ``g`` (and of the reflectivity term ``h``).

The models fitted are those of :mod:`rimproc.calib.distance.models`.
"""

from __future__ import annotations

import numpy as np

from rimproc.calib.distance.models import (DOMAIN_TAIL, FIT_BIN_M, HARMONIC_ORDERS, LUT_BIN_M,
                                           SPLINE_KNOT_SPACING_M, CyclicModel, ReflectivityModel, harmonic_design)

__all__ = ["fit_cyclic", "fit_reflectivity"]


def _bin_points(x, e, w, lo, width):
    """Weighted means of (x, e) in bins of ``width`` (weights summed): the least-squares fits of ``g`` on
    them equal those on the points up to the curvature of ``g`` over a bin (< 1e-7 m for 1 mm bins)."""
    idx = ((x - lo) / width).astype(np.int64)
    sw = np.bincount(idx, w)
    ok = sw > 0
    xb = np.bincount(idx, w * x)[ok] / sw[ok]
    eb = np.bincount(idx, w * e)[ok] / sw[ok]
    return xb, eb, sw[ok]


def _wls(a: np.ndarray, y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Weighted least squares by the normal equations (few columns, many rows)."""
    aw = a * w[:, None]
    return np.linalg.solve(aw.T @ a, aw.T @ y)


def fit_cyclic(kind: str, distance_m: np.ndarray, error_m: np.ndarray, weight: np.ndarray,
               modulation_hz: float, knot_spacing_m: float = SPLINE_KNOT_SPACING_M) -> CyclicModel:
    """Fit a cyclic-error model ``g`` to points (measured distance, error) by weighted least squares.

    Parameters
    ----------
    kind : {"lut", "bspline", "harmonic"}
    distance_m, error_m, weight : (n,) float
        Measured distance [m], error to explain [m], weight (inverse variance [1/m^2]).
    modulation_hz : float
    knot_spacing_m : float
        Mean interior-knot spacing of the B-spline [m].

    Returns
    -------
    CyclicModel

    Notes
    -----
    LUT: ``g(x_j) = sum_i w_i e_i / sum_i w_i`` over the bin ``|x_i - x_j| < b/2``
    (b = ``LUT_BIN_M``); empty bins are dropped and bridged by interpolation.
    With many points, the 0.1 % at each end of ``x`` are left out (sparse tails
    determine a model's ends poorly; beyond its domain a model keeps its end
    value). Many points are then pooled into ``FIT_BIN_M`` bins (weighted means, summed
    weights), which leaves every fit unchanged to within g's curvature over a bin.
    B-spline: cubic, interior knots at equally spaced quantiles of ``x``
    (about ``knot_spacing_m`` apart on average), so every knot
    interval holds the same number of points.
    Harmonic: ``g = a + b x + sum_k c_k cos(4k phi) + s_k sin(4k phi)``,
    ``phi = 4 pi f x / c``.
    """
    x = np.asarray(distance_m, dtype=float)
    e = np.asarray(error_m, dtype=float)
    w = np.asarray(weight, dtype=float)
    if x.size > 20_000:          # the model's domain: where the points are, less the sparse tails
        lo, hi = (float(q) for q in np.quantile(x, [DOMAIN_TAIL, 1.0 - DOMAIN_TAIL]))
        keep = (x >= lo) & (x <= hi)
        x, e, w = x[keep], e[keep], w[keep]
    lo, hi = float(x.min()), float(x.max())
    if kind == "bspline":        # interior knots at quantiles of the points (before pooling)
        n_int = max(1, int(round((hi - lo) / knot_spacing_m)) - 1)
        interior = np.unique(np.quantile(x, np.linspace(0, 1, n_int + 2)[1:-1]))
    if x.size > 4 * (hi - lo) / FIT_BIN_M:
        x, e, w = _bin_points(x, e, w, lo, FIT_BIN_M)
    if kind == "lut":
        edges = np.arange(lo, hi + LUT_BIN_M, LUT_BIN_M)
        idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 1)
        sw = np.bincount(idx, w, minlength=len(edges))
        swe = np.bincount(idx, w * e, minlength=len(edges))
        swx = np.bincount(idx, w * x, minlength=len(edges))
        ok = sw > 0
        knots = swx[ok] / sw[ok]  # weighted mean distance of each bin: the LUT entry's abscissa
        vals = swe[ok] / sw[ok]
        return CyclicModel("lut", {"knots_m": knots, "values_m": vals}, (lo, hi))
    if kind == "bspline":
        from scipy.interpolate import make_lsq_spline
        k = 3
        order = np.argsort(x, kind="stable")
        xs, es, ws = x[order], e[order], w[order]
        t = np.concatenate([[lo] * (k + 1), interior, [hi] * (k + 1)])
        spl = make_lsq_spline(xs, es, t, k=k, w=np.sqrt(ws))
        return CyclicModel("bspline", {"knots_m": spl.t, "coefficients_m": spl.c, "degree": k}, (lo, hi))
    if kind == "harmonic":
        coef = _wls(harmonic_design(x, modulation_hz, HARMONIC_ORDERS), e, w)
        p = {"modulation_hz": float(modulation_hz), "orders": list(HARMONIC_ORDERS),
             "offset_m": float(coef[0]), "slope": float(coef[1]),
             "cos_m": [float(c) for c in coef[2::2]], "sin_m": [float(c) for c in coef[3::2]]}
        return CyclicModel("harmonic", p, (lo, hi))
    raise ValueError(f"unknown cyclic model kind {kind!r}")


def fit_reflectivity(log_amp: np.ndarray, e: np.ndarray, w: np.ndarray, ref: float,
                      degree: int) -> ReflectivityModel:
    u = log_amp - ref
    coef = _wls(np.stack([u ** k for k in range(1, degree + 1)], axis=-1), e, w)
    return ReflectivityModel(float(ref), tuple(float(c) for c in coef))
