"""The camera's pose over the floor from a background range image (rimproc.track.floor)."""

from __future__ import annotations

import numpy as np

from rimproc.camera import pixel_rays
from rimproc.model import Distortion, Intrinsics
from rimproc.track.floor import floor_pose
from tests.support.synthetic import SyntheticPerson, SyntheticRoom, camera_pose, render_sequence


def _background(room: SyntheticRoom) -> tuple[np.ndarray, np.ndarray]:
    data = render_sequence(room, [SyntheticPerson(1, np.full((1, 3), np.nan))], np.random.default_rng(1))
    return data["distance"][0], pixel_rays(room.width, room.height, room.intrinsics, room.distortion)[:, :, 0, :]


def test_the_floor_gives_the_cameras_height_and_tilt():
    """Synthetic room: camera 2.5 m above the floor, tilted down 25 degrees, a wall at 7 m, 1 cm range noise."""
    room = SyntheticRoom()
    rng_m, rays = _background(room)
    T = floor_pose(rng_m, rays)
    truth = camera_pose(room)
    assert abs(T[2, 3] - room.height_m) < 0.02                       # the camera's height
    np.testing.assert_allclose(T[2, :3], truth[2, :3], atol=0.01)    # the world's up in camera coordinates
    # any point: its height above the floor as the true pose has it
    v, u = 120, 60
    p = rays[v, u] * rng_m[v, u]
    assert abs((T[:3, :3] @ p + T[:3, 3])[2] - (truth[:3, :3] @ p + truth[:3, 3])[2]) < 0.03
    assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9) and np.linalg.det(T[:3, :3]) > 0


def test_no_floor_in_view_gives_no_pose():
    """A camera looking level at a wall sees no floor: no pose (the tracker stays in the camera frame)."""
    rays = pixel_rays(64, 48, Intrinsics(60.0, 60.0, 31.5, 23.5), Distortion())[:, :, 0, :]
    wall = 3.0 / rays[..., 2]                                        # the plane z = 3 m
    assert floor_pose(wall, rays) is None
    assert floor_pose(np.full((48, 64), np.nan), rays) is None


def test_the_floor_is_the_lowest_of_the_level_planes_not_a_table_top():
    """A table top 0.74 m high, 1.5 degrees off level towards the image's up, fills much of the view: its
    normal lies closer to the image's up than the floor's, but the floor is the lowest level plane."""
    room = SyntheticRoom()
    rng_m, rays = _background(room)
    truth = camera_pose(room)
    up = truth[2, :3]                                                # the world's up in camera coordinates
    tilt = np.radians(1.5)
    side = np.cross(up, [1.0, 0.0, 0.0])
    n_table = np.cos(tilt) * up + np.sin(tilt) * side / np.linalg.norm(side)
    if n_table @ [0.0, -1.0, 0.0] < up @ [0.0, -1.0, 0.0]:
        n_table = np.cos(tilt) * up - np.sin(tilt) * side / np.linalg.norm(side)
    h_table = room.height_m - 0.74                                   # the camera's height above the top
    t = -h_table / (rays @ n_table)                                  # ranges to the plane n . p = -h
    table = (t > 0) & (t < rng_m) & (np.arange(rays.shape[1])[None, :] > 20) & (np.arange(rays.shape[0])[:, None] > 60)
    with_table = np.where(table, t + 0.01 * np.random.default_rng(2).standard_normal(t.shape), rng_m)
    assert table.mean() > 0.1
    T = floor_pose(with_table, rays)
    assert abs(T[2, 3] - room.height_m) < 0.03                       # the floor's height, not the table's
    from rimproc.track.floor import FloorParams
    assert abs(floor_pose(with_table, rays, FloorParams(parallel_deg=0.0))[2, 3] - h_table) < 0.05
