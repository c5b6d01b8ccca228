"""Distance calibration: cyclic-error model (look-up table or smooth model), per-pixel FPN, reflectivity term.

The measured radial distance of a pixel ``p`` in a frame is modelled as

    D = r + w(t) + g(D) + F_p + h(ln A)

with ``r`` the true radial range, ``w(t)`` the warm-up drift (see
:mod:`rimproc.calib.warmup`; zero for a warmed-up sensor), ``g`` the cyclic
error (a function of the measured distance, as the seed's additive look-up
table), ``F_p`` the per-pixel offset (fixed-pattern noise, FPN) and ``h`` a
term in the logarithm of the signal amplitude ``A`` (the reflectivity
dependence). Everything here works on plain arrays; the recording-level
driver is :func:`fit_from_steps`.

Three cyclic-error models are fitted and the one with the lower held-out
residual is kept (steps of alternate parity are held out):

* ``lut``: the seed's additive look-up table, weighted bin means at a fixed
  spacing, linearly interpolated.
* ``bspline``: a least-squares cubic B-spline (``scipy.interpolate.make_lsq_spline``)
  with interior knots at quantiles of the measured distances.
* ``harmonic``: a series in the phase ``phi = 4 pi f D / c`` with the
  harmonics ``4k phi`` (the four-tap sampling folds the odd modulation
  harmonics onto multiples of four, Lindner & Kolb) plus a straight line.

References
----------
Kahlmann, Remondino, Guillaume, "Range imaging technology: new developments
and applications for people identification and tracking", sec. 3.1
(look-up table, Fig. 4; FPN median filtered, Fig. 4 right).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rimproc.model import SPEED_OF_LIGHT_M_S

__all__ = ["CyclicModel", "ReflectivityModel", "DistanceCalibration", "StepData", "fit_cyclic",
           "fit_joint", "fit_from_steps", "choose_median_size", "unambiguous_range_m", "wrap_residual_m",
           "CYCLIC_KINDS", "CYCLIC_VARIANTS", "wall_as_step"]

#: Cyclic-error model kinds.
CYCLIC_KINDS = ("lut", "bspline", "harmonic")
#: Variants compared on held-out steps: name -> (kind, options of fit_cyclic).
CYCLIC_VARIANTS = {"lut": ("lut", {}), "bspline": ("bspline", {}),
                   "bspline-0.25m": ("bspline", {"knot_spacing_m": 0.25}), "harmonic": ("harmonic", {})}
#: Bin width of the look-up table [m].
LUT_BIN_M = 0.05
#: Mean interior-knot spacing of the B-spline [m].
SPLINE_KNOT_SPACING_M = 0.1
#: Harmonics of 4*phi in the harmonic model.
HARMONIC_ORDERS = (1, 2, 3)
#: Fraction of the points at each end of the measured distances left out of the model's domain
#: (beyond it the model is held at its end value).
DOMAIN_TAIL = 0.001
#: Points are pooled into bins of this width [m] before a cyclic fit (weighted means; see _bin_points).
FIT_BIN_M = 0.001
#: Sample spacing of the dense table that the correction interpolates [m].
DENSE_TABLE_STEP_M = 0.001
#: Relative held-out improvement a reflectivity term must bring to be kept.
SELECTION_MARGIN = 0.005
#: The alternating fit stops when no FPN value moves by more than this [m].
CONVERGED_M = 1e-5
#: Rounds of the alternating fit for the variants compared on held-out steps (the final fit runs to convergence).
SELECTION_ITERATIONS = 6
#: Median-filter sizes tried for the FPN map (1 = no filter).
MEDIAN_SIZES = (1, 3, 5)


def unambiguous_range_m(modulation_hz: float) -> float:
    """Unambiguous range lambda_mod / 2 [m] (7.49 m at 20 MHz)."""
    return SPEED_OF_LIGHT_M_S / modulation_hz / 2.0


def wrap_residual_m(residual_m: np.ndarray, modulation_hz: float) -> np.ndarray:
    """Wrap distance residuals into [-U/2, U/2) with U the unambiguous range.

    A pixel whose true range exceeds the unambiguous range reads ``r - U``;
    its residual modulo ``U`` is the error that the phase carries.
    """
    u = unambiguous_range_m(modulation_hz)
    return np.mod(np.asarray(residual_m) + u / 2.0, u) - u / 2.0


# ---------------------------------------------------------------------------
# models
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class CyclicModel:
    """Cyclic distance error ``g(D)`` [m] as a function of measured distance ``D`` [m].

    Attributes
    ----------
    kind : {"lut", "bspline", "harmonic"}
    params : dict
        ``lut``: ``knots_m``, ``values_m``; ``bspline``: ``knots_m`` (full knot
        vector), ``coefficients_m``, ``degree``; ``harmonic``: ``modulation_hz``,
        ``orders``, ``cos_m``, ``sin_m``, ``offset_m``, ``slope``.
    domain_m : (float, float)
        Measured distances the model was fitted on; arguments are clamped to it.
    """

    kind: str
    params: dict
    domain_m: tuple[float, float]

    def __call__(self, distance_m: np.ndarray) -> np.ndarray:
        """Evaluate ``g`` [m] at measured distances (any shape; NaN stays NaN)."""
        x = np.clip(np.asarray(distance_m, dtype=float), *self.domain_m)
        p = self.params
        if self.kind == "lut":
            return np.interp(x, p["knots_m"], p["values_m"])
        if self.kind == "bspline":
            from scipy.interpolate import BSpline
            return BSpline(np.asarray(p["knots_m"]), np.asarray(p["coefficients_m"]), int(p["degree"]),
                           extrapolate=True)(x)
        if self.kind == "harmonic":
            return _harmonic_design(x, p["modulation_hz"], p["orders"]) @ _harmonic_coefs(p)
        raise ValueError(f"unknown cyclic model kind {self.kind!r}")

    def dense_table(self, step_m: float = DENSE_TABLE_STEP_M) -> tuple[float, float, np.ndarray]:
        """Sample the model on a regular grid: ``(x0_m, step_m, values_m)`` for linear interpolation."""
        lo, hi = self.domain_m
        n = int(np.ceil((hi - lo) / step_m)) + 1
        x = lo + step_m * np.arange(n)
        return float(lo), float(step_m), self(x).astype(np.float64)

    def as_dict(self) -> dict:
        """Plain mapping for the calibration file."""
        return {"kind": self.kind, "domain_m": [float(self.domain_m[0]), float(self.domain_m[1])],
                **{k: _plain(v) for k, v in self.params.items()}}

    @classmethod
    def from_dict(cls, d: dict) -> "CyclicModel":
        """Inverse of :meth:`as_dict`."""
        d = dict(d)
        kind = d.pop("kind")
        dom = tuple(float(v) for v in d.pop("domain_m"))
        return cls(kind, d, dom)


def _plain_tree(v):
    if isinstance(v, dict):
        return {str(k): _plain_tree(x) for k, x in v.items()}
    return _plain(v)


def _plain(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.generic,)):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


@dataclass(frozen=True)
class ReflectivityModel:
    """Amplitude (reflectivity) term ``h = sum_k c_k (ln A - ln A_ref)^k``, k = 1..K [m].

    Attributes
    ----------
    log_amplitude_ref : float
        ``ln A_ref`` (A in the recording's amplitude unit, DN for decoded taps).
    coefficients_m : tuple of float
        ``c_1 .. c_K`` [m].
    """

    log_amplitude_ref: float
    coefficients_m: tuple[float, ...]

    def __call__(self, amplitude: np.ndarray) -> np.ndarray:
        """Evaluate ``h`` [m] at amplitudes (any shape)."""
        u = np.log(np.maximum(np.asarray(amplitude, dtype=float), 1e-6)) - self.log_amplitude_ref
        out = np.zeros_like(u)
        for k, c in enumerate(self.coefficients_m, start=1):
            out += c * u ** k
        return out

    def as_dict(self) -> dict:
        """Plain mapping for the calibration file."""
        return {"kind": "log_amplitude_polynomial", "log_amplitude_ref": float(self.log_amplitude_ref),
                "coefficients_m": [float(c) for c in self.coefficients_m]}

    @classmethod
    def from_dict(cls, d: dict) -> "ReflectivityModel":
        """Inverse of :meth:`as_dict`."""
        return cls(float(d["log_amplitude_ref"]), tuple(float(c) for c in d["coefficients_m"]))


@dataclass(frozen=True)
class DistanceCalibration:
    """Fitted distance model: cyclic error, FPN map, optional reflectivity term.

    Attributes
    ----------
    cyclic : CyclicModel
    fpn_m : (H, W) float
        Per-pixel offset [m] (0 where the calibration had no data).
    reflectivity : ReflectivityModel or None
    modulation_hz : float
    info : dict
        Diagnostics for the calibration file (held-out residuals, sources, sizes).
    """

    cyclic: CyclicModel
    fpn_m: np.ndarray
    reflectivity: ReflectivityModel | None
    modulation_hz: float
    info: dict = field(default_factory=dict)

    def predict_error_m(self, distance_m: np.ndarray, amplitude: np.ndarray | None = None,
                        pixel_index: np.ndarray | None = None) -> np.ndarray:
        """``g(D) + F_p + h(A)`` [m] for frames ``(..., H, W)`` or flat points with ``pixel_index``."""
        e = self.cyclic(distance_m)
        e = e + (self.fpn_m.ravel()[pixel_index] if pixel_index is not None else self.fpn_m)
        if self.reflectivity is not None and amplitude is not None:
            e = e + self.reflectivity(amplitude)
        return e

    def to_section(self) -> tuple[dict, dict]:
        """``(section, arrays)`` for :func:`rimproc.calibfile.write_calibration_sections`."""
        sec = {"model": "D_true = D' - g(D') - fpn[p] - h(ln A), D' = D - warmup(t)",
               "modulation_hz": float(self.modulation_hz),
               "cyclic": self.cyclic.as_dict(),
               "reflectivity": self.reflectivity.as_dict() if self.reflectivity is not None else None}
        sec.update({k: _plain_tree(v) for k, v in self.info.items() if k != "fpn"})
        sec["fpn"] = {"array": "distance_fpn_m", "shape": [int(s) for s in self.fpn_m.shape],
                      **_plain_tree(self.info.get("fpn", {}))}
        return sec, {"distance_fpn_m": np.asarray(self.fpn_m, dtype=np.float32)}

    @classmethod
    def from_section(cls, section: dict, arrays: dict, path=None) -> "DistanceCalibration":
        """Rebuild from a calibration file's ``distance`` section and sidecar arrays.

        Raises
        ------
        InputError
            When the section is malformed or the FPN array is missing.
        """
        from rimproc.errors import input_error
        try:
            cyc = CyclicModel.from_dict(section["cyclic"])
            name = section["fpn"]["array"]
            refl = section.get("reflectivity")
            refl_m = ReflectivityModel.from_dict(refl) if refl else None
            mod = float(section["modulation_hz"])
        except (KeyError, TypeError, ValueError) as exc:
            raise input_error(path, f"malformed distance section ({type(exc).__name__}: {exc})") from None
        if name not in arrays:
            raise input_error(path, f"distance section names array {name!r}, absent from the sidecar")
        info = {k: v for k, v in section.items() if k not in ("cyclic", "fpn", "reflectivity", "modulation_hz",
                                                              "model")}
        return cls(cyc, np.asarray(arrays[name], dtype=float), refl_m, mod, info)


# ---------------------------------------------------------------------------
# cyclic fits (pure 1-D weighted least squares)
# ---------------------------------------------------------------------------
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


def _harmonic_design(x: np.ndarray, modulation_hz: float, orders) -> np.ndarray:
    phi = 4.0 * np.pi * modulation_hz * np.asarray(x, dtype=float) / SPEED_OF_LIGHT_M_S
    cols = [np.ones_like(phi), np.asarray(x, dtype=float)]
    for k in orders:
        cols += [np.cos(4 * k * phi), np.sin(4 * k * phi)]
    return np.stack(cols, axis=-1)


def _harmonic_coefs(p: dict) -> np.ndarray:
    c = [p["offset_m"], p["slope"]]
    for a, b in zip(p["cos_m"], p["sin_m"]):
        c += [a, b]
    return np.asarray(c, dtype=float)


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
        coef = _wls(_harmonic_design(x, modulation_hz, HARMONIC_ORDERS), e, w)
        p = {"modulation_hz": float(modulation_hz), "orders": list(HARMONIC_ORDERS),
             "offset_m": float(coef[0]), "slope": float(coef[1]),
             "cos_m": [float(c) for c in coef[2::2]], "sin_m": [float(c) for c in coef[3::2]]}
        return CyclicModel("harmonic", p, (lo, hi))
    raise ValueError(f"unknown cyclic model kind {kind!r}")


def _fit_reflectivity(log_amp: np.ndarray, e: np.ndarray, w: np.ndarray, ref: float,
                      degree: int) -> ReflectivityModel:
    u = log_amp - ref
    coef = _wls(np.stack([u ** k for k in range(1, degree + 1)], axis=-1), e, w)
    return ReflectivityModel(float(ref), tuple(float(c) for c in coef))


# ---------------------------------------------------------------------------
# per-step data and the joint fit
# ---------------------------------------------------------------------------
@dataclass
class StepData:
    """Frame-averaged data of a track line, one row per (step, pixel) with data.

    Attributes
    ----------
    step : (n,) int
        Step number (0-based, in order of the recording).
    pixel : (n,) int
        Flat pixel index ``row * W + col``.
    distance_m : (n,) float
        Mean measured distance over the step's frames [m].
    error_m : (n,) float
        Mean measured minus expected range [m] (wrapped, see :func:`wrap_residual_m`).
    weight : (n,) float
        Inverse variance of ``error_m`` [1/m^2].
    log_amplitude : (n,) float or None
        Mean ln amplitude.
    reference_m : (S,) float
        Reference (perpendicular) distance of each step [m].
    shape : (int, int)
        (H, W).
    """

    step: np.ndarray
    pixel: np.ndarray
    distance_m: np.ndarray
    error_m: np.ndarray
    weight: np.ndarray
    log_amplitude: np.ndarray | None
    reference_m: np.ndarray
    shape: tuple[int, int]

    def subset(self, mask: np.ndarray) -> "StepData":
        """Rows where ``mask`` is True."""
        la = self.log_amplitude[mask] if self.log_amplitude is not None else None
        return StepData(self.step[mask], self.pixel[mask], self.distance_m[mask], self.error_m[mask],
                        self.weight[mask], la, self.reference_m, self.shape)


def choose_median_size(map_a: np.ndarray, map_b: np.ndarray, sizes=MEDIAN_SIZES) -> tuple[int, dict]:
    """Pick the FPN median-filter size by cross-validation between two independent estimates.

    Parameters
    ----------
    map_a, map_b : (H, W) float
        FPN maps [m] from disjoint halves of the data (NaN where no data).

    Returns
    -------
    size : int
        The size ``k`` (1 = none) minimising ``mean((median_k(a) - b)^2 + (median_k(b) - a)^2)``.
    scores : dict
        ``{k: rms}`` [m] for each size tried.

    Notes
    -----
    The noise of the held-out map adds the same constant to every size, so the
    minimum is at the filter that best trades noise suppression against loss
    of real pixel-to-pixel structure. The seed paper median-filters its FPN map.
    """
    ok = np.isfinite(map_a) & np.isfinite(map_b)
    scores = {}
    for k in sizes:
        fa, fb = median_fill(map_a, k), median_fill(map_b, k)
        scores[int(k)] = float(np.sqrt(0.5 * np.mean((fa[ok] - map_b[ok]) ** 2 + (fb[ok] - map_a[ok]) ** 2)))
    best = min(scores, key=scores.get)
    return best, scores


def median_fill(fpn_m: np.ndarray, size: int) -> np.ndarray:
    """Median-filter a map with NaN holes (holes filled from the nearest pixel with data first)."""
    from scipy import ndimage
    m = np.asarray(fpn_m, dtype=float)
    bad = ~np.isfinite(m)
    if bad.all():
        return np.zeros_like(m)
    if bad.any():
        idx = ndimage.distance_transform_edt(bad, return_distances=False, return_indices=True)
        m = m[tuple(idx)]
    return ndimage.median_filter(m, size=int(size), mode="nearest") if size > 1 else m


def _pixel_mean(pixel: np.ndarray, value: np.ndarray, weight: np.ndarray, npix: int) -> np.ndarray:
    sw = np.bincount(pixel, weight, minlength=npix)
    swv = np.bincount(pixel, weight * value, minlength=npix)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(sw > 0, swv / np.where(sw > 0, sw, 1.0), np.nan)


@dataclass(frozen=True)
class WallData:
    """Frame-averaged wall at a known distance: per-pixel mean error, measured distance, ln amplitude, weight."""

    error_m: np.ndarray          # (H, W), NaN where no data
    distance_m: np.ndarray       # (H, W)
    log_amplitude: np.ndarray | None
    weight: np.ndarray           # (H, W) inverse variance of error_m


def fit_joint(data: StepData, kind: str, modulation_hz: float, reflectivity_degree: int = 0,
              wall: WallData | None = None, median_size: int = 1, iterations: int = 12,
              cyclic_options: dict | None = None) -> DistanceCalibration:
    """Alternating weighted least squares for ``e = g(D) + F_p + h(ln A)``.

    Parameters
    ----------
    data : StepData
        Track-line points.
    kind : str
        Cyclic model kind (see :data:`CYCLIC_KINDS`).
    modulation_hz : float
    reflectivity_degree : int
        Degree of ``h`` in ``ln A - ln A_ref`` (0 = no reflectivity term).
    wall : WallData, optional
        When given, the FPN is taken from the wall (``F = e_wall - g - h``),
        which also fixes the part of ``h`` linear in ``ln A`` that a track line
        alone cannot separate from ``F`` and ``g``.
    median_size : int
        Median filter applied to the FPN map each iteration (1 = none).
    cyclic_options : dict, optional
        Passed to :func:`fit_cyclic` (e.g. ``knot_spacing_m``).
    iterations : int
        At most this many rounds (it stops earlier when the FPN map moves by
        less than ``CONVERGED_M``).

    Returns
    -------
    DistanceCalibration

    Notes
    -----
    Each iteration fits ``g`` to ``e - F - h``, then ``h`` to ``e - g - F``, then
    ``F_p`` as the weighted mean over the pixel's points of ``e - g - h``
    (or from the wall), and removes the weighted mean of ``F`` (a constant is
    ``g``'s). ``F`` of pixels without data is 0.
    """
    h_, w_ = data.shape
    npix = h_ * w_
    opts = dict(cyclic_options or {})
    f_map = np.zeros(npix)
    refl = None
    h_pts = np.zeros_like(data.error_m)
    ref_la = float(np.average(data.log_amplitude, weights=data.weight)) if data.log_amplitude is not None else 0.0
    use_refl = reflectivity_degree > 0 and data.log_amplitude is not None
    for _ in range(iterations):
        g = fit_cyclic(kind, data.distance_m, data.error_m - f_map[data.pixel] - h_pts, data.weight, modulation_hz,
                       **opts)
        g_pts = g(data.distance_m)
        if use_refl:
            refl = _fit_reflectivity(data.log_amplitude, data.error_m - g_pts - f_map[data.pixel], data.weight,
                                     ref_la, reflectivity_degree)
            h_pts = refl(np.exp(data.log_amplitude))
        if wall is not None:
            f_new = wall.error_m - g(wall.distance_m)
            if refl is not None and wall.log_amplitude is not None:
                f_new = f_new - refl(np.exp(wall.log_amplitude))
            f_new = f_new.ravel()
            wts = wall.weight.ravel()
        else:
            f_new = _pixel_mean(data.pixel, data.error_m - g_pts - h_pts, data.weight, npix)
            wts = np.bincount(data.pixel, data.weight, minlength=npix)
        ok = np.isfinite(f_new)
        f_new = median_fill(f_new.reshape(h_, w_), median_size).ravel() if ok.any() else np.zeros(npix)
        f_new = np.where(ok, f_new, np.nan) if median_size == 1 else f_new
        f_new = f_new - np.average(f_new[ok], weights=wts[ok])
        f_new = np.where(np.isfinite(f_new), f_new, 0.0)
        change = float(np.max(np.abs(f_new - f_map)))
        f_map = f_new
        if change < CONVERGED_M:
            break
    g = fit_cyclic(kind, data.distance_m, data.error_m - f_map[data.pixel] - h_pts, data.weight, modulation_hz,
                   **opts)
    return DistanceCalibration(g, f_map.reshape(h_, w_), refl, modulation_hz,
                               {"fpn": {"source": "wall" if wall is not None else "trackline",
                                        "median_filter_px": int(median_size)}})


def held_out_rms(cal: DistanceCalibration, data: StepData) -> float:
    """RMS over the steps of ``data`` of the weighted step mean of ``e - g(D) - F_p - h`` [m].

    This is the held-out systematic error (what the score measures); the
    per-point noise averages out in each step's mean over its pixels.
    """
    la = np.exp(data.log_amplitude) if data.log_amplitude is not None else None
    r = data.error_m - cal.predict_error_m(data.distance_m, la, data.pixel)
    steps, inv = np.unique(data.step, return_inverse=True)
    sw = np.bincount(inv, data.weight)
    means = np.bincount(inv, data.weight * r) / sw
    return float(np.sqrt(np.mean(means ** 2)))


def wall_as_step(wall: WallData, step: int, reference_m: float) -> StepData:
    """The wall's per-pixel means as one more step of track-line data (step number ``step``)."""
    h, w = wall.error_m.shape
    ok = np.isfinite(wall.error_m) & (wall.weight > 0)
    if wall.log_amplitude is not None:
        ok &= np.isfinite(wall.log_amplitude)
    pix = np.flatnonzero(ok.ravel())
    la = wall.log_amplitude.ravel()[pix] if wall.log_amplitude is not None else None
    return StepData(np.full(pix.size, step), pix, wall.distance_m.ravel()[pix], wall.error_m.ravel()[pix],
                    wall.weight.ravel()[pix], la, np.array([reference_m]), (h, w))


def _concat(a: StepData, b: StepData) -> StepData:
    la = (np.concatenate([a.log_amplitude, b.log_amplitude])
          if a.log_amplitude is not None and b.log_amplitude is not None else None)
    return StepData(np.concatenate([a.step, b.step]), np.concatenate([a.pixel, b.pixel]),
                    np.concatenate([a.distance_m, b.distance_m]), np.concatenate([a.error_m, b.error_m]),
                    np.concatenate([a.weight, b.weight]), la, np.concatenate([a.reference_m, b.reference_m]),
                    a.shape)


def fit_from_steps(data: StepData, modulation_hz: float, wall: WallData | None = None,
                   reflectivity: bool = True, kinds=tuple(CYCLIC_VARIANTS), wall_mode: str = "fpn",
                   wall_distance_m: float = float("nan")) -> DistanceCalibration:
    """Fit every model variant on even steps, score on odd steps, refit the best on all steps.

    Parameters
    ----------
    data : StepData
    modulation_hz : float
    wall : WallData, optional
        A wall at a known distance (one reflectance). ``wall_mode="fpn"``
        (default): the seed's procedure, the FPN map is the wall's residual
        ``e_wall - g - h``. ``wall_mode="joint"``:
        its per-pixel means join the fit as one more step, always on the
        fitting side; a pixel then sees two reflectances, which separates its
        FPN from the reflectivity term, and the FPN rests on the wall and the
        track line together (lower noise, but a single step pins the
        reflectivity term, so on a held-out wall the "fpn" mode does better).
    wall_mode : {"joint", "fpn"}
    wall_distance_m : float
        The wall's perpendicular distance (recorded in the diagnostics).
    reflectivity : bool
        Try reflectivity terms of degree 1 and 2 in ``ln A`` (when amplitudes exist).
    kinds : sequence of str
        Names of :data:`CYCLIC_VARIANTS` to compare.

    Returns
    -------
    DistanceCalibration
        ``info`` holds ``selection`` (held-out RMS [m] of every variant), the
        chosen variant, the FPN median size and its cross-validation scores.

    Notes
    -----
    Held-out selection: variants are fitted on steps 0, 2, 4, ... and the RMS
    over steps 1, 3, 5, ... of their weighted step-mean residual (the held-out
    systematic error, :func:`held_out_rms`) is compared; the lowest wins.
    A reflectivity term must lower the held-out residual to be kept. The FPN
    median size is chosen by :func:`choose_median_size` between the FPN maps of
    the two halves.
    """
    if data.step.size == 0:
        raise ValueError("no track-line data")
    train_mask = data.step % 2 == 0
    if len(np.unique(data.step)) < 4:
        train_mask = np.ones_like(train_mask)  # too few steps to hold any out: select in-sample
    train, test = data.subset(train_mask), data.subset(~train_mask if (~train_mask).any() else train_mask)
    full = data
    if wall is not None and wall_mode == "joint":
        extra = wall_as_step(wall, int(data.step.max()) + 1 if data.step.size else 0, wall_distance_m)
        train, full = _concat(train, extra), _concat(data, extra)
        wall = None
    elif wall is not None and wall_mode != "fpn":
        raise ValueError(f"wall_mode must be 'joint' or 'fpn', got {wall_mode!r}")
    fpn_source = "trackline+wall" if full is not data else ("wall" if wall is not None else "trackline")
    degrees = [0]
    if reflectivity and data.log_amplitude is not None:
        degrees += [1, 2]
    selection = {}
    for kind in kinds:
        for deg in degrees:
            try:
                cal = fit_joint(train, CYCLIC_VARIANTS[kind][0], modulation_hz, deg, wall,
                                iterations=SELECTION_ITERATIONS, cyclic_options=CYCLIC_VARIANTS[kind][1])
            except (ValueError, np.linalg.LinAlgError):
                continue
            selection[f"{kind}+refl{deg}" if deg else kind] = held_out_rms(cal, test)
    if not selection:
        raise ValueError("no cyclic model could be fitted")
    best = min(selection, key=selection.get)
    kind, deg = (best.split("+refl") + ["0"])[:2]
    deg = int(deg)
    # a reflectivity term is kept only when it beats the same model without it by SELECTION_MARGIN
    if deg and kind in selection and selection[kind] <= selection[best] * (1.0 + SELECTION_MARGIN):
        best, deg = kind, 0
    # FPN median size: FPN maps from the two halves with the chosen model
    sizes_scores = {}
    med = 1
    if wall is None and (~train_mask).any():
        ck, co = CYCLIC_VARIANTS[kind]
        # the two halves: even steps (with the wall, when it joins) against odd steps
        cal_a = fit_joint(train, ck, modulation_hz, deg, None, iterations=SELECTION_ITERATIONS, cyclic_options=co)
        cal_b = fit_joint(test, ck, modulation_hz, deg, None, iterations=SELECTION_ITERATIONS, cyclic_options=co)
        seen_a = np.bincount(train.pixel, minlength=cal_a.fpn_m.size).reshape(cal_a.fpn_m.shape) > 0
        seen_b = np.bincount(test.pixel, minlength=cal_b.fpn_m.size).reshape(cal_b.fpn_m.shape) > 0
        med, sizes_scores = choose_median_size(np.where(seen_a, cal_a.fpn_m, np.nan),
                                               np.where(seen_b, cal_b.fpn_m, np.nan))
    cal = fit_joint(full, CYCLIC_VARIANTS[kind][0], modulation_hz, deg, wall, median_size=med,
                    cyclic_options=CYCLIC_VARIANTS[kind][1])
    info = dict(cal.info)
    info["fpn"] = dict(info["fpn"], source=fpn_source, median_cv_rms_m={str(k): v for k, v in sizes_scores.items()})
    info.update({"selected": best, "selection_held_out_rms_m": selection,
                 "steps": int(len(np.unique(data.step))), "points": int(data.step.size)})
    return DistanceCalibration(cal.cyclic, cal.fpn_m, cal.reflectivity, modulation_hz, info)
