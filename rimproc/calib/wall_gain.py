"""The amplitude gain (flat field) of a ToF camera over its pixels, measured on a flat wall.

The LED field estimates the pixels' response non-uniformity from its own
backgrounds (:mod:`rimproc.calib.flatfield`); a chessboard has no such
background, and its corners are pulled by the much larger smooth part of the
gain, which a wall measures.

A ToF camera lights its own scene, and the amplitude a pixel records is

    A = G(pixel) * rho * cos(incidence) / r^2,

where the gain ``G`` holds everything that belongs to the camera, not to the
scene: the emitter's cone, the lens' vignetting (cos^4 of the field angle) and
the pixels' response non-uniformity. On any plane of uniform reflectance
``rho`` the incidence angle follows from the range alone: the plane's
perpendicular distance ``d`` from the camera centre is the same for every
pixel and ``cos(incidence) = d / r``, so

    G(pixel) = A * r^3 / (rho * d)  ~  A * r^3

up to one constant (a wall at any orientation, filling the image).
:func:`gain_from_wall` returns ``G`` normalised to a median of 1. The range
``r`` is not the measured distance of each pixel, whose uncalibrated errors
reach centimetres and follow the amplitude (on the rendered SR-3000 wall
they made the gain 6 % wrong at the image corners), but the range to the
plane fitted to the measured points along the recording's nominal rays:
the plane averages those errors, and the rays need only be roughly right.

Why it matters for geometry: a corner detector on a self-lit board image
places each corner towards the brighter side, and the camera's gain falls
from the image centre (on the SR-3000 to about 0.4 at the corners), so the
corners of every station are pulled the same way and the focal lengths come
out short by about 0.1 %, 1.5 of their sigmas, with no trace in the sigmas.
Dividing the amplitude images by ``G`` removes that pull
(:func:`rimproc.calib.targets.chessboard.observations_from_amplitude`).
"""

from __future__ import annotations

import numpy as np

from rimproc.errors import input_error

__all__ = ["gain_from_wall", "MIN_VALID_FRACTION"]

#: A wall recording must give a finite amplitude and distance on at least this share of the pixels.
MIN_VALID_FRACTION = 0.5


def _mean_images(rec, batch: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Mean amplitude and mean distance [m] over a recording's frames (decoded from ``/raw`` if needed)."""
    from rimproc.decode import DecodeParams, decode

    sum_a = np.zeros((rec.height, rec.width))
    sum_r = np.zeros_like(sum_a)
    count = np.zeros_like(sum_a)
    decoded = rec.amplitude is not None and rec.distance is not None
    if not decoded and rec.raw is None:
        raise input_error(rec.path, "has neither /amplitude with /distance nor /raw: no wall to measure the "
                                    "flat field on")
    params = None if decoded else DecodeParams(modulation_hz=rec.sensor.modulation_hz)
    for start in range(0, rec.num_frames, batch):
        sl = slice(start, min(start + batch, rec.num_frames))
        if decoded:
            amp, dist = rec.read("amplitude", sl), rec.read("distance", sl)
        else:
            dec = decode(rec.read("raw", sl), params)
            amp, dist = dec.amplitude, dec.distance_m
        amp = np.asarray(amp, float).reshape(-1, rec.height, rec.width)
        dist = np.asarray(dist, float).reshape(-1, rec.height, rec.width)
        ok = np.isfinite(amp) & np.isfinite(dist) & (dist > 0)
        sum_a += np.where(ok, amp, 0.0).sum(axis=0)
        sum_r += np.where(ok, dist, 0.0).sum(axis=0)
        count += ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return sum_a / count, sum_r / count


def _plane_range(rays: np.ndarray, dist_m: np.ndarray, path) -> np.ndarray:
    """Range [m] along each ray to the plane fitted to the measured points (robust: two passes)."""
    ok = np.isfinite(dist_m) & (dist_m > 0)
    if ok.mean() < MIN_VALID_FRACTION:
        raise input_error(path, f"only {100 * ok.mean():.0f} % of the pixels give an amplitude and a distance: "
                                "not a wall filling the image")
    pts = rays[ok] * dist_m[ok][:, None]
    keep = np.ones(len(pts), bool)
    for _ in range(2):
        centre = pts[keep].mean(axis=0)
        normal = np.linalg.svd(pts[keep] - centre, full_matrices=False)[2][2]
        off = (pts - centre) @ normal
        mad = np.median(np.abs(off[keep] - np.median(off[keep])))
        keep = np.abs(off) <= max(4.0 * 1.4826 * mad, 1e-6)
    d_m = float(centre @ normal)
    with np.errstate(divide="ignore", invalid="ignore"):
        range_m = d_m / (rays @ normal)
    if not np.all(np.isfinite(range_m) & (range_m > 0)):
        raise input_error(path, "the plane fitted to its points does not lie in front of every pixel: "
                                "not a wall filling the image")
    return range_m


def gain_from_wall(recording) -> np.ndarray:
    """The camera's amplitude gain over its pixels, from a recording of a flat uniform wall.

    Parameters
    ----------
    recording : path-like or Recording
        Frames of one plane of uniform reflectance filling the image (the
        distance calibration's wall), with ``/amplitude`` and ``/distance``
        or ``/raw``. Frames are averaged.

    Returns
    -------
    (H, W) float
        ``G = A * r^3`` normalised to a median of 1 (see the module notes);
        1 where the wall gave no finite amplitude or distance.

    Raises
    ------
    InputError
        When fewer than ``MIN_VALID_FRACTION`` of the pixels see the wall, or
        the plane fitted to its points is not in front of every pixel.
    """
    from rimproc.io import as_recording

    from rimproc.camera import pixel_rays

    with as_recording(recording) as rec:
        amp, dist = _mean_images(rec)
        path = rec.path
        rays = pixel_rays(rec.width, rec.height, rec.sensor.intrinsics, rec.sensor.distortion)[:, :, 0, :]
    range_m = _plane_range(rays, dist, path)
    gain = amp * range_m ** 3          # NaN exactly where the wall gave no distance (checked above)
    ok = np.isfinite(gain) & (gain > 0)
    return np.where(ok, gain / np.median(gain[ok]), 1.0)
