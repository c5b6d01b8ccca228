"""The tracker's pixel quantities scaled to the camera's angular resolution.

The tracker's parameters in pixels were chosen for a camera of ``reference_fx_px`` (the
SR-3000's 200 px focal length: 176 x 144 pixels over 47 x 39 degrees). Two kinds are told apart:

* sizes of what a person is and does (the smallest cluster, the gap between a head and a body
  that still joins them, the gap that shows two people apart, the bands looked at below and
  beside a box, the particles' position noise and start margin): a person covers the same angle
  on any camera, so on one of focal length ``fx`` a length scales by ``s = fx / reference_fx_px``
  and an area by ``s**2``;
* sizes of the noise (the median filter, the opening, the smallest part): range noise is
  independent from pixel to pixel, so its specks have the same size in pixels on any camera,
  and these stay as given.

``s`` is rounded to a multiple of 0.25, so one camera keeps its parameters whether its nominal
or its calibrated focal length is given (the SR-3000: 200 and 201.4 px), and is never below 1:
on a camera coarser than the reference the smallest cluster stays above
the noise specks it has to reject (measured on 88 x 72 renders of the people scenes, 3 seeds:
scaling down lost MOTA on four of the five scenes). Quantities in metres, seconds and fractions do not
change.
"""

from __future__ import annotations

import dataclasses
import math

from rimproc.track.params import TrackerParams

__all__ = ["pixel_scale", "scaled_to_camera"]


def pixel_scale(params: TrackerParams, fx_px: float) -> float:
    """``fx_px / params.reference_fx_px`` rounded to a multiple of 0.25 and at least 1 (1 when the
    parameters are not to be scaled)."""
    if params.reference_fx_px is None:
        return 1.0
    if not (math.isfinite(fx_px) and fx_px > 0):
        raise ValueError(f"focal length must be a positive number of pixels, got {fx_px!r}")
    return max(1.0, math.floor(4.0 * float(fx_px) / float(params.reference_fx_px) + 0.5) / 4.0)


def _length(value: int, s: float, least: int = 1) -> int:
    return max(least, int(math.floor(value * s + 0.5)))


def scaled_to_camera(params: TrackerParams, fx_px: float) -> TrackerParams:
    """``params`` with its pixel quantities scaled to a camera of focal length ``fx_px``.

    Parameters
    ----------
    params : TrackerParams
    fx_px : float
        The camera's horizontal focal length [px].

    Returns
    -------
    TrackerParams
        ``clusters.min_pixels`` times ``s**2``; ``clusters.merge_gap_px``, ``apart_px`` and
        ``band_px`` times ``s`` (rounded, at least 1); the particles' position, velocity and
        acceleration noise and their start margin times ``s``; ``reference_fx_px`` set to
        ``fx_px`` (scaling again changes nothing). Unchanged when ``s`` is 1.
    """
    s = pixel_scale(params, fx_px)
    if s == 1.0:
        return params
    cl = params.clusters
    clusters = dataclasses.replace(cl, min_pixels=_length(cl.min_pixels, s * s),
                                   merge_gap_px=_length(cl.merge_gap_px, s))
    c = params.condensation
    n = c.noise
    noise = dataclasses.replace(n, x_px=n.x_px * s, y_px=n.y_px * s, vx_px_s=n.vx_px_s * s,
                                vy_px_s=n.vy_px_s * s, ax_px_s2=n.ax_px_s2 * s, ay_px_s2=n.ay_px_s2 * s)
    condensation = dataclasses.replace(c, noise=noise, init_margin_px=c.init_margin_px * s)
    return dataclasses.replace(
        params, clusters=clusters, condensation=condensation,
        apart_px=None if params.apart_px is None else params.apart_px * s,
        band_px=_length(params.band_px, s), reference_fx_px=float(fx_px))
