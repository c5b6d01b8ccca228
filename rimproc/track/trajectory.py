"""Image box + range -> 3D point in the camera frame (intrinsics, undistortion) -> world frame.

References
----------
Seed paper, section 4.3.4 (the 3D trajectory of the tracked person).
"""

from __future__ import annotations

import numpy as np

from rimproc.camera import pixel_to_normalized
from rimproc.model import Distortion, Intrinsics

__all__ = ["pixel_to_camera", "camera_to_world", "box_position_cam", "body_centre_world", "smooth_trajectory"]


def pixel_to_camera(uv_px: np.ndarray, distance_m: np.ndarray, intr: Intrinsics,
                    dist: Distortion = Distortion()) -> np.ndarray:
    """Points in the camera frame at radial distance along the rays of pixels.

    Parameters
    ----------
    uv_px : (..., 2) float
        Pixel positions (u, v) [px] (distorted, as observed).
    distance_m : (...) float
        Radial distance along each ray [m].
    intr, dist : Intrinsics, Distortion

    Returns
    -------
    (..., 3) float
        ``p_cam = distance * (x, y, 1) / |(x, y, 1)|`` with (x, y) the
        undistorted normalised coordinates.
    """
    xy = pixel_to_normalized(np.asarray(uv_px, float), intr, dist)
    ray = np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1)
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    return ray * np.asarray(distance_m, float)[..., None]


def camera_to_world(points_cam: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
    """``x_world = R x_cam + t`` for points (..., 3) and a 4x4 pose T_world_cam."""
    p = np.asarray(points_cam, float)
    return p @ T_world_cam[:3, :3].T + T_world_cam[:3, 3]


def box_position_cam(distance_m: np.ndarray, foreground: np.ndarray, box_px, intr: Intrinsics,
                     dist: Distortion = Distortion(), body_depth_m: float = 0.12) -> np.ndarray | None:
    """Body centre of a person in the camera frame from the box centre and the person's range.

    Parameters
    ----------
    distance_m : (H, W) float
        Range image [m].
    foreground : (H, W) bool
        Pixels that belong to the person (non-background, not claimed by others).
    box_px : (4,) float
        u_min, v_min, u_max, v_max [px].
    intr, dist : Intrinsics, Distortion
    body_depth_m : float
        Distance from the visible surface to the body centre along the ray
        [m] (half a torso's depth).

    Returns
    -------
    (3,) float or None
        The point on the ray through the box centre at the median range of
        the foreground pixels in the box plus ``body_depth_m``; None when the
        box holds no foreground pixel.
    """
    h, w = distance_m.shape
    u0, v0 = max(int(np.ceil(box_px[0])), 0), max(int(np.ceil(box_px[1])), 0)
    u1, v1 = min(int(np.floor(box_px[2])), w - 1), min(int(np.floor(box_px[3])), h - 1)
    if u1 < u0 or v1 < v0:
        return None
    patch = distance_m[v0:v1 + 1, u0:u1 + 1]
    sel = foreground[v0:v1 + 1, u0:u1 + 1] & np.isfinite(patch)
    if not sel.any():
        return None
    r = float(np.median(patch[sel])) + body_depth_m
    centre = np.array([0.5 * (box_px[0] + box_px[2]), 0.5 * (box_px[1] + box_px[3])])
    return pixel_to_camera(centre, np.asarray(r), intr, dist)


def body_centre_world(points_cam: np.ndarray, T_world_cam: np.ndarray, body_depth_m: float = 0.12,
                      percentile: float = 0.5, floor_z_m: float | None = 0.0,
                      floor_snap_m: float = 0.35, centre_height_fraction: float = 0.544,
                      height_points_cam: np.ndarray | None = None) -> np.ndarray:
    """Body centre in the world (z up) from the 3D points of a person's visible pixels.

    Parameters
    ----------
    points_cam : (n, 3) float
        Points of the person's pixels in the camera frame [m].
    T_world_cam : (4, 4) float
        Camera pose.
    body_depth_m : float
        Visible surface to body axis, horizontally away from the camera [m].
    percentile : float
        The vertical extent is taken between this and ``100 - percentile``
        percent of the points' heights (robust to stray pixels). The head is
        a small share of a person's pixels: 2 % already cuts 2 cm off the
        top of a walker seen from 4-6 m (160-1000 pixels), 0.5 % keeps it
        within 0.5 cm.
    floor_z_m : float or None
        Height of the floor in the world frame [m] (scenes: z = 0), or None.
        The feet are within the background test's minimum difference of the
        floor and so never foreground: when the lowest point is within
        ``floor_snap_m`` of the floor, the extent starts at the floor.
    floor_snap_m : float
    centre_height_fraction : float
        Height of the body centre (pelvis) above the floor as a fraction of
        the visible height when the person stands on the floor. 0.544 is the
        root (mid-pelvis) joint's height over stature of the standing
        humanoid body model whose root the simulator reports as the body
        centre; Drillis and Contini's segment table puts the hip joint
        (greater trochanter) at 0.53, 2.5 cm lower for a 1.78 m person.
    height_points_cam : (m, 3) float, optional
        Points whose heights give the vertical extent (default ``points_cam``);
        e.g. those of the median-filtered range image, whose extremes are not
        widened by single-pixel noise, while the horizontal median is taken
        from the unfiltered ranges (a median filter pulls the pixels at a
        silhouette's edge to the background behind it).

    Returns
    -------
    (3,) float
        ``(x, y)``: median of the points' horizontal coordinates moved by
        ``body_depth_m`` along the horizontal direction from the camera;
        ``z``: ``centre_height_fraction`` of the height above the floor when
        the person stands on it, else the middle of the vertical extent.
    """
    pw = camera_to_world(points_cam, T_world_cam)
    xy = np.median(pw[:, :2], axis=0)
    away = xy - T_world_cam[:2, 3]
    n = np.linalg.norm(away)
    if n > 0:
        xy = xy + body_depth_m * away / n
    hz = pw[:, 2] if height_points_cam is None else camera_to_world(height_points_cam, T_world_cam)[:, 2]
    z_lo, z_hi = np.percentile(hz, [percentile, 100.0 - percentile])
    if floor_z_m is not None and z_lo - floor_z_m < floor_snap_m:
        z = floor_z_m + centre_height_fraction * (z_hi - floor_z_m)
    else:
        z = 0.5 * (z_lo + z_hi)
    return np.array([xy[0], xy[1], z])


def smooth_trajectory(time_s: np.ndarray, positions_m: np.ndarray, accel_sigma_m_s2: float = 2.0,
                      meas_sigma_m: float | np.ndarray = 0.06) -> np.ndarray:
    """Fixed-interval (Rauch-Tung-Striebel) smoothing of one track's 3D positions, each axis apart.

    Parameters
    ----------
    time_s : (n,) float
        Strictly increasing times of the positions [s] (gaps allowed).
    positions_m : (n, 3) float
        Measured body centres [m].
    accel_sigma_m_s2 : float
        Standard deviation of the white acceleration of the constant-velocity model [m/s^2].
    meas_sigma_m : float or (n,) or (n, 3) float
        Standard deviation of a measured position [m], of each, or of each axis of each.

    Returns
    -------
    (n, 3) float
        Smoothed positions.

    Notes
    -----
    State ``(p, v)``; ``F = [[1, dt], [0, 1]]``, ``Q = a^2 [[dt^4/4, dt^3/2], [dt^3/2, dt^2]]``,
    ``H = [1, 0]``, ``R_k = meas_sigma_k^2``; Kalman filter forward, RTS pass back.
    Offline processing may use the frames after a frame, so the estimate has no lag.
    """
    t = np.asarray(time_s, float)
    z = np.asarray(positions_m, float)
    n = len(t)
    if n < 3:
        return z.copy()
    out = np.empty_like(z)
    q2 = accel_sigma_m_s2 ** 2
    r2_all = np.asarray(meas_sigma_m, float) ** 2
    r2_all = np.broadcast_to(r2_all[:, None] if r2_all.ndim == 1 else r2_all, z.shape)
    for ax in range(z.shape[1]):
        r2 = r2_all[:, ax]
        xf, xp = np.zeros((n, 2)), np.zeros((n, 2))
        pf, pp = np.zeros((n, 2, 2)), np.zeros((n, 2, 2))
        dt0 = t[1] - t[0]  # start from the first two positions (velocity by their difference)
        x = np.array([z[0, ax], (z[1, ax] - z[0, ax]) / dt0])
        p = np.array([[r2[0], r2[0] / dt0], [r2[0] / dt0, (r2[0] + r2[1]) / dt0 ** 2]])
        fs = []
        for k in range(n):
            if k:
                dt = t[k] - t[k - 1]
                f = np.array([[1.0, dt], [0.0, 1.0]])
                q = q2 * np.array([[dt ** 4 / 4, dt ** 3 / 2], [dt ** 3 / 2, dt ** 2]])
                x, p = f @ x, f @ p @ f.T + q
                fs.append(f)
            xp[k], pp[k] = x, p
            gain = p[:, 0] / (p[0, 0] + r2[k])
            x = x + gain * (z[k, ax] - x[0])
            p = p - np.outer(gain, p[0, :])
            xf[k], pf[k] = x, p
        xs, ps = xf[-1].copy(), pf[-1]
        out[-1, ax] = xs[0]
        for k in range(n - 2, -1, -1):
            c = pf[k] @ fs[k].T @ np.linalg.inv(pp[k + 1])
            xs = xf[k] + c @ (xs - xp[k + 1])
            ps = pf[k] + c @ (ps - pp[k + 1]) @ c.T
            out[k, ax] = xs[0]
    return out
