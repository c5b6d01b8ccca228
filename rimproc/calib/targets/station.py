"""The board's LEDs in one station: found on the plain centroids, then refined by the chosen spot model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rimproc.calib.targets.board import LedBoard
from rimproc.calib.targets.detection import (TargetParams, background_subtracted, detect_blobs, refine_centroids,
                                             spot_sigma_px)
from rimproc.calib.targets.identification import identify_board, identify_board_among

__all__ = ["extract_station", "StationSpots", "find_station", "choose_spot_model", "choose_spot_model_by_fit",
           "refine_station"]


def extract_station(images: np.ndarray, board: LedBoard | None = None,
                    params: TargetParams = TargetParams(), spot_model: str | None = None) -> dict[str, np.ndarray] | None:
    """LED centroids of one station: mean of its frames, then :func:`detect_blobs` and :func:`identify_board`.

    When there are more spots than LEDs and they do not form the board, the
    brightest ``K + 1`` are tried (stray reflections are fainter than the LEDs).

    Parameters
    ----------
    images : (F, H, W) or (H, W) float
        Intensity frames of the station (averaged before thresholding: sqrt(F) less noise).
    board : LedBoard, optional
    params : TargetParams
    spot_model : {"disc", "gaussian", "centroid"}, optional
        How the centroids are refined (see :func:`choose_spot_model`); default:
        chosen from this station's own spots.

    Returns
    -------
    dict id -> (2,) float or None
    """
    imgs = np.asarray(images, dtype=float)
    mean = imgs if imgs.ndim == 2 else np.nanmean(imgs, axis=0)
    board = board or LedBoard.default()
    spots = find_station(mean, board, params)
    if spots is None or not params.refine:
        return None if spots is None else spots.centroid_px
    return refine_station(mean, spots, spot_model or choose_spot_model([spots], params), params)


@dataclass(frozen=True)
class StationSpots:
    """The board's LEDs found in one station's image.

    Attributes
    ----------
    centroid_px : dict id -> (2,) float
        Plain intensity-weighted centroids (u, v) [px].
    flux : dict id -> float
        Background-subtracted light of each spot.
    flatness : float
        Median ``flux / (2 pi peak sqrt(det C))`` of the spots (1 for a
        Gaussian, 2 for a flat disc; see :attr:`Blobs.spread_px2`).
    sigma_px : float
        Median ``sqrt(flux / (2 pi peak))`` (a Gaussian's sigma) [px].
    """

    centroid_px: dict
    flux: dict
    flatness: float
    sigma_px: float


def find_station(mean: np.ndarray, board: LedBoard | None = None,
                 params: TargetParams = TargetParams()) -> StationSpots | None:
    """Plain centroids of the board's LEDs in a station's mean image, and the shape of their spots.

    Returns
    -------
    StationSpots or None
        None when the blobs do not form the board.
    """
    import dataclasses

    board = board or LedBoard.default()
    blobs = detect_blobs(mean, dataclasses.replace(params, refine=False))
    found = identify_board(blobs.centroid_px, board, params)
    keep = np.arange(len(blobs.flux))
    n_leds = board.rows * board.cols + 1
    if found is None and len(blobs.flux) > n_leds:
        # stray light (reflections, a lamp, residuals along the scene's edges) is fainter
        # than the LEDs: retry with the brightest spots (by peak: extended residuals add up)
        brightest = np.argsort(blobs.peak)[::-1]
        keep = brightest[:n_leds]
        found = identify_board(blobs.centroid_px[keep], board, params)
        if found is None:
            # every LED is imaged by the same lens, so their spots share one size however bright they
            # are (a blurred, obliquely seen LED is dim but as wide as the others), while noise and
            # residuals are single pixels or streaks: retry among the spots of the LEDs' size
            size = _spot_sigma(blobs)
            typical = float(np.median(size[brightest[:n_leds // 2]]))
            # (brightest first); among those, a stray brighter than the dimmest LEDs lies off the
            # board's grid: left out
            alike = brightest[np.abs(np.log(size[brightest] / typical)) < np.log(1.5)]
            found = identify_board_among(blobs.centroid_px[alike], board, params)
            keep = alike
    if found is None:
        return None
    row_of = {tuple(c): k for k, c in zip(keep, blobs.centroid_px[keep])}
    rows = np.array([row_of[tuple(found[i])] for i in found])
    flatness = float(np.median(blobs.flux[rows] / (blobs.peak[rows] * 2.0 * np.pi * blobs.spread_px2[rows])))
    sigma_px = float(np.median(_spot_sigma(blobs)[rows]))
    return StationSpots(found, {i: float(blobs.flux[r]) for i, r in zip(found, rows)}, flatness, sigma_px)


def _spot_sigma(blobs) -> np.ndarray:
    """Each blob's width as a Gaussian's sigma, ``sqrt(flux / (2 pi peak))`` [px]."""
    return np.sqrt(blobs.flux / (2.0 * np.pi * np.maximum(blobs.peak, 1e-12)))


def choose_spot_model(stations, params: TargetParams = TargetParams()) -> str:
    """The spot model of a camera's LED images, from the shapes of its stations' spots.

    Parameters
    ----------
    stations : sequence of StationSpots
        From :func:`find_station`, one per station.
    params : TargetParams

    Returns
    -------
    {"disc", "gaussian", "centroid"}
        "disc" when the spots are flat (median flatness of the stations
        with the larger half of the spots above ``refine_max_flatness``) and
        ``disc_fit`` is on: the LEDs are imaged
        sharply and each is fitted by its pixel-coverage model; "centroid"
        when they are flat (no disc fit) or about a pixel small (median sigma
        below ``refine_min_sigma_px``): a Gaussian window would lock them to
        the pixel grid; "gaussian" otherwise (blurred spots: the windowed,
        deblended centroid of :func:`refine_centroids`).

    Notes
    -----
    The optics are the same at every station, so the choice is made once for
    the recording: a far station's spots of a pixel or two look as Gaussian
    as they look flat (flatness 1.08-1.22 on the rendered SR-2 field's far stations), the
    near ones tell (1.41-1.66).
    """
    flat = np.array([st.flatness for st in stations], dtype=float)
    sig = np.array([st.sigma_px for st in stations], dtype=float)
    sigma = float(np.median(sig))
    # the shape shows on the larger spots: a pixelised 1-px disc looks as Gaussian as it looks flat
    flatness = float(np.median(flat[sig >= sigma]))
    if flatness > params.refine_max_flatness:
        return "disc" if params.disc_fit else "centroid"
    return "centroid" if sigma < params.refine_min_sigma_px else "gaussian"


def choose_spot_model_by_fit(stations, board: LedBoard | None = None, params: TargetParams = TargetParams(),
                             max_stations: int = 8) -> str:
    """The spot model whose centres fit the planar board best: the spots' shape's choice or the plain centroid.

    Parameters
    ----------
    stations : sequence of (mean image, StationSpots)
        The recording's found stations.
    board : LedBoard, optional
    params : TargetParams
    max_stations : int
        At most this many stations, evenly spread over the sequence, are compared.

    Returns
    -------
    {"centroid", "gaussian", "disc"}
        "centroid" when :func:`choose_spot_model` (the spots' shape) says so;
        else whichever of its choice and the plain centroid gives the least
        median (over stations) RMS residual of the board's LED centres from
        the homography fitted to them.

    Notes
    -----
    The board is planar, so its LEDs' image is a homography of the board up to
    the lens distortion, which every model shares: the residual measures the
    centres' own error without any truth. Which model is right depends on the
    optics. 2D RMS against the true projections (one seed each), and what this
    rule chose in each case: on the rendered SR-2 field through the lens, the
    plain centroid (PSF sigma 0.3, 1 and 2 px: 0.10, 0.03 and 0.21 px, against
    0.26, 0.16 and 0.30 for the Gaussian window, which the spots' shape, see
    :func:`choose_spot_model`, picks at 1 and 2 px); on ideal Gaussian spots the
    Gaussian window (sigma 0.8 and 1.2 px: 0.006 and 0.003 px against 0.024 and
    0.042).
    """
    import cv2

    board = board or LedBoard.default()
    shaped = choose_spot_model([st for _, st in stations], params)
    if shaped == "centroid":
        return shaped
    models = (shaped, "centroid")
    pick = np.unique(np.linspace(0, len(stations) - 1, min(len(stations), max_stations)).round().astype(int))
    resid = {m: [] for m in models}
    for k in pick:
        mean, spots = stations[k]
        for m in models:
            found = refine_station(mean, spots, m, params)
            ids = [i for i in board.ids if i in found]
            grid = board.points_m[[board.ids.index(i) for i in ids], :2]
            img = np.array([found[i] for i in ids], dtype=float)
            H, _ = cv2.findHomography(grid, img, 0)
            if H is None:
                continue
            fit = cv2.perspectiveTransform(grid.reshape(-1, 1, 2), H).reshape(-1, 2)
            resid[m].append(float(np.sqrt(np.mean(np.sum((fit - img) ** 2, axis=1)))))
    med = {m: float(np.median(v)) if v else np.inf for m, v in resid.items()}
    return min(models, key=lambda m: med[m])


def refine_station(mean: np.ndarray, spots: StationSpots, spot_model: str,
                   params: TargetParams = TargetParams(), with_sigma: bool = False):
    """Refined LED centres of a station (see :func:`choose_spot_model` for ``spot_model``).

    Parameters
    ----------
    mean, spots, spot_model, params
        The station's mean image, its spots, the recording's spot model.
    with_sigma : bool
        Also return each centre's standard deviation as its own fit
        estimates it (the disc fit's, see
        :func:`rimproc.calib.disc_fit.fit_disc`); NaN where there is no such
        estimate (centroids, Gaussian windows, discs the fit refused).

    Returns
    -------
    centres : dict id -> (2,) float
    sigma_px : dict id -> float
        Only with ``with_sigma``: ``sqrt(trace(C) / 2)`` of the centre's covariance [px].
    """
    ids = list(spots.centroid_px)
    unknown = {i: float("nan") for i in ids}
    if spot_model == "centroid":
        return (spots.centroid_px, unknown) if with_sigma else spots.centroid_px
    if spot_model not in ("disc", "gaussian"):
        raise ValueError(f"unknown spot model {spot_model!r}")
    cents = np.array([spots.centroid_px[i] for i in ids])
    diff, noise = background_subtracted(mean, params)
    lit = diff > params.k_sigma * noise
    if spot_model == "disc":
        centres, sigma = _disc_centres(mean, lit, cents, params)
        centres = dict(zip(ids, centres))
        return (centres, dict(zip(ids, sigma))) if with_sigma else centres
    # refine the board's LEDs only: their own spot width, their own neighbours deblended
    fluxes = np.array([spots.flux[i] for i in ids])
    spot_sigma = spot_sigma_px(diff, cents, fluxes)
    if params.threshold == "tophat":
        # the opening bulges between close wide spots: the windowed centroid gets a smooth
        # background interpolated from the pixels away from every spot instead
        diff = mean - _masked_background(mean, lit, int(np.ceil(3.0 * spot_sigma)), params.background_px / 3.0)
    cents, _ = refine_centroids(diff, cents, fluxes)
    return (dict(zip(ids, cents)), unknown) if with_sigma else dict(zip(ids, cents))


def _disc_centres(mean: np.ndarray, spots: np.ndarray, cents: np.ndarray,
                  params: TargetParams) -> tuple[np.ndarray, np.ndarray]:
    """Centres (K, 2) of sharply imaged LED discs by :func:`rimproc.calib.disc_fit.fit_disc` (centroid
    where it fails), and their standard deviations (K,) as the fits estimate them (NaN for a centroid).

    Parameters
    ----------
    mean : (H, W) float
        Station image.
    spots : (H, W) bool
        Pixels above the detection threshold (left out of the background).
    cents : (K, 2) float
        The LEDs' centroids [px].
    params : TargetParams

    Notes
    -----
    The background is interpolated from the pixels away from every spot
    (:func:`_masked_background`); each fit sees a square patch around its
    centroid, wider than the spot by two pixels, with the pixels nearer to
    another LED's centroid than to its own left out.
    """
    from rimproc.calib.disc_fit import DiscFitParams, fit_disc

    h, w = mean.shape
    diff = mean - _masked_background(mean, spots, 2, params.background_px / 3.0)
    out = cents.copy()
    sigma = np.full(len(cents), np.nan)
    for k, (u, v) in enumerate(cents):
        iu, iv = int(round(u)), int(round(v))
        # spot extent from the thresholded pixels next to the centroid
        r_lit = 0
        for r in range(1, 12):
            sq = spots[max(iv - r, 0):iv + r + 1, max(iu - r, 0):iu + r + 1]
            inner = spots[max(iv - r + 1, 0):iv + r, max(iu - r + 1, 0):iu + r]
            if sq.sum() == inner.sum():  # no lit pixel on the square's border
                break
            r_lit = r
        half = r_lit + 2
        v0, v1, u0, u1 = max(iv - half, 0), min(iv + half + 1, h), max(iu - half, 0), min(iu + half + 1, w)
        vv, uu = np.mgrid[v0:v1, u0:u1]
        d_own = (uu - u) ** 2 + (vv - v) ** 2
        others = np.delete(cents, k, axis=0)
        d_other = np.min((uu[..., None] - others[:, 0]) ** 2 + (vv[..., None] - others[:, 1]) ** 2, axis=-1)
        own = d_own < d_other
        patch = diff[v0:v1, u0:u1]
        wgt = np.where(own, np.clip(patch, 0.0, None), 0.0)
        total = wgt.sum()
        if total <= 0:
            continue
        cu, cv = (wgt * uu).sum() / total, (wgt * vv).sum() / total
        duv = np.stack([uu - cu, vv - cv])
        mom = np.einsum("ixy,jxy,xy->ij", duv, duv, wgt) / total
        fit, cov = fit_disc(patch, (v0, u0), (cu, cv), mom, total, mask=own, with_covariance=True)
        if fit is not None and np.linalg.norm(fit - cents[k]) <= DiscFitParams().max_shift_px:
            out[k] = fit
            sigma[k] = float(np.sqrt(np.trace(cov) / 2.0))
    return out, sigma


def _masked_background(img: np.ndarray, spots: np.ndarray, grow_px: int, smooth_px: float) -> np.ndarray:
    """Smooth background of ``img`` interpolated from the pixels away from every spot.

    Notes
    -----
    Normalised convolution: ``b = G * (m I) / G * m`` with ``m`` the indicator
    of the pixels outside the spots grown by ``grow_px`` and ``G`` a Gaussian
    of ``smooth_px`` (3 and 9 times wider where the spots leave less than 5 %
    of that neighbourhood; the median of all free pixels beyond).
    Unlike the opening, it does not rise between close spots (far, tilted
    views put them 5 px apart), which would pull the outer LEDs' centroids
    inwards and shrink the imaged board (a focal-length bias).
    """
    from scipy import ndimage

    m = ~ndimage.binary_dilation(spots, structure=np.ones((3, 3)), iterations=max(int(grow_px), 1))
    if not m.any():
        return np.full_like(img, np.median(img))
    out = np.full_like(img, float(np.median(img[m])))
    todo = np.ones(img.shape, dtype=bool)
    for g in (float(smooth_px), 3.0 * float(smooth_px), 9.0 * float(smooth_px)):
        num = ndimage.gaussian_filter(np.where(m, img, 0.0), g, mode="nearest")
        den = ndimage.gaussian_filter(m.astype(float), g, mode="nearest")
        ok = todo & (den > 0.05)
        out[ok] = num[ok] / den[ok]
        todo &= ~ok
    return out
