"""What hides a person: something nearer below or beside a cluster, and where the box of a person ends.

A person behind someone nearer (or behind a table) shows parts: the head and shoulders
above the occluder, a leg or a foot beside or below it. These functions tell, on the range
image, whether a cluster is such a part and how far down the reported box of a person reaches.
"""

from __future__ import annotations

import numpy as np

from rimproc.camera import project
from rimproc.model import Distortion, Intrinsics

__all__ = ["FEET_M", "mostly_nearer", "hidden_below", "occluded_side", "down_to_floor"]

#: A piece of a person seen this low [m] is the lower legs: the feet below it are on the floor.
FEET_M = 0.25


def mostly_nearer(region_m: np.ndarray, range_m: float, person_depth_m: float) -> bool:
    """Whether at least half of ``region_m``'s pixels are nearer than ``range_m`` by more than
    ``person_depth_m / 2`` (invalid pixels are not; an empty region is not)."""
    near = range_m - 0.5 * person_depth_m
    return bool(region_m.size) and bool(np.mean(np.nan_to_num(region_m, nan=np.inf) < near) >= 0.5)


def hidden_below(box_px: np.ndarray, range_m: float, distance_m: np.ndarray, band_px: int,
                 person_depth_m: float) -> bool:
    """Whether something nearer lies just below a cluster's box (the person's lower body is hidden).

    Parameters
    ----------
    box_px : (4,) float
        u_min, v_min, u_max, v_max of the cluster.
    range_m : float
        The cluster's median range [m].
    distance_m : (H, W) float
        Range image [m].
    band_px : int
        Rows below the box that are looked at.
    person_depth_m : float

    Returns
    -------
    bool
        True when at least half of the pixels of the ``band_px`` rows just below the box, over its
        columns, are nearer than ``range_m`` by more than ``person_depth_m / 2``.
    """
    u0, v0, u1, v1 = (int(round(x)) for x in box_px)
    region = distance_m[v1 + 1:min(v1 + 1 + band_px, distance_m.shape[0]), u0:u1 + 1]
    return mostly_nearer(region, range_m, person_depth_m)


def occluded_side(box_px: np.ndarray, range_m: float, distance_m: np.ndarray, band_px: int,
                  person_depth_m: float) -> bool:
    """Whether something nearer borders a cluster on its left or right (the person is partly hidden).

    True when, over the cluster's rows, at least half of the pixels in the ``band_px`` columns just
    outside either side of its box are nearer than ``range_m`` by more than ``person_depth_m / 2``
    (arguments as :func:`hidden_below`).
    """
    u0, v0, u1, v1 = (int(round(x)) for x in box_px)
    return any(mostly_nearer(distance_m[v0:v1 + 1, cols], range_m, person_depth_m)
               for cols in (slice(max(u0 - band_px, 0), u0),
                            slice(u1 + 1, min(u1 + 1 + band_px, distance_m.shape[1]))))


def down_to_floor(box_px: np.ndarray, position_world_m: np.ndarray, distance_m: np.ndarray,
                  T_world_cam: np.ndarray, intrinsics: Intrinsics, distortion: Distortion,
                  rays_cam: np.ndarray, body_depth_m: float, person_depth_m: float,
                  body_radius_m: float, min_pixels: int) -> np.ndarray:
    """A person's box with its bottom moved down to the floor, or past what hides the legs to what is seen of them.

    Parameters
    ----------
    box_px : (4,) float
        The box of the person's foreground.
    position_world_m : (3,) float
        The body centre in the world frame (z up, the floor at z = 0) [m].
    distance_m : (H, W) float
        Range image [m].
    T_world_cam : (4, 4) float
    intrinsics, distortion
        The camera's.
    rays_cam : (H, W, 3) float
        Unit ray of every pixel in the camera frame.
    body_depth_m : float
        From the body's front to its centre [m].
    person_depth_m : float
        The range a person's pixels spread over [m].
    body_radius_m : float
        Pixels whose points lie within this of the body's vertical axis, above the floor, are the person's [m].
    min_pixels : int
        At least this many such pixels must be seen below what hides the legs.

    Returns
    -------
    (4,) float

    Notes
    -----
    The feet and the lowest part of the legs are within the background test's minimum
    difference of the floor behind them, and the median filter takes the thinnest parts: the
    box of the foreground ends some 3-5 pixels above the soles. A person stands on the floor
    (z = 0), so the box reaches the projection of the floor point beneath the body centre.

    Something nearer may hide the legs (a table, a chair, another person): the box then stops
    above the first row whose central columns are all nearer than the person by more than
    half ``person_depth_m``. But a person behind someone is seen in pieces, the head above
    them and a leg or a foot beside them, and the person's box is that of every piece. So the
    pixels below that row, down to the floor point and within ``body_radius_m`` of the body's
    axis (their 3D points, above the floor), are the person's too when there are
    ``min_pixels`` of them: the box reaches to them, down and to the side, and to the floor point
    when one of them is within ``FEET_M`` of the floor (the lower legs are seen, the feet are there).
    """
    to_cam = T_world_cam[:3, :3].T
    floor_cam = to_cam @ (np.array([position_world_m[0], position_world_m[1], 0.0]) - T_world_cam[:3, 3])
    if floor_cam[2] <= 0:
        return box_px
    h, w = distance_m.shape
    v_floor = min(int(round(float(project(floor_cam, intrinsics, distortion)[1]))), h - 1)
    v1 = int(round(box_px[3]))
    if v_floor <= v1:
        return box_px
    u0, u1 = int(round(box_px[0])), int(round(box_px[2]))
    quarter = (u1 - u0 + 1) // 4
    centre = distance_m[v1 + 1:v_floor + 1, u0 + quarter:u1 - quarter + 1]
    person_m = float(np.linalg.norm(to_cam @ (position_world_m - T_world_cam[:3, 3]))) - body_depth_m
    with np.errstate(invalid="ignore"):
        hidden = np.all(centre < person_m - 0.5 * person_depth_m, axis=1)
    if not hidden.any():
        return np.array([box_px[0], box_px[1], box_px[2], float(v_floor)])
    stop = v1 + int(np.argmax(hidden))
    out = np.array([box_px[0], box_px[1], box_px[2], float(stop)])
    # the person's own pieces below what hides the legs: points within the body's radius of its axis
    half = int(np.ceil(body_radius_m * intrinsics.fx / max(person_m, 0.1)))
    uc = 0.5 * (u0 + u1)
    a, b = max(int(np.floor(uc - half)), 0), min(int(np.ceil(uc + half)), w - 1)
    rows = slice(stop + 1, min(v_floor + 2, h - 1) + 1)
    sub = distance_m[rows, a:b + 1]
    world = (rays_cam[rows, a:b + 1] * sub[..., None]) @ T_world_cam[:3, :3].T + T_world_cam[:3, 3]
    with np.errstate(invalid="ignore"):
        mine = (np.isfinite(sub) & (world[..., 2] > 0.05)
                & (np.hypot(world[..., 0] - position_world_m[0], world[..., 1] - position_world_m[1])
                   < body_radius_m))
    if mine.sum() < min_pixels:
        return out
    vv, uu = np.nonzero(mine)
    # the lower legs seen: the feet below them are on the floor, as for a person in full view
    feet = world[..., 2][mine].min() < FEET_M
    bottom = max(stop + 1 + vv.max(), v_floor) if feet else stop + 1 + vv.max()
    return np.array([min(out[0], a + uu.min()), out[1], max(out[2], a + uu.max()), float(bottom)])
