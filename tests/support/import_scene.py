"""A small simulated depth recording (tilted plane + box, distorted lens) used by the importer tests.

The truth is ray-cast in closed form along rays undistorted by OpenCV (a peer
library, independent of rimproc.camera), so the importers' z-depth -> radial
conversion is checked against an outside reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from rimproc.model import Distortion, Intrinsics

W, H = 48, 36
INTR = Intrinsics(fx=40.0, fy=41.0, cx=23.3, cy=17.6)
DIST = Distortion(k1=-0.21, k2=0.045, p1=0.0012, p2=-0.0008, k3=-0.003)
DIST_RATIONAL = Distortion(k1=0.35, k2=0.11, p1=0.0007, p2=-0.0004, k3=0.002, k4=0.62, k5=0.21, k6=0.012)


@dataclass
class Scene:
    """A simulated sequence: radial distance truth, z-depth, amplitude and times."""

    intr: Intrinsics
    dist: Distortion
    distance_m: np.ndarray    # (T, H, W) radial, NaN = no return
    zdepth_m: np.ndarray      # (T, H, W) z along the optical axis, NaN = no return
    ray_z: np.ndarray         # (H, W) z component of each pixel's unit ray
    amplitude: np.ndarray     # (T, H, W) uint16
    time_s: np.ndarray        # (T,)


def opencv_rays(intr: Intrinsics, dist: Distortion, w: int = W, h: int = H) -> np.ndarray:
    """Unit rays (H, W, 3) through the pixel centres, undistorted by cv2.undistortPoints (iterated to convergence)."""
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    pts = np.stack([u.ravel(), v.ravel()], axis=-1)[:, None, :]
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    xy = cv2.undistortPoints(pts, intr.matrix(), dist.opencv(), None, None, None, crit)[:, 0, :]
    d = np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d.reshape(h, w, 3)


def ray_box(d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Distance along unit rays ``d`` (..., 3) from the origin to an axis-aligned box, inf if missed."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = lo / d
        t2 = hi / d
    tmin = np.nanmax(np.minimum(t1, t2), axis=-1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=-1)
    hit = (tmax >= tmin) & (tmin > 0)
    return np.where(hit, tmin, np.inf)


def make_scene(frames: int = 6, dist: Distortion = DIST, rng: np.random.Generator | None = None,
               t0_s: float = 1_700_000_000.25, rate_hz: float = 10.0, intr: Intrinsics = INTR,
               w: int = W, h: int = H) -> Scene:
    """Tilted wall plane behind a box sliding sideways; a few pixels with no return.

    Parameters
    ----------
    frames : int
    dist, intr : Distortion, Intrinsics
    w, h : int
        Image size [px].
    rng : numpy.random.Generator
        Draws the amplitude noise and the no-return pixels.
    """
    rng = rng or np.random.default_rng(7)
    d = opencv_rays(intr, dist, w, h)
    n = np.array([0.25, -0.15, 1.0])
    n /= np.linalg.norm(n)
    plane_c = 3.2                                   # n . x = c  [m]
    t_plane = plane_c / (d @ n)
    dist_m = np.empty((frames, h, w))
    for k in range(frames):
        lo = np.array([-0.6 + 0.08 * k, -0.3, 1.6])
        hi = lo + np.array([0.5, 0.55, 0.4])
        dist_m[k] = np.minimum(t_plane, ray_box(d, lo, hi))
    holes = rng.random(dist_m.shape) < 0.03
    dist_m[holes] = np.nan
    z = dist_m * d[..., 2]
    amp = np.clip(2000.0 / np.nan_to_num(dist_m, nan=10.0) ** 2 + rng.normal(0, 3, dist_m.shape), 0, 65535)
    t = t0_s + np.arange(frames) / rate_hz
    return Scene(intr, dist, dist_m, z, d[..., 2], amp.astype(np.uint16), t)
