"""Ground truth from a rendered frame: 2D boxes from the instance mask, visible fractions,
LED (target) projected centres, visibility and their emitter light on the pixels.

Pure array functions; the frame loop (:mod:`simbench.render`) calls them.
"""

from __future__ import annotations

import numpy as np

from rimproc.camera import pixel_to_normalized, project
from rimproc.model import Distortion, Intrinsics

__all__ = ["boxes_from_instance", "visible_fraction", "target_truth", "led_emitter_electrons"]


def boxes_from_instance(instance: np.ndarray, ids) -> tuple[np.ndarray, np.ndarray]:
    """Boxes of the pixels of each id in an instance mask.

    Parameters
    ----------
    instance : (H, W) int
        Instance mask (0 = background).
    ids : (N,) int
        Ids to box.

    Returns
    -------
    box_px : (N, 4) float
        ``u_min, v_min, u_max, v_max`` (inclusive pixel indices); NaN for an id without pixels.
    count : (N,) int
        Number of pixels of each id.
    """
    ids = np.asarray(ids, dtype=int).ravel()
    box = np.full((ids.size, 4), np.nan)
    count = np.zeros(ids.size, dtype=int)
    for n, i in enumerate(ids):
        v, u = np.nonzero(instance == i)
        count[n] = u.size
        if u.size:
            box[n] = (u.min(), v.min(), u.max(), v.max())
    return box, count


def visible_fraction(visible_px: np.ndarray, unoccluded_px: np.ndarray) -> np.ndarray:
    """Fraction of a body's pixels that are visible: ``visible / unoccluded`` (0 when out of view).

    Parameters
    ----------
    visible_px : (N,) int
        Pixels whose centre ray hits the body first (from the instance mask).
    unoccluded_px : (N,) int
        Pixels whose centre ray would hit the body with nothing else in the scene.
    """
    visible_px = np.asarray(visible_px, dtype=float)
    unoccluded_px = np.asarray(unoccluded_px, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.where(unoccluded_px > 0, visible_px / np.maximum(unoccluded_px, 1.0), 0.0)
    return np.clip(f, 0.0, 1.0)


def target_truth(points_world: np.ndarray, normals_world: np.ndarray, T_world_cam: np.ndarray,
                 intr: Intrinsics, dist: Distortion, width: int, height: int,
                 first_hit_m: np.ndarray | None = None, tol_m: float = 1e-3):
    """True projected centres and visibility of point targets (LEDs).

    Parameters
    ----------
    points_world : (K, 3) float
        Target centres, world frame [m].
    normals_world : (K, 3) float
        Directions the targets face (their emitting side).
    T_world_cam : (4, 4) float
        Camera pose.
    intr, dist : Intrinsics, Distortion
        True camera model.
    width, height : int
        Image size [px].
    first_hit_m : (K,) float, optional
        Range of the first surface along the ray from the camera to each target
        (NaN = nothing hit); a target further than that by more than ``tol_m``
        is occluded.

    Returns
    -------
    center_px : (K, 2) float
        ``(u, v)`` by :func:`rimproc.camera.project` (distortion included); NaN behind the camera.
    visible : (K,) bool
        In front of the camera, inside the image (pixel centres at integers, so
        ``-0.5 <= u < W - 0.5``), facing the camera and not occluded.
    """
    pts = np.asarray(points_world, dtype=float)
    R, c = T_world_cam[:3, :3], T_world_cam[:3, 3]
    p_cam = (pts - c) @ R  # R^T (p - c), shape (K, 3)
    front = p_cam[:, 2] > 1e-6
    center = np.full((pts.shape[0], 2), np.nan)
    if front.any():
        center[front] = project(p_cam[front], intr, dist)
    to_cam = c - pts
    range_m = np.linalg.norm(to_cam, axis=1)
    facing = np.einsum("kj,kj->k", to_cam, np.asarray(normals_world, dtype=float)) > 0
    inside = front & (center[:, 0] >= -0.5) & (center[:, 0] < width - 0.5) \
        & (center[:, 1] >= -0.5) & (center[:, 1] < height - 0.5)
    visible = inside & facing
    if first_hit_m is not None:
        hit = np.asarray(first_hit_m, dtype=float)
        visible &= ~(np.isfinite(hit) & (hit < range_m - tol_m))
    return center, visible


#: Sub-pixel samples a side of the first coverage pass (finds the disc's rim pixels).
_COARSE_SAMPLES = 4


def _disc_coverage(uu: np.ndarray, vv: np.ndarray, p_cam: np.ndarray, n_cam: np.ndarray, radius_m: float,
                   intr: Intrinsics, dist: Distortion, samples: int) -> np.ndarray:
    """Fraction of ``samples x samples`` sub-pixel rays of pixels (uu, vv) that hit a disc (camera frame)."""
    off = (np.arange(samples) + 0.5) / samples - 0.5
    su = uu[..., None, None] + off[None, :]
    sv = vv[..., None, None] + off[:, None]
    su, sv = np.broadcast_arrays(su, sv)
    xy = pixel_to_normalized(np.stack([su, sv], axis=-1), intr, dist)
    d = np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1)
    t = (n_cam @ p_cam) / (d @ n_cam)  # ray-plane intersection, camera at the origin
    hit = d * t[..., None]
    inside = (t > 0) & (np.linalg.norm(hit - p_cam, axis=-1) <= radius_m)
    return inside.mean(axis=(-2, -1))


def led_emitter_electrons(points_world: np.ndarray, normals_world: np.ndarray, visible: np.ndarray,
                          T_world_cam: np.ndarray, intr: Intrinsics, dist: Distortion, width: int,
                          height: int, radius_m: float, total_e, samples: int = 8) -> np.ndarray:
    """Unmodulated electrons that self-luminous LED discs add to the pixels they cover.

    Parameters
    ----------
    points_world, normals_world : (K, 3) float
        LED disc centres and the directions they face (board normal).
    visible : (K,) bool
        Which LEDs the camera sees (only these add light).
    T_world_cam : (4, 4) float
    intr, dist : Intrinsics, Distortion
    width, height : int
    radius_m : float
        Disc radius [m].
    total_e : callable
        ``total_e(cos_emission, distance_m) -> electrons per tap`` of one whole LED
        (e.g. :func:`simbench.sensor.point_source_electrons` of its radiant intensity).
    samples : int
        Sub-pixel samples a side for the coverage (``samples**2`` a pixel).

    Returns
    -------
    (H, W) float
        Extra electrons per tap [e-] for ``PixelSamples.emitter_e``.

    Notes
    -----
    A disc of uniform radiance spreads its flux over its image in proportion
    to the area covered: pixel i gets ``total * c_i / sum_j c_j`` with c_i the
    fraction of pixel i the disc covers. Coverage is the fraction of
    ``samples x samples`` sub-pixel rays (through the lens distortion) that
    hit the disc (``4 x 4`` first, to find the pixels the rim crosses; only
    those get ``samples x samples``); the sum runs over the whole image of
    the disc, also outside the sensor, so an LED at the border loses the
    light that falls off it.
    """
    out = np.zeros((height, width))
    R, c = T_world_cam[:3, :3], T_world_cam[:3, 3]
    for p, n, vis in zip(np.asarray(points_world, float), np.asarray(normals_world, float), visible):
        if not vis:
            continue
        p_cam = R.T @ (p - c)
        n_cam = R.T @ n
        u0, v0 = project(p_cam, intr, dist)
        r_px = max(intr.fx, intr.fy) * radius_m / p_cam[2] * 1.5 + 1.5
        u_lo, u_hi = int(np.floor(u0 - r_px)), int(np.ceil(u0 + r_px))
        v_lo, v_hi = int(np.floor(v0 - r_px)), int(np.ceil(v0 + r_px))
        vv, uu = np.mgrid[v_lo:v_hi + 1, u_lo:u_hi + 1]
        coverage = _disc_coverage(uu, vv, p_cam, n_cam, radius_m, intr, dist, _COARSE_SAMPLES)
        # the rim: pixels the disc covers in part, and their neighbours (a disc can clip a
        # corner between the coarse samples); only these need the fine sampling
        part = (coverage > 0) & (coverage < 1)
        rim = part.copy()
        rim[1:] |= part[:-1]
        rim[:-1] |= part[1:]
        rim[:, 1:] |= rim[:, :-1].copy()
        rim[:, :-1] |= rim[:, 1:].copy()
        if not (coverage > 0).any():  # smaller than the coarse sample spacing
            rim[:] = True
        if samples > _COARSE_SAMPLES and rim.any():
            coverage[rim] = _disc_coverage(uu[rim], vv[rim], p_cam, n_cam, radius_m, intr, dist, samples)
        total_cov = coverage.sum()
        if total_cov <= 0:
            continue
        dist_m = float(np.linalg.norm(p_cam))
        cos_e = float(-(n_cam @ p_cam) / dist_m)
        e = float(total_e(max(cos_e, 0.0), dist_m)) * coverage / total_cov
        keep = (uu >= 0) & (uu < width) & (vv >= 0) & (vv < height)
        np.add.at(out, (vv[keep], uu[keep]), e[keep])
    return out


#: Points standing for an LED's emitting disc in :func:`led_spots_through_lens`.
LED_DISC_POINTS = 32


def led_spots_through_lens(points_world: np.ndarray, normals_world: np.ndarray, visible: np.ndarray,
                           T_world_cam: np.ndarray, intr: Intrinsics, dist: Distortion, width: int, height: int,
                           radius_m: float, total_e, optics, sensor) -> np.ndarray:
    """Unmodulated electrons of LED discs imaged through the lens' PSF onto the pixels' sensitive areas.

    Parameters
    ----------
    points_world, normals_world, visible, T_world_cam, intr, dist, width, height, radius_m, total_e
        As :func:`led_emitter_electrons`.
    optics : simbench.optics.LensOptics
        Switches: ``psf`` (defocus at each LED's depth, diffraction, aberrations), ``fill_factor``.
    sensor : simbench.sensor.SensorModel
        Lens (focal length, f-number), wavelength, pixel pitch and fill factor.

    Returns
    -------
    (H, W) float
        Extra electrons per tap [e-] for ``PixelSamples.emitter_e``.

    Notes
    -----
    The disc's :data:`LED_DISC_POINTS` equal-area points (on the board, so
    foreshortened by the view) are projected through the true camera
    (distortion included) and each blurred by the PSF
    (:func:`simbench.optics.point_source_image`).
    """
    from simbench import optics as opt

    out = np.zeros((height, width))
    R, c = T_world_cam[:3, :3], T_world_cam[:3, 3]
    disc = opt.disc_points(LED_DISC_POINTS) * float(radius_m)
    sigma = opt.psf_sigma_px(optics, sensor) if optics.psf else 0.0
    ff = float(sensor.fill_factor) if optics.fill_factor else 1.0
    for p, n, vis in zip(np.asarray(points_world, float), np.asarray(normals_world, float), visible):
        if not vis:
            continue
        n = n / np.linalg.norm(n)
        a = np.cross(n, [0.0, 0.0, 1.0] if abs(n[2]) < 0.9 else [1.0, 0.0, 0.0])
        a /= np.linalg.norm(a)
        b = np.cross(n, a)
        pts_w = p + disc[:, :1] * a + disc[:, 1:] * b
        p_cam = (pts_w - c) @ R
        centre_cam = R.T @ (p - c)
        uv = project(p_cam, intr, dist)
        d_m = float(np.linalg.norm(centre_cam))
        cos_e = float(-(R @ centre_cam) @ n / d_m)
        blur_px = 0.0
        if optics.psf:
            blur_px = float(opt.defocus_diameter_m(centre_cam[2], optics.focus_distance_m, sensor.focal_length_m,
                                                   sensor.f_number)) / sensor.pixel_pitch_m
        out += opt.point_source_image(uv, float(total_e(max(cos_e, 0.0), d_m)), width, height, blur_px, sigma, ff)
    return out
