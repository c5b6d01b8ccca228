"""The lens and the pixel aperture: point-spread function, fill factor and blooming, as functions of images.

Pure array functions, each one effect with its own switch in :class:`LensOptics`:

* :func:`defocus_diameter_m`, :func:`diffraction_sigma_m` -- the blur of a
  fixed-focus thin lens at an object distance and the diffraction core at the
  lens' f-number;
* :func:`point_source_image` -- the charge a small emitting disc (an LED)
  leaves on the pixels: its points through the PSF (defocus pillbox,
  diffraction and aberration Gaussian) integrated over each pixel's
  light-sensitive square only (the fill factor);
* :func:`image_kernel` and :func:`apply_psf` -- the same lens as a
  convolution kernel on the pixel grid for extended scenes;
* :func:`bloom` -- charge above the full well spills into the neighbours.

A wider halo (stray light, scattering) composes with these: it is one more
kernel convolved with :func:`image_kernel`'s, or one more Gaussian term.

References
----------
Hecht, *Optics* (thin lens, depth of field: blur circle); Zhang, Zerubia,
Olivo-Marin, "Gaussian approximations of fluorescence microscope point-spread
function models", Appl. Opt. 46 (2007) (sigma = 0.42 lambda N of the Airy
core); Janesick, *Scientific Charge-Coupled Devices* (2001), ch. 5 (full well,
blooming).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["LensOptics", "defocus_diameter_m", "diffraction_sigma_m", "psf_sigma_px", "disc_points",
           "point_source_image", "image_kernel", "apply_psf", "bloom"]


@dataclass(frozen=True)
class LensOptics:
    """Switches and parameters of the optics between the scene's light and the pixels.

    The lens' focal length, f-number, wavelength, pixel pitch and fill factor
    are the sensor preset's (:class:`simbench.sensor.SensorModel`); these are
    what the preset does not hold.

    Attributes
    ----------
    psf : bool
        Blur the image by the lens' point-spread function (defocus of the
        fixed-focus lens at the object's distance, diffraction at the
        preset's f-number, residual aberrations). Off: a perfect pinhole image.
    focus_distance_m : float
        Object distance the fixed-focus lens is sharp at [m].
    aberration_sigma_px : float
        Standard deviation of the lens' residual aberrations, a Gaussian added
        to the diffraction core [px] (an assumption per lens; 0 = a perfect lens).
    fill_factor : bool
        Collect light on each pixel's light-sensitive square only (side
        ``sqrt(fill_factor)`` pitches, centred), the rest falls on the dead
        area. Off: the whole pixel collects (the preset's radiometry keeps its
        fill factor either way: only the light's distribution changes).
    blooming : bool
        Charge above the full well spills into the neighbouring pixels
        (:func:`bloom`); off: it is lost (the plain full-well clip).
    blooming_column_fraction : float
        Share of the spilled charge that goes to the two neighbours in the
        same column (the rest to the row neighbours): 0.5 isotropic, 1 along
        the columns only (a CCD's transfer direction).
    """

    psf: bool = True
    focus_distance_m: float = 1.5
    aberration_sigma_px: float = 0.0
    fill_factor: bool = True
    blooming: bool = True
    blooming_column_fraction: float = 0.5


def defocus_diameter_m(object_distance_m, focus_distance_m: float, focal_length_m: float,
                       f_number: float) -> np.ndarray:
    """Diameter of the blur circle of a thin lens on its sensor [m].

    Parameters
    ----------
    object_distance_m : float array
        Distance of the object from the lens [m].
    focus_distance_m : float
        Distance the lens is focused at [m] (> focal length).
    focal_length_m, f_number : float
        Lens focal length f [m] and f-number N (aperture diameter A = f / N).

    Returns
    -------
    float array
        ``c = A * f / (s_f - f) * |s - s_f| / s`` [m].

    Notes
    -----
    The sensor sits at the image distance of ``s_f``, v_f = f s_f / (s_f - f);
    an object at s images at v = f s / (s - f), and the cone of the aperture A
    cut at v_f has diameter A |v - v_f| / v, which simplifies to the formula.
    """
    s = np.asarray(object_distance_m, dtype=float)
    f = float(focal_length_m)
    aperture_m = f / float(f_number)
    return aperture_m * f / (float(focus_distance_m) - f) * np.abs(s - focus_distance_m) / s


def diffraction_sigma_m(wavelength_m: float, f_number: float) -> float:
    """Standard deviation of the Gaussian closest to the Airy pattern's core [m]: 0.42 lambda N (Zhang 2007)."""
    return 0.42 * float(wavelength_m) * float(f_number)


def psf_sigma_px(optics: LensOptics, sensor) -> float:
    """Gaussian part of the PSF [px]: diffraction and aberrations in quadrature."""
    diff_px = diffraction_sigma_m(sensor.wavelength_m, sensor.f_number) / sensor.pixel_pitch_m
    return float(math.hypot(diff_px, optics.aberration_sigma_px))


def disc_points(n: int) -> np.ndarray:
    """At least ``n`` points spread evenly over the unit disc, (8 ceil(n / 8), 2), symmetric as a square.

    A sunflower spiral of ``ceil(n / 8)`` points taken through the eight
    symmetries of the square (rotations by 90 degrees, mirror): each point
    stands for an equal area, so their mean of a smooth function is its mean
    over the disc, their centroid is exactly the centre and a spot made of
    them is as symmetric as the pixel grid.
    """
    m = max(int(math.ceil(int(n) / 8)), 1)
    k = np.arange(m) + 0.5
    r = np.sqrt(k / m)
    a = k * math.pi * (3.0 - math.sqrt(5.0))
    x, y = r * np.cos(a), r * np.sin(a)
    sets = [(x, y), (-y, x), (-x, -y), (y, -x)]
    sets += [(u, -v) for u, v in sets]
    return np.concatenate([np.stack(s, axis=1) for s in sets])


def _phi(x: np.ndarray) -> np.ndarray:
    from scipy.special import ndtr

    return ndtr(x)


def _box_weights(centres: np.ndarray, lo: int, count: int, half_side: float, sigma: float) -> np.ndarray:
    """(P, count) fraction of a Gaussian (sigma) about each centre that falls on [i - half, i + half]."""
    i = np.arange(lo, lo + count, dtype=float)
    d = i[None, :] - centres[:, None]
    if sigma <= 0:
        return ((d + half_side > 0) & (d - half_side <= 0)).astype(float)
    return _phi((d + half_side) / sigma) - _phi((d - half_side) / sigma)


def point_source_image(points_px: np.ndarray, total_e: float, width: int, height: int,
                       defocus_diameter_px: float = 0.0, sigma_px: float = 0.0,
                       fill_factor: float = 1.0, defocus_points: int | None = None) -> np.ndarray:
    """Charge a small emitter leaves on the pixels through the PSF and the pixels' sensitive areas.

    Parameters
    ----------
    points_px : (P, 2) float
        Image points (u, v) [px] of equal-area pieces of the emitter (its
        surface's points projected through the camera); one point for a
        point source.
    total_e : float
        Charge of the whole emitter had every pixel been sensitive all over
        [e-] (the preset's radiometry, fill factor included, gives this).
    width, height : int
        Image size [px].
    defocus_diameter_px : float
        Blur-circle diameter [px] (a uniform disc, :func:`defocus_diameter_m`).
    sigma_px : float
        Gaussian part of the PSF [px] (:func:`psf_sigma_px`).
    fill_factor : float
        Light-sensitive fraction of the pixel area, a centred square of side
        ``sqrt(fill_factor)`` [px]; 1 = the whole pixel.
    defocus_points : int, optional
        Points standing for the blur circle; default enough for the circle's
        pieces to lie within ``sigma_px / 2`` of each other (64 to 2048).

    Returns
    -------
    (H, W) float
        Charge a pixel [e-]: ``total_e / fill_factor`` times the fraction of
        the emitter's light that falls on the pixel's sensitive square.

    Notes
    -----
    The PSF is the blur circle convolved with the Gaussian; each emitter
    point is replaced by the blur circle's points, and each of these by the
    Gaussian, whose share on a square is a product of two normal-CDF
    differences (exact, no sampling). A pixel collects what falls on its
    sensitive area, ``1 / fill_factor`` times, so that an image wide
    compared with a pixel keeps its total: the dead area's loss is already in
    the preset's radiometry (``fill_factor`` in
    :attr:`SensorModel.electrons_per_w_m2`). Light falling outside the image
    is lost.
    """
    pts = np.asarray(points_px, dtype=float).reshape(-1, 2)
    r_d = 0.5 * float(defocus_diameter_px)
    sigma = float(sigma_px)
    if r_d > 0:
        if defocus_points is None:
            spacing = max(0.5 * sigma, 0.05)
            defocus_points = int(np.clip(math.ceil(math.pi * (r_d / spacing) ** 2), 64, 2048))
        pts = (pts[:, None, :] + r_d * disc_points(defocus_points)[None]).reshape(-1, 2)
    half = 0.5 * math.sqrt(float(fill_factor))
    reach = r_d + 5.0 * sigma + 1.0
    u_lo = max(int(math.floor(pts[:, 0].min() - reach)), 0)
    u_hi = min(int(math.ceil(pts[:, 0].max() + reach)), width - 1)
    v_lo = max(int(math.floor(pts[:, 1].min() - reach)), 0)
    v_hi = min(int(math.ceil(pts[:, 1].max() + reach)), height - 1)
    out = np.zeros((height, width))
    if u_hi < u_lo or v_hi < v_lo:
        return out
    wu = _box_weights(pts[:, 0], u_lo, u_hi - u_lo + 1, half, sigma)   # (P, nu)
    wv = _box_weights(pts[:, 1], v_lo, v_hi - v_lo + 1, half, sigma)   # (P, nv)
    out[v_lo:v_hi + 1, u_lo:u_hi + 1] = wv.T @ wu * (float(total_e) / (pts.shape[0] * float(fill_factor)))
    return out


def image_kernel(defocus_diameter_px: float, sigma_px: float, fill_factor: float = 1.0,
                 sources_per_side: int = 4) -> np.ndarray:
    """The lens and the pixel aperture as a convolution kernel on the pixel grid (extended scenes).

    Parameters
    ----------
    defocus_diameter_px, sigma_px, fill_factor
        As :func:`point_source_image`.
    sources_per_side : int
        Point sources a side spread uniformly over a pixel: the scene's light
        on a pixel's footprint comes from all over it.

    Returns
    -------
    (2R + 1, 2R + 1) float
        Share of a pixel's light that ends on each neighbour (centre = itself);
        sums to 1.
    """
    r = int(math.ceil(0.5 * defocus_diameter_px + 5.0 * sigma_px + 1.0))
    n = int(sources_per_side)
    off = (np.arange(n) + 0.5) / n - 0.5
    src = np.stack(np.meshgrid(off + r, off + r), axis=-1).reshape(-1, 1, 2)
    size = 2 * r + 1
    k = sum(point_source_image(s, 1.0, size, size, defocus_diameter_px, sigma_px, fill_factor) for s in src)
    return k / k.sum()


def apply_psf(image: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """Convolve images [..., H, W] by a pixel-grid kernel; the border repeats its edge pixels.

    Parameters
    ----------
    image : (..., H, W) float
    kernel : (k, k) float
        From :func:`image_kernel` (or it convolved with another lens term).
    """
    from scipy import ndimage

    img = np.asarray(image, dtype=float)
    if kernel.shape == (1, 1):
        return img * float(kernel[0, 0])
    k = kernel.reshape((1,) * (img.ndim - 2) + kernel.shape)
    return ndimage.convolve(img, k, mode="nearest")


def bloom(charge_e: np.ndarray, full_well_e: float, column_fraction: float = 0.5,
          max_iterations: int = 10000) -> np.ndarray:
    """Charge above the full well spilled into the neighbours until no pixel holds more.

    Parameters
    ----------
    charge_e : (..., H, W) float
        Collected charge [e-] (one image per tap).
    full_well_e : float
        Charge a pixel holds [e-].
    column_fraction : float
        Share of each pixel's excess that goes to its two column neighbours
        (above, below), the rest to its two row neighbours (left, right).
    max_iterations : int
        Bound on the spilling rounds (each moves the excess one pixel on).

    Returns
    -------
    (..., H, W) float
        Charge after blooming: at most ``full_well_e`` everywhere; the sum is
        kept except for what spills off the image's border.

    Notes
    -----
    Each round clips every pixel at the full well and hands its excess in
    equal halves to the two neighbours along each axis (shares
    ``column_fraction / 2`` and ``(1 - column_fraction) / 2``); a neighbour
    that fills in turn passes it on in the next round, so a saturated spot
    grows a plateau ("blooming", Janesick 2001, sec. 5.3). What goes past the
    border is lost, as into the sensor's edge drain.
    """
    e = np.array(charge_e, dtype=float, copy=True)
    fw = float(full_well_e)
    cf = float(column_fraction)
    for _ in range(int(max_iterations)):
        excess = e - fw
        np.maximum(excess, 0.0, out=excess)
        if not excess.any():
            break
        e -= excess
        col, row = 0.5 * cf * excess, 0.5 * (1.0 - cf) * excess
        e[..., 1:, :] += col[..., :-1, :]
        e[..., :-1, :] += col[..., 1:, :]
        e[..., :, 1:] += row[..., :, :-1]
        e[..., :, :-1] += row[..., :, 1:]
    return np.minimum(e, fw)
