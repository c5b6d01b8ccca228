"""Distance calibration from track-line steps: per-step data, the joint fit and the model selection.

The alternating fit of the cyclic error, the FPN map and the reflectivity
term (:func:`fit_joint`), and the recording-level driver
(:func:`fit_from_steps`) that compares the cyclic models and reflectivity
degrees on held-out steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rimproc.calib.distance.cyclic import fit_cyclic, fit_reflectivity
from rimproc.calib.distance.models import (CONVERGED_M, CYCLIC_VARIANTS, MEDIAN_SIZES, SELECTION_ITERATIONS,
                                           SELECTION_MARGIN, DistanceCalibration)

__all__ = ["StepData", "WallData", "fit_joint", "fit_from_steps", "choose_median_size", "median_fill",
           "held_out_rms", "wall_as_step"]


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
            refl = fit_reflectivity(data.log_amplitude, data.error_m - g_pts - f_map[data.pixel], data.weight,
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
