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

__all__ = ["CyclicModel", "ReflectivityModel", "DistanceCalibration", "unambiguous_range_m", "wrap_residual_m",
           "CYCLIC_KINDS", "CYCLIC_VARIANTS", "LUT_BIN_M", "SPLINE_KNOT_SPACING_M", "HARMONIC_ORDERS",
           "DOMAIN_TAIL", "FIT_BIN_M", "DENSE_TABLE_STEP_M", "SELECTION_MARGIN", "CONVERGED_M",
           "REFLECTIVITY_DROP_MARGIN", "TWO_REFLECTANCE_SEPARATION",
           "SELECTION_ITERATIONS", "MEDIAN_SIZES", "harmonic_design"]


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
#: Relative held-out improvement a reflectivity term must bring to be kept (one reflectance in the data).
SELECTION_MARGIN = 0.005
#: With two reflectances in the data, the reflectivity term is dropped only when the best model without it
#: is better on held-out data by this relative margin.
REFLECTIVITY_DROP_MARGIN = 0.1
#: Ashman's D of the two amplitude clusters (per-pixel ln A deviation from its step's median, radial
#: vignetting removed) above which the data show two reflectances (a plate of two halves: ~14;
#: a uniform wall: ~2.6).
TWO_REFLECTANCE_SEPARATION = 5.0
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
            return harmonic_design(x, p["modulation_hz"], p["orders"]) @ _harmonic_coefs(p)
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
        """Inverse of :meth:`as_dict`; ValueError (or KeyError, TypeError) for an unknown kind or bad numbers."""
        d = dict(d)
        kind = d.pop("kind")
        if kind not in CYCLIC_KINDS:
            raise ValueError(f"unknown cyclic kind {kind!r} (kinds: {', '.join(CYCLIC_KINDS)})")
        dom = tuple(_finite(d.pop("domain_m"), "domain_m", (2,)).tolist())
        if not dom[0] <= dom[1]:
            raise ValueError(f"domain_m must be [low, high], got {list(dom)}")
        _check_cyclic_params(kind, d)
        return cls(kind, d, dom)


def _finite(value, name: str, shape: tuple | None = None) -> np.ndarray:
    """``value`` as a float array of finite numbers (of ``shape`` when given); ValueError otherwise."""
    if isinstance(value, (str, bytes, dict)) or value is None:
        raise ValueError(f"{name} must be numbers, got {value!r}")
    arr = np.asarray(value, dtype=float)
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name} must have shape {list(shape)}, got {list(arr.shape)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite numbers")
    return arr


def _check_cyclic_params(kind: str, p: dict) -> None:
    """Refuse (ValueError) the parameters of a cyclic model that could not be evaluated to finite numbers."""
    if kind == "lut":
        knots, values = _finite(p["knots_m"], "knots_m"), _finite(p["values_m"], "values_m")
        if knots.ndim != 1 or knots.shape != values.shape or knots.size < 1 or np.any(np.diff(knots) <= 0):
            raise ValueError("a lut needs increasing knots_m and as many values_m")
    elif kind == "bspline":
        knots, coefs = _finite(p["knots_m"], "knots_m"), _finite(p["coefficients_m"], "coefficients_m")
        degree = p["degree"]
        if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) or not 0 <= degree <= 5:
            raise ValueError(f"degree must be a whole number 0..5, got {degree!r}")
        if knots.ndim != 1 or coefs.ndim != 1 or knots.size != coefs.size + degree + 1 or np.any(np.diff(knots) < 0):
            raise ValueError("a bspline needs non-decreasing knots_m, len(coefficients_m) + degree + 1 of them")
    else:
        mod = float(_finite(p["modulation_hz"], "modulation_hz", ()))
        if mod <= 0:
            raise ValueError(f"modulation_hz must be positive, got {mod}")
        orders = p["orders"]
        if not isinstance(orders, (list, tuple)) or not all(
                isinstance(k, (int, np.integer)) and not isinstance(k, bool) and 0 < k <= 64 for k in orders):
            raise ValueError(f"orders must be a list of whole numbers 1..64, got {orders!r}")
        n = len(orders)
        _finite(p["cos_m"], "cos_m", (n,))
        _finite(p["sin_m"], "sin_m", (n,))
        _finite(p["offset_m"], "offset_m", ())
        _finite(p["slope"], "slope", ())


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
        return cls(float(_finite(d["log_amplitude_ref"], "log_amplitude_ref", ())),
                   tuple(_finite(d["coefficients_m"], "coefficients_m").reshape(-1).tolist()))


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
        """``(section, arrays)`` for :func:`rimproc.calibration.write_calibration_sections`."""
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
            mod = float(_finite(section["modulation_hz"], "modulation_hz", ()))
            if mod <= 0:
                raise ValueError(f"modulation_hz must be positive, got {mod}")
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            what = f"missing key {exc}" if isinstance(exc, KeyError) else str(exc)
            raise input_error(path, f"malformed distance section: {what}") from None
        if not isinstance(name, str) or name not in arrays:
            raise input_error(path, f"distance section names array {name!r}, absent from the sidecar")
        fpn = np.asarray(arrays[name])
        if fpn.ndim != 2 or fpn.dtype.kind not in "fiu" or not np.all(np.isfinite(fpn)):
            raise input_error(path, f"the FPN array {name!r} must be a 2-D map of finite numbers")
        info = {k: v for k, v in section.items() if k not in ("cyclic", "fpn", "reflectivity", "modulation_hz",
                                                              "model")}
        return cls(cyc, np.asarray(arrays[name], dtype=float), refl_m, mod, info)


def harmonic_design(x: np.ndarray, modulation_hz: float, orders) -> np.ndarray:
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
