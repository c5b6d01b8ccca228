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
from rimproc.calib.distance.models import (CONVERGED_M, CYCLIC_VARIANTS, MEDIAN_SIZES, REFLECTIVITY_DROP_MARGIN,
                                           SELECTION_ITERATIONS, SELECTION_MARGIN, TWO_REFLECTANCE_SEPARATION,
                                           DistanceCalibration)

__all__ = ["StepData", "WallData", "fit_joint", "fit_from_steps", "choose_median_size", "median_fill",
           "held_out_rms", "reflectance_halves", "wall_as_step"]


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


def held_out_rms(cal: DistanceCalibration, data: StepData, halves: np.ndarray | None = None) -> float:
    """RMS over the steps of ``data`` of the mean of ``e - g(D) - F_p - h`` over the step's pixels [m].

    Every pixel counts the same, as in the score (``rimproc.score.distance``:
    the mean over a step's valid pixels); an inverse-variance weighted mean
    would let the bright pixels speak for the dim ones. With ``halves`` (one
    label a pixel, see :func:`reflectance_halves`) the mean is taken over each
    half of a step separately and the RMS over steps and halves: a model that
    leaves one reflectance high and the other low is caught even where the
    two cancel in the step mean.
    """
    la = np.exp(data.log_amplitude) if data.log_amplitude is not None else None
    r = data.error_m - cal.predict_error_m(data.distance_m, la, data.pixel)
    group = data.step.astype(np.int64) * 2
    if halves is not None:
        g = halves[data.pixel]
        keep = g >= 0
        r, group = r[keep], group[keep] + g[keep]
    _, inv = np.unique(group, return_inverse=True)
    means = np.bincount(inv, r) / np.bincount(inv)
    return float(np.sqrt(np.mean(means ** 2)))


def _two_means_split(x: np.ndarray) -> tuple[float, float]:
    """Best two-cluster split of ``x`` (least within-cluster squares, each cluster >= 10 %): threshold, Ashman's D."""
    xs = np.sort(x)
    n = xs.size
    k = np.arange(1, n)
    c, c2 = np.cumsum(xs), np.cumsum(xs * xs)
    m1, m2 = c[:-1] / k, (c[-1] - c[:-1]) / (n - k)
    v1, v2 = c2[:-1] / k - m1 ** 2, (c2[-1] - c2[:-1]) / (n - k) - m2 ** 2
    lo, hi = n // 10, max(n // 10 + 1, n - 1 - n // 10)
    i = lo + int(np.argmin((v1 * k + v2 * (n - k))[lo:hi]))
    sep = float(np.sqrt(2.0) * abs(m2[i] - m1[i]) / np.sqrt(max(v1[i] + v2[i], 1e-300)))
    return float(0.5 * (xs[i] + xs[i + 1])), sep


def reflectance_halves(data: StepData) -> tuple[np.ndarray, float]:
    """Split the pixels by amplitude into a darker and a brighter half, and say how clearly they differ.

    Returns
    -------
    halves : (H*W,) int
        0 (darker), 1 (brighter), -1 (no data) per flat pixel.
    separation : float
        Ashman's D of the two clusters (0 without amplitudes): above
        :data:`TWO_REFLECTANCE_SEPARATION` the data show two reflectances.

    Notes
    -----
    A pixel's amplitude index is the mean over its steps of ``ln A`` minus the
    step's median ``ln A``; a quadratic in the squared distance from the image
    centre (vignetting, the illumination's cone) is removed, and the indices
    are split in two by the least-squares two-means split.
    """
    h, w = data.shape
    npix = h * w
    count = np.bincount(data.pixel, minlength=npix)
    seen = count > 0
    halves = np.where(seen, 0, -1)
    if data.log_amplitude is None or seen.sum() < 20:
        return halves, 0.0
    steps, inv = np.unique(data.step, return_inverse=True)
    med = np.array([np.median(data.log_amplitude[inv == i]) for i in range(steps.size)])
    dev = np.bincount(data.pixel, data.log_amplitude - med[inv], minlength=npix) / np.maximum(count, 1)
    v, u = np.mgrid[0:h, 0:w]
    r2 = (((u - (w - 1) / 2) / w) ** 2 + ((v - (h - 1) / 2) / h) ** 2).ravel()
    design = np.stack([np.ones_like(r2), r2, r2 ** 2], axis=1)
    coef = np.linalg.lstsq(design[seen], dev[seen], rcond=None)[0]
    dev = dev - design @ coef
    cut, sep = _two_means_split(dev[seen])
    halves[seen] = (dev[seen] > cut).astype(int)
    return halves, sep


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


def _select(selection: dict[str, float], two_reflectances: bool) -> str:
    """The chosen variant: the lowest held-out error, with the reflectivity rule of :func:`fit_from_steps`."""
    best = min(selection, key=selection.get)
    kind, deg = (best.split("+refl") + ["0"])[:2]
    with_refl = [k for k in selection if "+refl" in k]
    if two_reflectances:
        # two reflectances: keep a reflectivity term unless the model without it is better by the margin
        if deg == "0" and with_refl:
            alt = min(with_refl, key=selection.get)
            if selection[alt] <= selection[best] * (1.0 + REFLECTIVITY_DROP_MARGIN):
                best = alt
        return best
    # one reflectance: a reflectivity term is kept only when it beats the same model without it by the margin
    if deg != "0" and kind in selection and selection[kind] <= selection[best] * (1.0 + SELECTION_MARGIN):
        best = kind
    return best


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
    Held-out selection: variants are fitted on steps 0, 2, 4, ... (whole
    steps: all their frames and pixels) and judged on steps 1, 3, 5, ... by the
    RMS over held-out steps *and* reflectance halves (:func:`reflectance_halves`)
    of the mean residual, every pixel counting the same as in the score
    (:func:`held_out_rms`); the lowest wins. When the data show two
    reflectances (``two_reflectances``), the best model with a reflectivity
    term is kept unless the best one without it is lower by
    ``REFLECTIVITY_DROP_MARGIN``; with one reflectance a reflectivity term
    must beat the same model without it by ``SELECTION_MARGIN``.
    ``selection_estimate_m`` is the chosen variant's held-out RMS of the step
    means over all pixels: what it predicts is ``rms_corrected_m`` of the
    score on an independent track line (``selection_predicts``). The FPN
    median size is chosen by :func:`choose_median_size` between the FPN maps
    of the two halves.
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
    halves, separation = reflectance_halves(data)
    two_reflectances = separation > TWO_REFLECTANCE_SEPARATION
    selection, estimate = {}, {}
    for kind in kinds:
        for deg in degrees:
            try:
                cal = fit_joint(train, CYCLIC_VARIANTS[kind][0], modulation_hz, deg, wall,
                                iterations=SELECTION_ITERATIONS, cyclic_options=CYCLIC_VARIANTS[kind][1])
            except (ValueError, np.linalg.LinAlgError):
                continue
            name = f"{kind}+refl{deg}" if deg else kind
            selection[name] = held_out_rms(cal, test, halves)
            estimate[name] = held_out_rms(cal, test)
    if not selection:
        raise ValueError("no cyclic model could be fitted")
    best = _select(selection, two_reflectances)
    kind, deg = (best.split("+refl") + ["0"])[:2]
    deg = int(deg)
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
                 "selection_estimate_m": estimate[best], "selection_predicts": "rms_corrected_m",
                 "two_reflectances": bool(two_reflectances), "reflectance_separation": separation,
                 "steps": int(len(np.unique(data.step))), "points": int(data.step.size)})
    return DistanceCalibration(cal.cyclic, cal.fpn_m, cal.reflectivity, modulation_hz, info)
