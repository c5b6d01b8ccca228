"""The camera's pose over the floor, from the background, for a recording that has none.

The tracker's rules for people in a room work on the floor plane: a body centre at a
standing person's height, distances between people measured along the floor, heights kept
while a person is cut or hidden. A recording without ``/meta/camera_pose`` had them in the
camera frame, where the pieces of one person (a head above a nearer body, a torso above legs)
lie at different heights and count as different people. The floor is in the background of
nearly every recording of people in a room, so it gives the pose: of the largest planes
(RANSAC, open3d), the one whose normal lies closest to the image's up direction, and of the planes
parallel to that one within ``parallel_deg``, the lowest (a table top is level too, and on four of
six seeds of a camera on a wall its normal came out closer to the image's up than the floor's:
the floor 0.7-0.8 m too high). The world frame is
then z up from the floor, the origin under the camera, x along the camera's x on the floor;
only the camera's height and tilt are known, which is all the rules need.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FloorParams", "floor_pose"]


@dataclass(frozen=True)
class FloorParams:
    """Choices of the floor fit.

    Attributes
    ----------
    distance_m : float
        RANSAC inlier distance [m].
    min_fraction : float
        The floor holds at least this share of the background's valid pixels.
    max_tilt_deg : float
        Largest angle between the floor's normal and the image's up direction (-y) [deg]
        (a camera looking down at up to this much more than a level camera).
    planes : int
        Planes tried, largest first (walls are planes too).
    parallel_deg : float
        Planes whose normals lie within this of the most upward one's are level with it [deg];
        the floor is the lowest of them.
    """

    distance_m: float = 0.04
    min_fraction: float = 0.05
    max_tilt_deg: float = 75.0
    planes: int = 4
    parallel_deg: float = 5.0


def floor_pose(range_m: np.ndarray, rays_cam: np.ndarray, params: FloorParams = FloorParams(),
               seed: int = 0) -> np.ndarray | None:
    """``T_world_cam`` (4, 4) with the world's z up from the floor seen in ``range_m``; None without a floor.

    Parameters
    ----------
    range_m : (H, W) float
        The background's range image [m] (NaN where unknown).
    rays_cam : (H, W, 3) float
        Unit ray of every pixel in the camera frame (x right, y down, z forward).
    params : FloorParams
    seed : int
        Seed of open3d's RANSAC.

    Returns
    -------
    (4, 4) float or None
        None when none of the ``planes`` largest planes faces the image's up within
        ``max_tilt_deg`` and holds ``min_fraction`` of the points.
    """
    import open3d as o3d

    ok = np.isfinite(range_m) & (range_m > 0)
    pts = (rays_cam[ok] * range_m[ok][:, None]).astype(np.float64)
    if len(pts) < 100:
        return None
    o3d.utility.random.seed(int(seed))
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    up_img = np.array([0.0, -1.0, 0.0])
    level = []
    for _ in range(params.planes):
        if len(cloud.points) < 3:
            break
        (a, b, c, d), idx = cloud.segment_plane(params.distance_m, 3, 500)
        n = np.array([a, b, c])
        n, d = n / np.linalg.norm(n), d / np.linalg.norm(n)
        if d < 0:  # the normal towards the camera: n . 0 + d > 0, the camera above the plane
            n, d = -n, -d
        big = len(idx) >= params.min_fraction * len(pts)
        facing = np.degrees(np.arccos(np.clip(n @ up_img, -1.0, 1.0))) <= params.max_tilt_deg
        if big and facing:
            level.append((n, d))
        cloud = cloud.select_by_index(idx, invert=True)
    if not level:
        return None
    upmost = max(level, key=lambda nd: nd[0] @ up_img)[0]
    cos_parallel = np.cos(np.radians(params.parallel_deg))
    z, height = max((nd for nd in level if nd[0] @ upmost >= cos_parallel), key=lambda nd: nd[1])
    # the camera is `height` above the floor, along z
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z  # the camera's x on the floor
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.vstack([x, y, z])          # rows: world axes in camera coordinates -> R_world_cam
    T[:3, 3] = [0.0, 0.0, height]
    return T
