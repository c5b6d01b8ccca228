"""Camera geometry: projection with Brown-Conrady distortion, undistortion, pixel rays,
z-depth <-> radial distance.

Frames: camera x right, y down, z forward (OpenCV). Pixels (u, v) = (column,
row) with centres at integers. All functions broadcast over leading axes.
"""

from __future__ import annotations

import numpy as np

from rimproc.model import Distortion, Intrinsics

__all__ = ["distort", "undistort", "project", "pixel_grid", "pixel_rays",
           "zdepth_to_radial", "radial_to_zdepth", "pixel_to_normalized"]


def distort(xy: np.ndarray, dist: Distortion) -> np.ndarray:
    """Apply lens distortion to normalised image coordinates.

    Parameters
    ----------
    xy : (..., 2) float
        Undistorted normalised coordinates (x/z, y/z).
    dist : Distortion

    Returns
    -------
    (..., 2) float
        Distorted normalised coordinates, OpenCV's model:
        ``x_d = x*radial + 2*p1*x*y + p2*(r^2 + 2*x^2)``,
        ``y_d = y*radial + p1*(r^2 + 2*y^2) + 2*p2*x*y``, with
        ``radial = (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)``.
    """
    xy = np.asarray(xy, dtype=float)
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (dist.k1 + r2 * (dist.k2 + r2 * dist.k3))
    if dist.is_rational:
        radial = radial / (1.0 + r2 * (dist.k4 + r2 * (dist.k5 + r2 * dist.k6)))
    xd = x * radial + 2.0 * dist.p1 * x * y + dist.p2 * (r2 + 2.0 * x * x)
    yd = y * radial + dist.p1 * (r2 + 2.0 * y * y) + 2.0 * dist.p2 * x * y
    return np.stack([xd, yd], axis=-1)


def undistort(xy_d: np.ndarray, dist: Distortion, iterations: int = 40, tol: float = 1e-14) -> np.ndarray:
    """Invert :func:`distort` by Newton iterations (numerical 2x2 Jacobian).

    Parameters
    ----------
    xy_d : (..., 2) float
        Distorted normalised coordinates.
    dist : Distortion
    iterations : int
        Maximum Newton steps; convergence is quadratic for ordinary lenses.
    tol : float
        Stop when the largest residual is below this (normalised units).

    Returns
    -------
    (..., 2) float
        Undistorted normalised coordinates ``xy`` with ``distort(xy) == xy_d``.
    """
    xy_d = np.asarray(xy_d, dtype=float)
    if dist.is_zero:
        return xy_d.copy()
    xy = xy_d.copy()
    h = 1e-7
    for _ in range(iterations):
        f = distort(xy, dist) - xy_d
        if np.nanmax(np.abs(f), initial=0.0) < tol:
            break
        jx = (distort(xy + [h, 0.0], dist) - distort(xy - [h, 0.0], dist)) / (2 * h)
        jy = (distort(xy + [0.0, h], dist) - distort(xy - [0.0, h], dist)) / (2 * h)
        a, c = jx[..., 0], jx[..., 1]  # d(xd, yd)/dx
        b, d = jy[..., 0], jy[..., 1]  # d(xd, yd)/dy
        det = a * d - b * c
        dx = (d * f[..., 0] - b * f[..., 1]) / det
        dy = (-c * f[..., 0] + a * f[..., 1]) / det
        xy = xy - np.stack([dx, dy], axis=-1)
    return xy


def project(points_cam: np.ndarray, intr: Intrinsics, dist: Distortion = Distortion()) -> np.ndarray:
    """Project camera-frame points to pixels.

    Parameters
    ----------
    points_cam : (..., 3) float
        Points in the camera frame [m]; z must be positive.
    intr, dist : Intrinsics, Distortion

    Returns
    -------
    (..., 2) float
        Pixel coordinates (u, v), distortion included.
    """
    p = np.asarray(points_cam, dtype=float)
    xy = p[..., :2] / p[..., 2:3]
    xd = distort(xy, dist)
    u = intr.fx * xd[..., 0] + intr.skew * xd[..., 1] + intr.cx
    v = intr.fy * xd[..., 1] + intr.cy
    return np.stack([u, v], axis=-1)


def pixel_to_normalized(uv: np.ndarray, intr: Intrinsics, dist: Distortion = Distortion()) -> np.ndarray:
    """Undistorted normalised coordinates (x/z, y/z) of pixels (u, v), shape (..., 2)."""
    uv = np.asarray(uv, dtype=float)
    yd = (uv[..., 1] - intr.cy) / intr.fy
    xd = (uv[..., 0] - intr.cx - intr.skew * yd) / intr.fx
    return undistort(np.stack([xd, yd], axis=-1), dist)


def pixel_grid(width: int, height: int, subsamples: int = 1) -> np.ndarray:
    """Pixel coordinates of every pixel, or of a k x k grid of sub-samples in each.

    Returns
    -------
    (H, W, k*k, 2) float
        (u, v); sub-sample offsets are ``(i + 0.5)/k - 0.5`` for i in 0..k-1, so
        k = 1 gives the pixel centres.
    """
    k = int(subsamples)
    off = (np.arange(k) + 0.5) / k - 0.5
    du, dv = np.meshgrid(off, off)  # (k, k)
    v, u = np.mgrid[0:height, 0:width].astype(float)
    uu = u[:, :, None] + du.ravel()[None, None, :]
    vv = v[:, :, None] + dv.ravel()[None, None, :]
    return np.stack([uu, vv], axis=-1)


def pixel_rays(width: int, height: int, intr: Intrinsics, dist: Distortion = Distortion(),
               subsamples: int = 1) -> np.ndarray:
    """Unit ray directions in the camera frame through every (sub-)pixel.

    Each distorted pixel position is undistorted first, so a ray cast along the
    returned direction hits the point that the distorted lens images there.

    Returns
    -------
    (H, W, k*k, 3) float
        Unit vectors (z > 0).
    """
    xy = pixel_to_normalized(pixel_grid(width, height, subsamples), intr, dist)
    d = np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _ray_z_component(width: int, height: int, intr: Intrinsics, dist: Distortion) -> np.ndarray:
    return pixel_rays(width, height, intr, dist)[:, :, 0, 2]


def zdepth_to_radial(depth_m: np.ndarray, intr: Intrinsics, dist: Distortion = Distortion()) -> np.ndarray:
    """Convert z-depth images (..., H, W) [m] to radial distance along each pixel's ray [m]."""
    depth_m = np.asarray(depth_m)
    h, w = depth_m.shape[-2:]
    cz = _ray_z_component(w, h, intr, dist)
    return (depth_m / cz).astype(depth_m.dtype if depth_m.dtype.kind == "f" else np.float64)


def radial_to_zdepth(distance_m: np.ndarray, intr: Intrinsics, dist: Distortion = Distortion()) -> np.ndarray:
    """Convert radial distance images (..., H, W) [m] to z-depth [m]."""
    distance_m = np.asarray(distance_m)
    h, w = distance_m.shape[-2:]
    cz = _ray_z_component(w, h, intr, dist)
    return (distance_m * cz).astype(distance_m.dtype if distance_m.dtype.kind == "f" else np.float64)
