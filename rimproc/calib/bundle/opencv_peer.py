"""OpenCV on the same detections: initial values for the adjustment, and the peer solution.

``cv2.calibrateCameraExtended`` holds the object points fixed at their nominal
coordinates (it cannot adjust them), estimates fx, fy, cx, cy, k1, k2, p1, p2
and k3 unless they are fixed (default: k3 held at zero, as in the free
network's Cal3DS2; skew is always zero: OpenCV has none) and scales its
standard deviations by the residual variance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rimproc.calib.bundle.observations import Observations
from rimproc.errors import InputError

__all__ = ["OpenCVSolution", "calibrate_opencv", "planar_frame"]

#: Order of OpenCV's first nine ``stdDeviationsIntrinsics`` entries.
_CV_NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")


@dataclass(frozen=True)
class OpenCVSolution:
    """OpenCV's calibration of a network.

    Attributes
    ----------
    params : dict name -> float
        fx, fy, cx, cy [px], k1, k2, p1, p2, k3.
    std : dict name -> float
        OpenCV's standard deviations of the same.
    T_board_cam : (S, 4, 4) float
        Station poses (object frame <- camera).
    reprojection_rms_px : float
        RMS over all image coordinates (u and v) of the residuals [px].
    seconds : float
        Wall time of ``calibrateCameraExtended``.
    reprojection_rms_point_px : float
        RMS over the image points of the residual vector's length [px]:
        the figure ``calibrateCamera`` returns (sqrt 2 x the per-coordinate one).
    fixed : tuple of str
        Parameters OpenCV held at zero.
    """

    params: dict
    std: dict
    T_board_cam: np.ndarray
    reprojection_rms_px: float
    seconds: float
    reprojection_rms_point_px: float = float("nan")
    fixed: tuple = ("k3", "skew")


def planar_frame(points_m: np.ndarray, tol: float = 1e-9):
    """Rigid transform putting planar points into z = 0, or None if they are not planar.

    Returns
    -------
    (R, c) or None
        ``x_plane = R @ (x - c)``; for points already in z = 0, R = I and c = 0.
    """
    pts = np.asarray(points_m, float)
    if np.all(np.abs(pts[:, 2]) <= tol * max(1.0, np.abs(pts).max())):
        return np.eye(3), np.zeros(3)
    c = pts.mean(axis=0)
    _, s, vt = np.linalg.svd(pts - c)
    if s[2] > tol * s[0] * 1e3:
        return None
    R = vt.copy()
    if np.linalg.det(R) < 0:
        R[2] *= -1
    return R, c


def opencv_flags(fixed) -> int:
    """``calibrateCamera`` flags holding ``fixed`` (of k1, k2, k3, p1, p2) at zero.

    OpenCV zeroes p1 and p2 together only: one of them alone is not fixed.
    """
    import cv2

    flags = 0
    for name, flag in (("k1", cv2.CALIB_FIX_K1), ("k2", cv2.CALIB_FIX_K2), ("k3", cv2.CALIB_FIX_K3)):
        if name in fixed:
            flags |= flag
    if "p1" in fixed and "p2" in fixed:
        flags |= cv2.CALIB_ZERO_TANGENT_DIST
    return flags


def calibrate_opencv(obs: Observations, initial_f_px: float | None = None, fixed=("k3",)) -> OpenCVSolution:
    """Run ``cv2.calibrateCameraExtended`` on the observations (skew always 0).

    Parameters
    ----------
    obs : Observations
    initial_f_px : float, optional
        Focal length guess for non-planar object points (OpenCV needs one);
        default: the image width.
    fixed : sequence of str
        Distortion coefficients held at zero (:func:`opencv_flags`); default k3.

    Returns
    -------
    OpenCVSolution

    Raises
    ------
    InputError
        When OpenCV cannot calibrate the network (degenerate geometry).
    """
    import time

    import cv2

    w, h = obs.image_size
    frame = planar_frame(obs.object_points_m)
    if frame is not None:
        R_pl, c_pl = frame
        obj = (obs.object_points_m - c_pl) @ R_pl.T
        flags = opencv_flags(fixed)
        K0 = None
    else:
        R_pl, c_pl = np.eye(3), np.zeros(3)
        obj = obs.object_points_m
        f0 = float(initial_f_px or w)
        K0 = np.array([[f0, 0, (w - 1) / 2.0], [0, f0, (h - 1) / 2.0], [0, 0, 1.0]])
        flags = opencv_flags(fixed) | cv2.CALIB_USE_INTRINSIC_GUESS
    obj_list, img_list = [], []
    for i in range(obs.num_stations):
        ti, uv = obs.station(i)
        obj_list.append(obj[ti].astype(np.float32).reshape(-1, 1, 3))
        img_list.append(uv.astype(np.float32).reshape(-1, 1, 2))
    t0 = time.perf_counter()
    try:
        out = cv2.calibrateCameraExtended(obj_list, img_list, (int(w), int(h)), K0, None, flags=flags,
                                          criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100,
                                                    1e-12))
    except cv2.error:
        raise InputError("OpenCV could not calibrate this network (degenerate geometry)") from None
    seconds = time.perf_counter() - t0
    _rms, K, dist, rvecs, tvecs, std_intr, _std_extr, _per_view = out
    dist = np.asarray(dist, float).ravel()
    vals = (K[0, 0], K[1, 1], K[0, 2], K[1, 2], dist[0], dist[1], dist[2], dist[3], dist[4])
    std_intr = np.asarray(std_intr, float).ravel()
    params = {n: float(v) for n, v in zip(_CV_NAMES, vals)}
    std = {n: float(s) for n, s in zip(_CV_NAMES, std_intr[:9])}
    held = tuple(n for n, f in (("k1", cv2.CALIB_FIX_K1), ("k2", cv2.CALIB_FIX_K2), ("k3", cv2.CALIB_FIX_K3))
                 if flags & f) + (("p1", "p2") if flags & cv2.CALIB_ZERO_TANGENT_DIST else ()) + ("skew",)
    poses, sq, n = [], 0.0, 0
    for i in range(obs.num_stations):
        R_cam_pl, _ = cv2.Rodrigues(rvecs[i])
        t_cam_pl = np.asarray(tvecs[i], float).ravel()
        # x_cam = R_cam_pl (R_pl (x - c)) + t  ->  T_cam_board, then invert.
        R_cb = R_cam_pl @ R_pl
        t_cb = t_cam_pl - R_cb @ c_pl
        T = np.eye(4)
        T[:3, :3] = R_cb.T
        T[:3, 3] = -R_cb.T @ t_cb
        poses.append(T)
        proj, _ = cv2.projectPoints(obj_list[i], rvecs[i], tvecs[i], K, dist)
        r = proj.reshape(-1, 2) - img_list[i].reshape(-1, 2)
        sq += float(np.sum(r.astype(float) ** 2))
        n += r.size
    rms = float(np.sqrt(sq / max(n, 1)))
    return OpenCVSolution(params, std, np.array(poses), rms, seconds, float(np.sqrt(2.0) * rms), held)
