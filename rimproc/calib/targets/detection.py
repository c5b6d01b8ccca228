"""LED spots in an intensity image: threshold, blobs, intensity-weighted centroids and their refinement.

References
----------
Kahlmann, Remondino, Guillaume: "Range imaging technology: new developments
and applications for people identification and tracking", sec. 3.2 (targets
extracted by threshold and centroid operator).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TargetParams", "Blobs", "detect_blobs", "background_subtracted", "refine_centroids", "spot_sigma_px"]


@dataclass(frozen=True)
class TargetParams:
    """Settings of LED extraction.

    Attributes
    ----------
    threshold : {"tophat", "global", "adaptive"}
        "tophat" (default): the threshold on the image minus its grey-scale
        opening by a ``tophat_px`` square (white top-hat), which removes every
        structure wider than the square -- the lit scene, the board plate's
        edges, illumination fall-off -- and keeps the small LED spots;
        "global": one threshold for the image, ``median + k * sigma``;
        "adaptive": the same on the image minus its local median background
        (``background_px`` wide), for uneven illumination.
    k_sigma : float
        Threshold in robust noise sigmas (1.4826 * MAD of the background).
    background_px : int
        Window of the local median background (adaptive mode) [px].
    tophat_px : int
        Side of the opening's square (tophat mode) [px]: wider than an LED
        spot, narrower than the gaps between the board's spots.
    min_area_px, max_area_px : int
        Accepted blob sizes (pixels above threshold).
    max_elongation : float
        Largest ratio of the blob's principal standard deviations (round LEDs),
        each with the pixel's own 1/12 px^2 added (a spot of two or three
        pixels is an LED, not a streak). A spot clipped at the full well (two
        or more pixels at exactly its peak) may be longer: saturated, it
        blooms along the columns.
    max_spread : float
        Largest ratio of the blob's light-weighted spread ellipse area
        ``4 pi sqrt(det C)`` (C its second moments, plus 1/12 px^2) to its
        effective area flux / peak (1 for a flat disc, 2 for a Gaussian spot):
        a spot's light is concentrated, a scene edge's thin residual of the
        background subtraction (an L along a board side) is not.
    border_px : int
        Blobs touching this margin of the image are dropped (cut centroids).
    grid_tolerance : float
        Largest distance of an LED from its grid node after the homography, in pitches
        (of the cue from its place: half of it).
    ring_px : int
        Top-hat mode: the plain centroid is taken above a plane fitted to the
        free pixels of a ring this wide around the spot's window [px]
        (symmetric on a sloping background, unlike the opening).
    front_only : bool
        Accept only labellings that show the board's front unmirrored (the
        LEDs emit to the front; a mirrored fit is a misidentification).
    min_board_leds : int
        A board is identified with at least this many of its grid LEDs (and
        the cue): LEDs cut by the image border or lost in the dark are left
        out (20 of the 5 x 5: an edge row or column, or five scattered).
    refine : bool
        Refine the centroids by a Gaussian-windowed centroid with neighbouring
        spots subtracted (see :func:`detect_blobs`); False: the plain
        intensity-weighted centroid over the thresholded spot grown by one pixel.
    refine_min_sigma_px : float
        The refinement is applied only when the board's spots are at least this
        wide (median ``sqrt(flux / (2 pi peak))``, pixel integration included)
        [px]. Spots of about a pixel (a small LED seen without blur) carry
        too few pixels for a Gaussian window: its centroid locks to the pixel
        grid (0.15 px RMS on rendered 0.5-0.7 px spots against 0.05 px for
        the plain centroid).
    refine_max_flatness : float
        ... and only when they are Gaussian-like: median ``flux / (2 pi peak
        sqrt(det C))`` (see :attr:`Blobs.spread_px2`) at most this; 1 for a
        Gaussian spot, 2 for a flat disc (1.1-1.7 once pixelised). A sharply
        imaged LED disc is no Gaussian, and the windowed centroid with
        Gaussian deblending is then biased.
    disc_fit : bool
        When the spots are flat discs (flatness above ``refine_max_flatness``),
        replace each centroid by the centre of a least-squares fit of the
        disc's pixel-coverage model (:func:`rimproc.calib.disc_fit.fit_disc`),
        which does not lock to the pixel grid (rendered 1-2.5 px LED discs:
        0.005 px RMS against 0.013 px for the centroid, on ideal images).
    flat_field : bool
        Before the LEDs of a recording are measured (after they are
        found), divide its station images by the camera's flat field (PRNU) estimated from their own
        backgrounds (:func:`rimproc.calib.flatfield.estimate_flat_field`;
        needs five stations or more).
    """

    threshold: str = "tophat"
    k_sigma: float = 8.0
    background_px: int = 15
    tophat_px: int = 7
    min_area_px: int = 1
    max_area_px: int = 400
    max_elongation: float = 3.0
    max_spread: float = 4.0
    border_px: int = 1
    grid_tolerance: float = 0.3
    refine: bool = True
    refine_min_sigma_px: float = 0.8
    refine_max_flatness: float = 1.3
    ring_px: int = 3
    front_only: bool = True
    min_board_leds: int = 20
    disc_fit: bool = True
    flat_field: bool = True


@dataclass(frozen=True)
class Blobs:
    """Connected bright regions of an image.

    Attributes
    ----------
    centroid_px : (M, 2) float
        Intensity-weighted centroids (u, v) [px], background removed.
    area_px : (M,) int
        Pixels above threshold.
    flux : (M,) float
        Sum of background-subtracted intensity over the centroid window.
    peak : (M,) float
        Largest background-subtracted pixel of each blob.
    spread_px2 : (M,) float
        ``sqrt(det C)`` of the light-weighted second moments C over the centroid
        window, plus 1/12 px^2 a coordinate (the pixel box) [px^2]; sigma^2 for
        a round Gaussian spot, R^2 / 4 for a flat disc of radius R.
    """

    centroid_px: np.ndarray
    area_px: np.ndarray
    flux: np.ndarray
    peak: np.ndarray | None = None
    spread_px2: np.ndarray | None = None


def detect_blobs(image: np.ndarray, params: TargetParams = TargetParams()) -> Blobs:
    """Threshold, connected components, size/shape checks and intensity-weighted centroids.

    Parameters
    ----------
    image : (H, W) float
        Intensity (offset B) image, or the mean over a station's frames.
    params : TargetParams

    Returns
    -------
    Blobs

    Notes
    -----
    Background b (grey opening of I by a square, plus the local median of ``I`` minus
    that opening, which sits about 1.4 sigma above it on pure noise: the white
    top-hat; or the global median, or a local median filter), noise sigma (top-hat: a local map, :func:`_local_noise`; else
    ``sigma = 1.4826 * median(|I - b - median(I - b)|)``); pixels with
    ``I - b > k * sigma`` form 8-connected components. Each accepted component,
    grown by one pixel, gives the centroid
    ``u_c = sum(w u) / sum(w)``, ``w = max(I - b, 0)`` (centroid operator of
    the seed paper, sec. 3.2). With ``params.refine`` these are refined by
    :func:`refine_centroids` (windowed centroid, close spots deblended).
    """
    from scipy import ndimage

    diff, sigma = background_subtracted(image, params)
    mask = diff > params.k_sigma * sigma
    labels, n = ndimage.label(mask, structure=np.ones((3, 3)))
    labels, n = _split_merged(labels, n, diff, params.k_sigma * sigma)
    h, w = diff.shape
    vv, uu = np.mgrid[0:h, 0:w]
    cents, areas, fluxes, peaks, spreads = [], [], [], [], []
    recorded = np.asarray(image, dtype=float)
    raw = None
    if params.threshold == "tophat":
        raw = np.where(np.isfinite(recorded), recorded, np.nanmedian(recorded) if np.isfinite(recorded).any() else 0.0)
        busy = ndimage.binary_dilation(labels > 0, structure=np.ones((3, 3)), iterations=2)
    if n:
        grown = ndimage.grey_dilation(labels, size=(3, 3))
        slices = ndimage.find_objects(labels)
        for lab, sl in enumerate(slices, start=1):
            if sl is None:
                continue
            comp = labels[sl] == lab
            area = int(comp.sum())
            if not (params.min_area_px <= area <= params.max_area_px):
                continue
            if (sl[0].start < params.border_px or sl[1].start < params.border_px
                    or sl[0].stop > h - params.border_px or sl[1].stop > w - params.border_px):
                continue
            # window: the component grown by one pixel (not into another component)
            r0, r1 = max(sl[0].start - 1, 0), min(sl[0].stop + 1, h)
            c0, c1 = max(sl[1].start - 1, 0), min(sl[1].stop + 1, w)
            win = (grown[r0:r1, c0:c1] == lab) & ((labels[r0:r1, c0:c1] == 0) | (labels[r0:r1, c0:c1] == lab))
            wd = np.where(win, np.clip(diff[r0:r1, c0:c1], 0.0, None), 0.0)
            total = wd.sum()
            if total <= 0:
                continue
            ud = float((wd * uu[r0:r1, c0:c1]).sum() / total)
            vd = float((wd * vv[r0:r1, c0:c1]).sum() / total)
            du, dv = uu[r0:r1, c0:c1] - ud, vv[r0:r1, c0:c1] - vd
            cov = np.array([[(wd * du * du).sum(), (wd * du * dv).sum()],
                            [(wd * du * dv).sum(), (wd * dv * dv).sum()]]) / total
            # Sheppard's 1/12 px^2 of the pixel box: a spot of 2-3 pixels is round, not a streak
            ev = np.linalg.eigvalsh(cov + np.eye(2) / 12.0)
            if area >= 3:
                # a spot clipped at the full well (two or more pixels at its very peak) blooms into a streak
                # along the columns (a CCD's transfer direction): saturated, it is no scene edge's residual
                top = recorded[sl][comp]
                clipped = np.count_nonzero(top >= top.max() * (1.0 - 1e-6)) >= 2
                if ev[0] <= 0 or (np.sqrt(ev[1] / ev[0]) > params.max_elongation and not clipped):
                    continue
                # compact: the light's spread ellipse (4 pi sqrt(det)) against its flux / peak
                # (2 for a Gaussian spot, 1 for a flat disc)
                if 4.0 * np.pi * np.sqrt(ev[0] * ev[1]) > params.max_spread * total / wd.max():
                    continue
            if raw is not None:
                # centroid above a plane fitted to the free pixels around the spot: the opening
                # under a spot on a sloping background (the lit board) sits high on the down-slope
                # side and would push every centroid up-slope, towards the image centre
                plane = _ring_plane(raw, busy, (r0, r1, c0, c1), params.ring_px)
                if plane is not None:
                    wm = np.where(win, np.clip(raw[r0:r1, c0:c1] - plane, 0.0, None), 0.0)
                    if wm.sum() > 0:
                        ud = float((wm * uu[r0:r1, c0:c1]).sum() / wm.sum())
                        vd = float((wm * vv[r0:r1, c0:c1]).sum() / wm.sum())
            cents.append((ud, vd))
            areas.append(area)
            fluxes.append(float(total))
            peaks.append(float(diff[sl][comp].max()))
            spreads.append(float(np.sqrt(max(ev[0], 0.0) * ev[1])))
    cents = np.array(cents, dtype=float).reshape(-1, 2)
    fluxes = np.array(fluxes, dtype=float)
    if params.refine and len(cents):
        cents, fluxes = refine_centroids(diff, cents, fluxes)
    return Blobs(cents, np.array(areas, dtype=int), fluxes, np.array(peaks, dtype=float),
                 np.array(spreads, dtype=float))


def _ring_plane(img: np.ndarray, busy: np.ndarray, window, ring_px: int) -> np.ndarray | None:
    """Background plane over ``window`` = (r0, r1, c0, c1), fitted to the free pixels of a ring around it.

    The ring is the window grown by ``ring_px``, minus every pixel near a
    blob (``busy``); least squares ``b = a0 + a1 u + a2 v``. None when fewer
    than 8 free pixels remain.
    """
    h, w = img.shape
    r0, r1, c0, c1 = window
    R0, R1, C0, C1 = max(r0 - ring_px, 0), min(r1 + ring_px, h), max(c0 - ring_px, 0), min(c1 + ring_px, w)
    vv, uu = np.mgrid[R0:R1, C0:C1]
    free = ~busy[R0:R1, C0:C1]
    free &= ~((vv >= r0) & (vv < r1) & (uu >= c0) & (uu < c1))
    if free.sum() < 8:
        return None
    A = np.column_stack([np.ones(free.sum()), uu[free] - c0, vv[free] - r0])
    coef, *_ = np.linalg.lstsq(A, img[R0:R1, C0:C1][free], rcond=None)
    wv, wu = np.mgrid[r0:r1, c0:c1]
    return coef[0] + coef[1] * (wu - c0) + coef[2] * (wv - r0)


def background_subtracted(image: np.ndarray, params: TargetParams = TargetParams()):
    """The image minus its background, and the noise sigma the threshold is counted in.

    Parameters
    ----------
    image : (H, W) float
        Intensity image (non-finite pixels are replaced by the median).
    params : TargetParams
        ``threshold``, ``tophat_px``, ``background_px``.

    Returns
    -------
    diff : (H, W) float
        ``I - b`` (see :func:`detect_blobs`).
    sigma : float or (H, W) float
        Noise sigma (a map in top-hat mode).
    """
    from scipy import ndimage

    img = np.asarray(image, dtype=float)
    if img.ndim != 2:
        raise ValueError(f"image must be (H, W), got {img.shape}")
    finite = np.isfinite(img)
    img = np.where(finite, img, np.nanmedian(img) if finite.any() else 0.0)
    if params.threshold == "tophat":
        bg = ndimage.grey_opening(img, size=(params.tophat_px, params.tophat_px), mode="nearest")
    elif params.threshold == "adaptive":
        bg = ndimage.median_filter(img, size=params.background_px, mode="nearest")
    elif params.threshold == "global":
        bg = np.full_like(img, np.median(img))
    else:
        raise ValueError(f"unknown threshold method {params.threshold!r}")
    diff = img - bg
    if params.threshold == "tophat":
        # the opening of noise sits ~1.4 sigma low: remove that bias by the top-hat's local median
        diff -= ndimage.median_filter(diff, size=params.background_px, mode="nearest")
        sigma = _local_noise(img, params.background_px)
        if not np.median(sigma) > 0:  # a noise-free image: count in the spread of the top-hat itself
            sigma = np.maximum(sigma, max(1.4826 * np.median(np.abs(diff)), np.std(diff), 1e-12))
    else:
        mad = np.median(np.abs(diff - np.median(diff)))
        sigma = 1.4826 * mad if mad > 0 else max(np.std(diff), 1e-12)
    return diff, sigma


#: median |x - median3x3(x)| of white Gaussian noise, in units of its sigma
_MED3_MAD_PER_SIGMA = 0.8621 / 1.4826


def _local_noise(img: np.ndarray, window_px: int) -> np.ndarray:
    """Map of the local noise sigma: robust spread of the image minus its 3 x 3 median.

    Notes
    -----
    ``sigma = median_w(|I - med3(I)|) / 0.5815`` over a ``window_px`` square
    (0.5815 sigma is that median for white Gaussian noise). It follows
    signal-dependent noise -- shot noise and the photo-response
    non-uniformity, both growing with the light -- so a brightly lit wall's
    pixel-to-pixel texture does not pass for LEDs while faint LEDs on the
    dark board still do. Small spots hardly move the median of the window.
    Zero where the image is noise-free.
    """
    from scipy import ndimage

    resid = np.abs(img - ndimage.median_filter(img, size=3, mode="nearest"))
    sig = ndimage.median_filter(resid, size=window_px, mode="nearest") / _MED3_MAD_PER_SIGMA
    return sig


def _spot_model(shape_hw, window, centre, flux, sigma_px):
    """Pixel-integrated Gaussian spot on the patch ``window`` = (r0, r1, c0, c1)."""
    from scipy.special import erf

    r0, r1, c0, c1 = window
    s = np.sqrt(2.0) * sigma_px
    cu = 0.5 * np.diff(erf((np.arange(c0, c1 + 1) - 0.5 - centre[0]) / s))
    cv = 0.5 * np.diff(erf((np.arange(r0, r1 + 1) - 0.5 - centre[1]) / s))
    return flux * np.outer(cv, cu)


def spot_sigma_px(diff: np.ndarray, cents: np.ndarray, fluxes: np.ndarray) -> float:
    """Median over spots of ``sqrt(flux / (2 pi peak))`` (a Gaussian's sigma from its flux and peak) [px]."""
    h, w = diff.shape
    peaks = []
    for (u, v) in cents:
        iu, iv = int(round(u)), int(round(v))
        peaks.append(diff[min(max(iv, 0), h - 1), min(max(iu, 0), w - 1)])
    peaks = np.maximum(np.array(peaks), 1e-12)
    return float(np.median(np.sqrt(np.asarray(fluxes) / (2.0 * np.pi * peaks))))


def refine_centroids(diff: np.ndarray, cents: np.ndarray, fluxes: np.ndarray, iterations: int = 6):
    """Gaussian-windowed centroids with neighbouring spots subtracted (deblending).

    Notes
    -----
    The spot width sigma is the median over spots of
    ``sqrt(flux / (2 pi peak))`` (a Gaussian's flux-to-peak ratio). Each
    iteration subtracts every other spot's model (pixel-integrated Gaussian of
    the current centre and flux) from a patch of +-4 sigma and moves the centre
    by ``2 sum(w (x - c)) / sum(w)`` with ``w = I g(x - c)``, ``g`` a Gaussian
    window of the spot's sigma: the fixed point of this windowed centroid is
    the centre of any symmetric spot (it is SExtractor's XWIN), unbiased by
    the tails of close LEDs at far stations and by the threshold's truncation.
    """
    h, w = diff.shape
    sigma = min(max(spot_sigma_px(diff, cents, fluxes), 0.4), 5.0)
    half = int(np.ceil(4.0 * sigma))
    cents = cents.copy()
    fluxes = fluxes.copy()
    near = np.linalg.norm(cents[:, None] - cents[None], axis=2) < 2 * half + 1
    np.fill_diagonal(near, False)
    for _ in range(iterations):
        new = cents.copy()
        for k, (u, v) in enumerate(cents):
            iu, iv = int(round(u)), int(round(v))
            win = (max(iv - half, 0), min(iv + half + 1, h), max(iu - half, 0), min(iu + half + 1, w))
            r0, r1, c0, c1 = win
            patch = diff[r0:r1, c0:c1].copy()
            for j in np.flatnonzero(near[k]):
                patch -= _spot_model(diff.shape, win, cents[j], fluxes[j], sigma)
            vv, uu = np.mgrid[r0:r1, c0:c1]
            g = np.exp(-((uu - u) ** 2 + (vv - v) ** 2) / (2.0 * sigma ** 2))
            wgt = patch * g
            tot = wgt.sum()
            if tot <= 0:
                continue
            step = 2.0 * np.array([(wgt * (uu - u)).sum(), (wgt * (vv - v)).sum()]) / tot
            if np.all(np.abs(step) < 1.0):
                new[k] = (u + step[0], v + step[1])
            fluxes[k] = max(float(np.clip(patch, 0.0, None).sum()), 1e-12)
        cents = new
    return cents, fluxes


def _split_merged(labels: np.ndarray, n: int, diff: np.ndarray, threshold: float) -> tuple[np.ndarray, int]:
    """Split components holding several spots (distant, close LEDs) at half their weakest peak."""
    from scipy import ndimage

    peaks = (diff == ndimage.maximum_filter(diff, size=3)) & (labels > 0) & (diff > threshold)
    counts = np.bincount(labels[peaks], minlength=n + 1)
    out = labels.copy()
    nxt = n
    for lab in np.flatnonzero(counts > 1):
        comp = labels == lab
        level = 0.5 * diff[peaks & comp].min()
        sub, m = ndimage.label(comp & (diff > level), structure=np.ones((3, 3)))
        if m < 2:
            continue
        out[comp] = 0
        for k in range(1, m + 1):
            nxt += 1
            out[sub == k] = nxt
    if nxt == n:
        return labels, n
    # remap the labels densely (split spots keep their own labels even where they touch)
    uniq, dense = np.unique(out, return_inverse=True)
    return dense.reshape(out.shape), len(uniq) - 1
