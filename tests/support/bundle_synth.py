"""Synthetic calibration networks: known camera, known stations, exact projections + noise.

The best unit test of the bundle adjustment (and the LED-field truth the
tests compare against): a planar LED board seen from stations spread in depth
and rotated about the optical axis, as in the seed paper's 35-station network.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rimproc.calib.bundle.observations import Observations
from rimproc.calib.targets import LedBoard
from rimproc.camera import project
from rimproc.model import Distortion, Intrinsics

__all__ = ["SR2_INTRINSICS", "SR2_DISTORTION", "SR2_IMAGE_SIZE", "SyntheticNetwork", "synthetic_network",
           "look_at_T_board_cam", "draw_led_image", "station_led_uv"]

#: SR-2 class camera: 160 x 124 px of 40 um behind an 8 mm lens -> f ~ 200 px; the true
#: intrinsics of the simulator's SR-2 preset (a few pixels off nominal).
SR2_IMAGE_SIZE = (160, 124)
SR2_INTRINSICS = Intrinsics(fx=198.6, fy=199.3, cx=80.9, cy=60.7, skew=0.0)
#: Barrel distortion of a wide lens; no decentring (p1 = p2 = 0): only k1, k2 significant, as the seed found.
SR2_DISTORTION = Distortion(k1=-0.26, k2=0.15, p1=0.0, p2=0.0)


@dataclass(frozen=True)
class SyntheticNetwork:
    """A synthetic network and its truth.

    Attributes
    ----------
    observations : Observations
        Noisy image points (and ranges) as the adjustment gets them.
    intrinsics, distortion : truth.
    T_board_cam : (S, 4, 4) float
        Camera poses in the board frame (x_board = T_board_cam @ x_cam).
    points_m : (K, 3) float
        True target coordinates in the board frame [m].
    uv_true_px : (N, 2) float
        Exact projections [px].
    range_true_m : (N,) float
        Exact camera-centre-to-target distances [m].
    """

    observations: Observations
    intrinsics: Intrinsics
    distortion: Distortion
    T_board_cam: np.ndarray
    points_m: np.ndarray
    uv_true_px: np.ndarray
    range_true_m: np.ndarray


def look_at_T_board_cam(centre_m: np.ndarray, target_m: np.ndarray, roll_rad: float) -> np.ndarray:
    """Camera pose looking from ``centre_m`` at ``target_m`` (board frame), rolled about its axis.

    Parameters
    ----------
    centre_m, target_m : (3,) float
        Camera centre and look-at point in the board frame [m].
    roll_rad : float
        Rotation about the optical axis [rad]; 0 puts board +y up in the image.

    Returns
    -------
    (4, 4) float
        ``T_board_cam`` (camera frame x right, y down, z forward).
    """
    z = np.asarray(target_m, float) - np.asarray(centre_m, float)
    z /= np.linalg.norm(z)
    up = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(-up, z)  # camera y points down, i.e. against board +y
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = np.cos(roll_rad), np.sin(roll_rad)
    x, y = c * x + s * y, -s * x + c * y
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = centre_m
    return T


def _project_board(points_m, T_board_cam, intr, dist):
    R, t = T_board_cam[:3, :3], T_board_cam[:3, 3]
    p_cam = (points_m - t) @ R  # R^T (p - t)
    return project(p_cam, intr, dist), p_cam


def synthetic_network(rng: np.random.Generator, num_stations: int = 35, *,
                      board: LedBoard | None = None,
                      intrinsics: Intrinsics = SR2_INTRINSICS, distortion: Distortion = SR2_DISTORTION,
                      image_size: tuple[int, int] = SR2_IMAGE_SIZE,
                      distance_range_m: tuple[float, float] = (0.8, 2.5),
                      max_tilt_rad: float = np.deg2rad(40.0),
                      centroid_sigma_px: float = 0.1,
                      range_sigma_m: float = 0.0, range_offset_m: float = 0.0, range_scale: float = 0.0,
                      margin_px: float = 2.0, point_error_m: float = 0.0) -> SyntheticNetwork:
    """Stations around a planar LED board, exact projections plus Gaussian centroid noise.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of every random draw.
    num_stations : int
        Number of stations S.
    board : LedBoard, optional
        Default: :meth:`LedBoard.default` (25 LEDs; the cue LED must be in view too).
    intrinsics, distortion : truth of the camera.
    image_size : (W, H) [px]
    distance_range_m : (2,) float
        Camera-to-board distances are spread uniformly in this interval [m].
    max_tilt_rad : float
        Largest angle between the viewing direction and the board normal [rad].
    centroid_sigma_px : float
        Standard deviation of the Gaussian noise on u and v [px].
    range_sigma_m, range_offset_m, range_scale : float
        Range measurements: ``d = (1 + scale) * |X - C| + offset + noise`` [m].
    margin_px : float
        Every LED (and the cue) lands at least this far inside the image.
    point_error_m : float
        Standard deviation of the true LED positions about their nominal
        board coordinates, in x, y and z [m] (a board built imperfectly); the
        observations keep the nominal coordinates.

    Returns
    -------
    SyntheticNetwork

    Notes
    -----
    Each station draws a distance, a tilt direction, a look-at point on the
    board and a roll about the optical axis uniformly, and is redrawn until all
    LEDs are in the image; so close stations put the board near the image
    corners (where distortion is largest) and far stations give depth spread,
    as the seed's network (sec. 3.2).
    """
    board = board or LedBoard.default()
    w, h = image_size
    pts = np.array(board.points_m)
    if point_error_m > 0:
        pts = pts + rng.normal(0.0, point_error_m, pts.shape)
    all_pts = np.vstack([pts, board.cue_point_m[None, :]])
    poses, si, ti, uv_true, r_true = [], [], [], [], []
    attempts = 0
    while len(poses) < num_stations:
        attempts += 1
        if attempts > 10000 * num_stations:
            raise RuntimeError("could not place stations with the board in view")
        d = rng.uniform(*distance_range_m)
        tilt = max_tilt_rad * np.sqrt(rng.uniform())
        az = rng.uniform(-np.pi, np.pi)
        n = np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), np.cos(tilt)])
        look = np.array([*rng.uniform(-0.2, 0.2, 2), 0.0])
        centre = look + d * n
        roll = rng.uniform(-np.pi, np.pi)
        T = look_at_T_board_cam(centre, look, roll)
        uv_all, p_cam = _project_board(all_pts, T, intrinsics, distortion)
        if np.any(p_cam[:, 2] <= 0.1):
            continue
        if np.any((uv_all[:, 0] < margin_px) | (uv_all[:, 0] > w - 1 - margin_px)
                  | (uv_all[:, 1] < margin_px) | (uv_all[:, 1] > h - 1 - margin_px)):
            continue
        k = len(poses)
        poses.append(T)
        si.append(np.full(len(pts), k))
        ti.append(np.arange(len(pts)))
        uv_true.append(uv_all[: len(pts)])
        r_true.append(np.linalg.norm(p_cam[: len(pts)], axis=1))
    uv_true = np.concatenate(uv_true)
    r_true = np.concatenate(r_true)
    uv = uv_true + rng.normal(0.0, centroid_sigma_px, uv_true.shape) if centroid_sigma_px > 0 else uv_true.copy()
    ranges = None
    if range_sigma_m > 0 or range_offset_m != 0 or range_scale != 0:
        ranges = (1.0 + range_scale) * r_true + range_offset_m + rng.normal(0.0, range_sigma_m, r_true.shape)
    obs = Observations(image_size=(int(w), int(h)), target_ids=board.ids, object_points_m=np.array(board.points_m),
                       station_names=tuple(f"station{i:02d}" for i in range(num_stations)),
                       station_index=np.concatenate(si), target_index=np.concatenate(ti), uv_px=uv,
                       range_m=ranges)
    return SyntheticNetwork(obs, intrinsics, distortion, np.array(poses), np.array(pts), uv_true, r_true)


def station_led_uv(net: SyntheticNetwork, station: int, board: LedBoard | None = None) -> np.ndarray:
    """Exact image positions (K+1, 2) [px] of the grid LEDs and the cue LED at a station."""
    board = board or LedBoard.default()
    pts = np.vstack([net.points_m, board.cue_point_m[None, :]])
    uv, _ = _project_board(pts, net.T_board_cam[station], net.intrinsics, net.distortion)
    return uv


def draw_led_image(uv_px: np.ndarray, image_size: tuple[int, int], rng: np.random.Generator, *,
                   sigma_px: float = 0.8, peak: float = 2000.0, background: float = 300.0,
                   noise: float = 5.0, gradient: float = 0.0) -> np.ndarray:
    """Intensity image of LEDs: pixel-integrated Gaussian spots on a background, plus noise.

    Parameters
    ----------
    uv_px : (M, 2) float
        Spot centres [px] (pixel centres at integers).
    image_size : (W, H)
    rng : numpy.random.Generator
    sigma_px : float
        Spot standard deviation [px].
    peak : float
        Integrated spot flux divided by ``2 pi sigma^2`` (peak height of the continuous spot) [DN].
    background, noise : float
        Constant background and Gaussian noise standard deviation [DN].
    gradient : float
        Background ramp across the image width [DN] (uneven illumination).

    Returns
    -------
    (H, W) float
    """
    from scipy.special import erf

    w, h = image_size
    img = np.full((h, w), float(background)) + gradient * np.arange(w)[None, :] / max(w - 1, 1)
    edges_u = np.arange(w + 1) - 0.5
    edges_v = np.arange(h + 1) - 0.5
    flux = peak * 2.0 * np.pi * sigma_px ** 2
    s = np.sqrt(2.0) * sigma_px
    for u, v in np.asarray(uv_px, float):
        cu = 0.5 * np.diff(erf((edges_u - u) / s))
        cv = 0.5 * np.diff(erf((edges_v - v) / s))
        img += flux * np.outer(cv, cu)
    if noise > 0:
        img += rng.normal(0.0, noise, img.shape)
    return img
