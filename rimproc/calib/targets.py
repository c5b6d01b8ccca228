"""LED test-field targets: the board layout, and LED extraction by threshold + centroid.

The board layout (:class:`LedBoard`) is the contract between the LED-field
renderer and the target extractor: the renderer places LEDs exactly at
``LedBoard.default().points_m`` and ``.cue_point_m``; the extractor identifies
them by the same layout.

References
----------
Kahlmann, Remondino, Guillaume: "Range imaging technology: new developments
and applications for people identification and tracking", sec. 3.2 (planar
field of 25 NIR LEDs, targets extracted by threshold and centroid operator).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rimproc.errors import input_error

__all__ = ["LedBoard", "TargetParams", "Blobs", "detect_blobs", "background_subtracted", "identify_board",
           "extract_station", "StationSpots", "find_station", "choose_spot_model", "refine_station",
           "station_of_frames", "observations_from_recording"]


@dataclass(frozen=True)
class LedBoard:
    """Planar LED test field: a grid of LEDs plus one orientation-cue LED.

    Board frame (metres): origin at the centre of the grid, x to the right and
    y up as seen from the front (the LED side), z out of the LED face towards
    the viewer (right-handed). All LEDs lie in the plane z = 0 and emit towards
    +z. A camera in front of the board therefore has its optical axis roughly
    along -z of the board.

    Default layout (:meth:`default`): 5 x 5 grid, pitch 0.10 m, centred at the
    origin, so x, y in {-0.2, -0.1, 0, 0.1, 0.2} m. Ids are the strings
    "0" .. "24", row-major from the top-left LED seen from the front:
    ``id = 5*row + col``, ``x = (col - 2) * 0.10``, ``y = (2 - row) * 0.10``
    ("0" at (-0.2, +0.2), "4" at (+0.2, +0.2), "24" at (+0.2, -0.2)).
    The orientation cue is ONE extra LED with id "cue" at
    (+0.30, +0.15, 0) m: one pitch to the right of the right column, half a
    pitch below the top row. It lies on no grid line and no diagonal, so each
    of the 8 symmetries of the square grid (rotations and mirror images) moves
    it to a different place: it fixes the labelling uniquely.

    Attributes
    ----------
    ids : tuple of str
        Target ids of the grid LEDs, in the order of ``points_m``.
    points_m : (K, 3) float
        Grid LED centres in the board frame [m].
    cue_point_m : (3,) float
        The orientation-cue LED centre in the board frame [m].
    cue_id : str
        Id of the cue LED ("cue").
    rows, cols : int
        Grid shape.
    pitch_m : float
        Grid spacing [m].
    """

    ids: tuple[str, ...]
    points_m: np.ndarray
    cue_point_m: np.ndarray
    cue_id: str = "cue"
    rows: int = 5
    cols: int = 5
    pitch_m: float = 0.10

    @classmethod
    def grid(cls, rows: int = 5, cols: int = 5, pitch_m: float = 0.10,
             cue_offset_pitch: tuple[float, float] = (1.0, -0.5)) -> "LedBoard":
        """A ``rows x cols`` grid centred at the origin with the cue beside its top-right LED.

        Parameters
        ----------
        rows, cols : int
            Grid shape.
        pitch_m : float
            Spacing [m].
        cue_offset_pitch : (2,) float
            Cue position relative to the top-right grid LED, in pitches (x right, y up).
        """
        col, row = np.meshgrid(np.arange(cols), np.arange(rows))
        col, row = col.ravel(), row.ravel()
        x = (col - (cols - 1) / 2.0) * pitch_m
        y = ((rows - 1) / 2.0 - row) * pitch_m
        pts = np.stack([x, y, np.zeros_like(x)], axis=1)
        top_right = np.array([(cols - 1) / 2.0 * pitch_m, (rows - 1) / 2.0 * pitch_m, 0.0])
        cue = top_right + np.array([cue_offset_pitch[0], cue_offset_pitch[1], 0.0]) * pitch_m
        pts.setflags(write=False)
        cue.setflags(write=False)
        return cls(ids=tuple(str(i) for i in range(rows * cols)), points_m=pts,
                   cue_point_m=cue, rows=rows, cols=cols, pitch_m=pitch_m)

    @classmethod
    def default(cls) -> "LedBoard":
        """The project's LED field: 5 x 5 LEDs, 0.10 m pitch, cue at (+0.30, +0.15, 0) m."""
        return cls.grid()

    @property
    def size_m(self) -> float:
        """Largest extent of the grid [m] (used for relative accuracy 1:N)."""
        return float(max(self.rows - 1, self.cols - 1) * self.pitch_m)

    def all_ids(self) -> tuple[str, ...]:
        """Grid ids followed by the cue id."""
        return self.ids + (self.cue_id,)

    def all_points_m(self) -> np.ndarray:
        """(K+1, 3) grid points followed by the cue point [m]."""
        return np.vstack([self.points_m, self.cue_point_m[None, :]])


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
        pixels is an LED, not a streak).
    max_spread : float
        Largest ratio of the blob's light-weighted spread ellipse area
        ``4 pi sqrt(det C)`` (C its second moments, plus 1/12 px^2) to its
        effective area flux / peak (1 for a flat disc, 2 for a Gaussian spot):
        a spot's light is concentrated, a scene edge's thin residual of the
        background subtraction (an L along a board side) is not.
    border_px : int
        Blobs touching this margin of the image are dropped (cut centroids).
    grid_tolerance : float
        Largest distance of an LED from its grid node after the homography, in pitches.
    ring_px : int
        Top-hat mode: the plain centroid is taken above a plane fitted to the
        free pixels of a ring this wide around the spot's window [px]
        (symmetric on a sloping background, unlike the opening).
    front_only : bool
        Accept only labellings that show the board's front unmirrored (the
        LEDs emit to the front; a mirrored fit is a misidentification).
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
    :func:`_refine_centroids` (windowed centroid, close spots deblended).
    """
    from scipy import ndimage

    diff, sigma = background_subtracted(image, params)
    mask = diff > params.k_sigma * sigma
    labels, n = ndimage.label(mask, structure=np.ones((3, 3)))
    labels, n = _split_merged(labels, n, diff, params.k_sigma * sigma)
    h, w = diff.shape
    vv, uu = np.mgrid[0:h, 0:w]
    cents, areas, fluxes, peaks, spreads = [], [], [], [], []
    raw = None
    if params.threshold == "tophat":
        raw = np.asarray(image, dtype=float)
        raw = np.where(np.isfinite(raw), raw, np.nanmedian(raw) if np.isfinite(raw).any() else 0.0)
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
                if ev[0] <= 0 or np.sqrt(ev[1] / ev[0]) > params.max_elongation:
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
        cents, fluxes = _refine_centroids(diff, cents, fluxes)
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


def _spot_sigma(diff: np.ndarray, cents: np.ndarray, fluxes: np.ndarray) -> float:
    """Median over spots of ``sqrt(flux / (2 pi peak))`` (a Gaussian's sigma from its flux and peak) [px]."""
    h, w = diff.shape
    peaks = []
    for (u, v) in cents:
        iu, iv = int(round(u)), int(round(v))
        peaks.append(diff[min(max(iv, 0), h - 1), min(max(iu, 0), w - 1)])
    peaks = np.maximum(np.array(peaks), 1e-12)
    return float(np.median(np.sqrt(np.asarray(fluxes) / (2.0 * np.pi * peaks))))


def _refine_centroids(diff: np.ndarray, cents: np.ndarray, fluxes: np.ndarray, iterations: int = 6):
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
    sigma = min(max(_spot_sigma(diff, cents, fluxes), 0.4), 5.0)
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


def _hull(pts: np.ndarray) -> np.ndarray:
    """Indices of the convex-hull vertices of ``pts`` (M, 2), in hull order."""
    import cv2

    return cv2.convexHull(pts.astype(np.float32).reshape(-1, 1, 2), returnPoints=False).ravel()


def _quad_corners(pts: np.ndarray) -> np.ndarray | None:
    """The 4 convex-hull vertices with the sharpest turns (the grid's corners), in hull order.

    Edge LEDs on the hull turn by a few degrees (lens distortion bends the grid's
    sides), the corners by about 90 degrees.
    """
    idx = _hull(pts)
    if len(idx) < 4:
        return None
    h = pts[idx].astype(float)
    a = h - np.roll(h, 1, axis=0)
    b = np.roll(h, -1, axis=0) - h
    turn = np.abs(np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], np.sum(a * b, axis=1)))
    keep = np.sort(np.argsort(turn)[-4:])
    return h[keep]


def identify_board(centroid_px: np.ndarray, board: LedBoard | None = None,
                   params: TargetParams = TargetParams()) -> dict[str, np.ndarray] | None:
    """Label image blobs with the board's LED ids using the grid and the cue LED.

    Parameters
    ----------
    centroid_px : (M, 2) float
        Blob centroids [px]; exactly the grid LEDs plus the cue are expected.
    board : LedBoard, optional
        Default :meth:`LedBoard.default`.
    params : TargetParams
        ``grid_tolerance`` is used.

    Returns
    -------
    dict id -> (2,) float, or None
        Centroid of each grid LED and of the cue (id ``board.cue_id``); None
        when the blobs do not form the board (wrong count, no consistent grid,
        or the cue does not fix the labelling uniquely).

    Notes
    -----
    For each blob taken as the cue, the remaining blobs' convex hull gives the
    grid's 4 corners; for each of the 8 assignments of these corners to the
    grid corners (4 rotations, 2 mirror senses) a homography maps the image to
    grid coordinates; it is accepted when every LED falls within
    ``grid_tolerance`` pitches of a distinct node, refined on all nodes, and
    when it maps the candidate cue onto the board's cue position. The cue's
    place is asymmetric, so exactly one assignment survives.
    """
    import cv2

    board = board or LedBoard.default()
    pts = np.asarray(centroid_px, dtype=float).reshape(-1, 2)
    n_grid = board.rows * board.cols
    if len(pts) != n_grid + 1:
        return None
    # grid coordinates (col, row) of each board LED and the cue
    gc = np.column_stack([board.points_m[:, 0] / board.pitch_m + (board.cols - 1) / 2.0,
                          (board.rows - 1) / 2.0 - board.points_m[:, 1] / board.pitch_m])
    cue_g = np.array([board.cue_point_m[0] / board.pitch_m + (board.cols - 1) / 2.0,
                      (board.rows - 1) / 2.0 - board.cue_point_m[1] / board.pitch_m])
    corners_g = np.array([[0, 0], [board.cols - 1, 0], [board.cols - 1, board.rows - 1],
                          [0, board.rows - 1]], dtype=float)
    node_index = {(int(round(c)), int(round(r))): k for k, (c, r) in enumerate(gc)}
    tol = params.grid_tolerance
    found = []
    for ci in _hull(pts):  # the cue lies outside the grid, so on the hull of all blobs
        rest_idx = np.delete(np.arange(len(pts)), ci)
        rest = pts[rest_idx]
        quad = _quad_corners(rest)
        if quad is None:
            continue
        for mirror in (False, True):
            q = quad[::-1] if mirror else quad
            for rot in range(4):
                src = np.roll(q, rot, axis=0)
                H, _ = cv2.findHomography(src, corners_g, 0)
                if H is None:
                    continue
                g = cv2.perspectiveTransform(rest.reshape(-1, 1, 2), H).reshape(-1, 2)
                nodes = np.round(g)
                if np.max(np.abs(g - nodes)) > tol:
                    continue
                keys = [(int(a), int(b)) for a, b in nodes]
                if len(set(keys)) != n_grid or any(k not in node_index for k in keys):
                    continue
                order = np.array([node_index[k] for k in keys])
                H2, _ = cv2.findHomography(rest, gc[order], 0)
                if H2 is None:
                    continue
                g2 = cv2.perspectiveTransform(pts[[ci]].reshape(-1, 1, 2), H2).reshape(2)
                if np.linalg.norm(g2 - cue_g) > 2 * tol:
                    continue
                if params.front_only:
                    # the LEDs shine to the front only, so the image is never the board's mirror:
                    # grid (col right, row down) and image (u right, v down) keep their orientation
                    at = {int(o): k for k, o in enumerate(order)}
                    o0 = rest[at[node_index[(0, 0)]]]
                    oc = rest[at[node_index[(board.cols - 1, 0)]]] - o0
                    orow = rest[at[node_index[(0, board.rows - 1)]]] - o0
                    if oc[0] * orow[1] - oc[1] * orow[0] <= 0:
                        continue
                found.append((ci, rest_idx, order))
    if len({(c, tuple(o)) for c, _, o in found}) != 1:
        return None
    ci, rest_idx, order = found[0]
    out = {board.ids[order[k]]: pts[rest_idx[k]] for k in range(n_grid)}
    out[board.cue_id] = pts[ci]
    return out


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
        keep = np.argsort(blobs.peak)[::-1][:n_leds]
        found = identify_board(blobs.centroid_px[keep], board, params)
    if found is None:
        return None
    row_of = {tuple(c): k for k, c in zip(keep, blobs.centroid_px[keep])}
    rows = np.array([row_of[tuple(found[i])] for i in found])
    flatness = float(np.median(blobs.flux[rows] / (blobs.peak[rows] * 2.0 * np.pi * blobs.spread_px2[rows])))
    sigma_px = float(np.median(np.sqrt(blobs.flux[rows] / (2.0 * np.pi * np.maximum(blobs.peak[rows], 1e-12)))))
    return StationSpots(found, {i: float(blobs.flux[r]) for i, r in zip(found, rows)}, flatness, sigma_px)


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
        deblended centroid of :func:`_refine_centroids`).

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
    spot_sigma = _spot_sigma(diff, cents, fluxes)
    if params.threshold == "tophat":
        # the opening bulges between close wide spots: the windowed centroid gets a smooth
        # background interpolated from the pixels away from every spot instead
        diff = mean - _masked_background(mean, lit, int(np.ceil(3.0 * spot_sigma)), params.background_px / 3.0)
    cents, _ = _refine_centroids(diff, cents, fluxes)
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


def station_of_frames(rec) -> np.ndarray:
    """Station index of each frame of an LED-field recording.

    Uses the root attribute ``frames_per_station`` (real and simulated data),
    else the per-frame ``truth/station`` dataset, else one frame a station.

    Returns
    -------
    (T,) int
    """
    fps = rec.attrs.get("frames_per_station")
    if fps is not None:
        fps = int(fps)
        if fps < 1:
            raise input_error(rec.path, f"frames_per_station must be >= 1, got {fps}")
        return np.arange(rec.num_frames) // fps
    if rec.truth is not None and "station" in rec.truth:
        return np.asarray(rec.read("truth/station"), dtype=int).ravel()
    return np.arange(rec.num_frames)


def _bilinear(img: np.ndarray, uv: np.ndarray) -> float:
    h, w = img.shape
    u, v = float(uv[0]), float(uv[1])
    u0, v0 = int(np.floor(u)), int(np.floor(v))
    if u0 < 0 or v0 < 0 or u0 + 1 >= w or v0 + 1 >= h:
        return float("nan")
    a, b = u - u0, v - v0
    return float((1 - a) * (1 - b) * img[v0, u0] + a * (1 - b) * img[v0, u0 + 1]
                 + (1 - a) * b * img[v0 + 1, u0] + a * b * img[v0 + 1, u0 + 1])


def observations_from_recording(rec, board: LedBoard | None = None, params: TargetParams = TargetParams(),
                                with_ranges: bool = True):
    """Per-station LED observations (and ToF ranges at the centroids) of an LED-field recording.

    Parameters
    ----------
    rec : rimproc.io.Recording
        Intensity from ``/intensity``, else decoded from ``/raw`` (offset B).
    board : LedBoard, optional
    params : TargetParams
    with_ranges : bool
        Also sample the distance image (``/distance`` or decoded) bilinearly at
        each centroid, averaged over the station's frames.

    Returns
    -------
    observations : Observations
        Stations where the board was identified (not validated).
    skipped : list of str
        Names of stations where it was not.
    """
    from rimproc.calib.bundle.observations import Observations

    board = board or LedBoard.default()
    station = station_of_frames(rec)
    if station.shape[0] != rec.num_frames:
        raise input_error(rec.path, "truth/station does not have one entry a frame")
    if rec.intensity is None and rec.raw is None:
        raise input_error(rec.path, "has neither /intensity nor /raw: no image to find LEDs in")
    names, si, ti, uv, uv_sigma, rng, skipped = [], [], [], [], [], [], []
    stations = []
    for s in np.unique(station):
        inten, dist = _station_images(rec, np.flatnonzero(station == s), with_ranges)
        stations.append((f"station{int(s):03d}", np.nanmean(inten, axis=0), dist))
    # the LEDs are found on the images as recorded (the detection thresholds were set on them)
    # and measured on the flat-fielded ones
    gain = _flat_field(stations, params) if params.flat_field and params.refine else None
    found_at = []
    for name, mean, dist in stations:
        spots = find_station(mean, board, params)
        if spots is None:
            skipped.append(name)
            continue
        found_at.append((name, mean if gain is None else mean / gain, spots, dist))
    # one spot model for the recording: the optics are the same at every station
    model = choose_spot_model([f[2] for f in found_at], params) if found_at and params.refine else "centroid"
    for k, (name, mean, spots, dist) in enumerate(found_at):
        found, sigma = refine_station(mean, spots, model, params, with_sigma=True)
        names.append(name)
        for t, tid in enumerate(board.ids):
            si.append(k)
            ti.append(t)
            uv.append(found[tid])
            uv_sigma.append(sigma[tid])
            if with_ranges and dist is not None:
                rng.append(np.nanmean([_bilinear(d, found[tid]) for d in dist]))
    if not names:
        raise input_error(rec.path, "no LED board found in any station (no LEDs above threshold "
                                    "in the intensity image)")
    ranges = np.array(rng, dtype=float) if (with_ranges and len(rng) == len(uv)) else None
    uv_sigma = np.array(uv_sigma, dtype=float)
    obs = Observations((rec.width, rec.height), board.ids, np.array(board.points_m), tuple(names),
                       np.array(si, dtype=int), np.array(ti, dtype=int), np.array(uv, dtype=float), ranges,
                       uv_sigma if np.any(np.isfinite(uv_sigma)) else None)
    return obs, skipped


def _flat_field(stations, params: TargetParams) -> np.ndarray | None:
    """The camera's flat field from the stations' mean images (None with too few stations)."""
    from rimproc.calib.flatfield import estimate_flat_field

    lit, noise = [], []
    for _, mean, _ in stations:
        diff, sig = background_subtracted(mean, params)
        lit.append(diff > params.k_sigma * sig)
        noise.append(float(np.median(sig)))
    gain, _ = estimate_flat_field([m for _, m, _ in stations], lit, noise)
    return gain


def _station_images(rec, idx: np.ndarray, with_ranges: bool):
    """(intensity (F,H,W), distance (F,H,W) or None) of the frames ``idx``."""
    sl = slice(int(idx[0]), int(idx[-1]) + 1) if np.all(np.diff(idx) == 1) else idx
    dist = None
    if rec.intensity is not None:
        inten = np.asarray(rec.read("intensity", sl), dtype=float)
        if with_ranges and rec.distance is not None:
            dist = np.asarray(rec.read("distance", sl), dtype=float)
    if rec.intensity is None or (with_ranges and dist is None and rec.raw is not None):
        from rimproc.decode import DecodeParams, decode
        taps = rec.read("raw", sl)
        dec = decode(taps, DecodeParams(modulation_hz=rec.sensor.modulation_hz))
        if rec.intensity is None:
            inten = np.asarray(dec.offset, dtype=float)
        dist = np.asarray(dec.distance_m, dtype=float) if with_ranges else None
    return inten.reshape(-1, rec.height, rec.width), (None if dist is None else dist.reshape(-1, rec.height, rec.width))
