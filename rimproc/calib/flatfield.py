"""Flat field (per-pixel gain, PRNU) of a camera from the backgrounds of its own LED-field stations.

Every pixel's photo-response differs from its neighbours' by a fixed factor
(photo-response non-uniformity, about 1 % on the SR-2). The light of an LED
disc is weighed by those factors, so a disc's fitted centre moves with the
gain pattern under its rim. That error is fixed to the pixels, not random
from recording to recording, and it is the largest part of the disc fit's
error on sharp images (0.010 against 0.005 px RMS without PRNU, rendered
SR-2 field). The board and the room around the LEDs are smooth surfaces
lit by the camera: their images are a smooth function times the gain, and
every station moves them across the sensor. The gain of each pixel is
therefore the median, over the stations where it sees background, of the
image over its local median. With about thirty stations the estimate's
noise is a few hundredths of the PRNU itself.

References
----------
Luhmann, Robson, Kyle, Boehm: "Close-Range Photogrammetry and 3D Imaging",
sec. 3.5.6 (radiometric properties of image sensors, flat-field correction).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

__all__ = ["FlatFieldParams", "estimate_flat_field"]


@dataclass(frozen=True)
class FlatFieldParams:
    """Settings of :func:`estimate_flat_field`.

    Attributes
    ----------
    window_px : int
        Side of the median window that gives the smooth background [px].
    exclude_grow_px : int
        Pixels within this distance of a lit (LED) pixel are not background.
    min_stations : int
        A pixel seen as background in fewer stations keeps gain 1; a
        recording with fewer stations gets no flat field.
    min_level_sigma : float
        Background darker than this many times its own noise is not used
        (the ratio would be noise).
    """

    window_px: int = 7
    exclude_grow_px: int = 3
    min_stations: int = 5
    min_level_sigma: float = 20.0


def estimate_flat_field(images, lit_masks, noise, params: FlatFieldParams = FlatFieldParams()):
    """Per-pixel gain of the camera from station images of smooth backgrounds.

    Parameters
    ----------
    images : sequence of (H, W) float
        One mean image per station.
    lit_masks : sequence of (H, W) bool
        Each station's pixels above its LED threshold.
    noise : sequence of float
        Each image's noise level (standard deviation of a pixel).
    params : FlatFieldParams

    Returns
    -------
    gain : (H, W) float or None
        Relative gain, median 1 over the pixels it was estimated at (1
        elsewhere); divide images by it. None with fewer than
        ``min_stations`` images.
    stations : (H, W) int
        Stations each pixel's gain was estimated from.

    Notes
    -----
    ``g(p) = median_s I_s(p) / M_s(p)`` with ``M_s`` the ``window_px`` median
    of station s; pixels near LEDs, near the image border (the median window
    is clipped there) and under a dark background are left out. Edges of the
    scene (the board's rim, room corners) bias the ratio on the pixels next
    to them, but they move between stations and the median over stations
    discards them.
    """
    from scipy import ndimage

    images = [np.asarray(im, float) for im in images]
    if len(images) < params.min_stations:
        return None, np.zeros(images[0].shape if images else (0, 0), int)
    h, w = images[0].shape
    half = params.window_px // 2
    inner = np.zeros((h, w), bool)
    inner[half:h - half, half:w - half] = True
    ratios = np.full((len(images), h, w), np.nan)
    grow = np.ones((2 * params.exclude_grow_px + 1,) * 2, bool)
    for k, (im, lit, sig) in enumerate(zip(images, lit_masks, noise)):
        near_led = ndimage.binary_dilation(np.asarray(lit, bool), structure=grow)
        smooth = ndimage.median_filter(im, size=params.window_px, mode="nearest")
        use = inner & ~near_led & (smooth > params.min_level_sigma * max(float(sig), 1e-12))
        ratios[k][use] = im[use] / smooth[use]
    count = np.sum(np.isfinite(ratios), axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # pixels never seen as background: all-NaN
        g = np.nanmedian(ratios, axis=0)
    ok = count >= params.min_stations
    gain = np.ones((h, w))
    if ok.any():
        gain[ok] = g[ok] / np.median(g[ok])
    return gain, count
