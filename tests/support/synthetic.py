"""Synthetic range sequences of a room with cylinder "people", with exact truth (for tests and benchmarks).

The room: floor z = 0 and a back wall y = ``wall_y_m`` (world, z up), seen from
a camera ``height_m`` above the floor looking along +y, tilted down. People
are vertical elliptic cylinders (semi-axes a, b; half height c) whose centre (the body centre)
moves along given world trajectories. Ranges are cast exactly, Gaussian range
noise is added, and the truth follows the recording format (box_px inclusive,
visible fraction, instance ids, camera pose).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rimproc.camera import pixel_rays
from rimproc.model import Distortion, Intrinsics, SensorInfo

__all__ = ["SyntheticRoom", "SyntheticPerson", "camera_pose", "render_sequence", "write_recording",
           "straight_walk", "stop_for", "hide_for", "side_by_side"]


@dataclass(frozen=True)
class SyntheticPerson:
    """A person as a capped vertical elliptic cylinder.

    Attributes
    ----------
    id : int
    centre_m : (T, 3) float
        World body centre per frame [m]; NaN rows for frames without the person.
    semi_axes_m : (3,) or (T, 3) float
        Semi-axes along world x, y and the half height [m], fixed or per frame
        (a person sitting down: the half height shrinks, the centre drops).
    """

    id: int
    centre_m: np.ndarray
    semi_axes_m: tuple[float, float, float] = (0.22, 0.14, 0.88)


@dataclass(frozen=True)
class SyntheticRoom:
    """Camera and room of the synthetic scenes.

    Attributes
    ----------
    width, height : int
        Image size [px] (SR-3000: 176 x 144).
    intrinsics : Intrinsics
    distortion : Distortion
    height_m : float
        Camera height above the floor [m].
    tilt_rad : float
        Downward tilt of the optical axis [rad].
    wall_y_m : float
        Back wall position (world y) [m].
    noise_m : float
        Standard deviation of the Gaussian range noise [m].
    """

    width: int = 176
    height: int = 144
    intrinsics: Intrinsics = field(default_factory=lambda: Intrinsics(200.0, 200.0, 87.5, 71.5))
    distortion: Distortion = field(default_factory=lambda: Distortion(k1=-0.05, k2=0.01))
    height_m: float = 2.5
    tilt_rad: float = np.deg2rad(25.0)
    wall_y_m: float = 7.0
    noise_m: float = 0.01

    def sensor(self, frame_rate_hz: float) -> SensorInfo:
        """Recording attributes of this camera."""
        return SensorInfo("synthetic", self.width, self.height, 20e6, 1e-3, frame_rate_hz, self.intrinsics,
                          self.distortion)


def camera_pose(room: SyntheticRoom) -> np.ndarray:
    """T_world_cam (4, 4): camera at (0, 0, height), looking along +y tilted down by tilt."""
    c, s = np.cos(room.tilt_rad), np.sin(room.tilt_rad)
    x_c = np.array([1.0, 0.0, 0.0])
    z_c = np.array([0.0, c, -s])
    y_c = np.cross(z_c, x_c)
    t = np.eye(4)
    t[:3, :3] = np.stack([x_c, y_c, z_c], axis=1)
    t[:3, 3] = [0.0, 0.0, room.height_m]
    return t


def _cylinder_hits(origin, dirs, centre, axes):
    """Ray parameters of the first hit of rays (origin + t dirs) with a vertical elliptic cylinder.

    The cylinder has semi-axes (a, b) in world x, y and spans z in
    ``centre_z -+ c``, closed by flat caps; misses are inf.
    """
    o = (origin - centre) / axes
    d = dirs / axes
    a = d[..., 0] ** 2 + d[..., 1] ** 2
    b = 2.0 * (d[..., 0] * o[0] + d[..., 1] * o[1])
    c = o[0] ** 2 + o[1] ** 2 - 1.0
    disc = b * b - 4.0 * a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        t_side = (-b - np.sqrt(disc)) / (2.0 * a)
        z_side = o[2] + t_side * d[..., 2]
        side_ok = (disc >= 0) & (t_side > 0) & (np.abs(z_side) <= 1.0)
        t_cap = np.where(d[..., 2] < 0, (1.0 - o[2]) / d[..., 2], (-1.0 - o[2]) / d[..., 2])
        xc = o[0] + t_cap * d[..., 0]
        yc = o[1] + t_cap * d[..., 1]
        cap_ok = (t_cap > 0) & (xc * xc + yc * yc <= 1.0)
    return np.minimum(np.where(side_ok, t_side, np.inf), np.where(cap_ok, t_cap, np.inf))


def render_sequence(room: SyntheticRoom, people: list[SyntheticPerson], rng: np.random.Generator):
    """Cast every frame.

    Returns
    -------
    dict
        ``distance`` (T, H, W) float32 noisy range [m]; ``range_m`` (T, H, W)
        true range; ``instance`` (T, H, W) uint16; ``box_px`` (T, N, 4);
        ``visible`` (T, N); ``position_m`` (T, N, 3); ``camera_pose`` (T, 4, 4).
    """
    pose = camera_pose(room)
    rays_cam = pixel_rays(room.width, room.height, room.intrinsics, room.distortion)[:, :, 0, :]
    dirs = rays_cam @ pose[:3, :3].T  # world directions (H, W, 3)
    origin = pose[:3, 3]
    n_t = people[0].centre_m.shape[0] if people else 1
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = np.where(dirs[..., 2] < 0, -origin[2] / dirs[..., 2], np.inf)
        t_wall = np.where(dirs[..., 1] > 0, (room.wall_y_m - origin[1]) / dirs[..., 1], np.inf)
    t_static = np.minimum(t_floor, t_wall)
    shape = (n_t, room.height, room.width)
    out = {"range_m": np.empty(shape, np.float32), "instance": np.zeros(shape, np.uint16),
           "box_px": np.full((n_t, len(people), 4), np.nan), "visible": np.zeros((n_t, len(people))),
           "position_m": np.stack([p.centre_m for p in people], axis=1) if people else np.zeros((n_t, 0, 3)),
           "camera_pose": np.repeat(pose[None], n_t, axis=0)}
    for ti in range(n_t):
        best = t_static.copy()
        inst = np.zeros((room.height, room.width), np.uint16)
        own = []
        for p in people:
            c = p.centre_m[ti]
            if not np.all(np.isfinite(c)):
                own.append(None)
                continue
            axes = np.asarray(p.semi_axes_m, float)
            th = _cylinder_hits(origin, dirs, c, axes[ti] if axes.ndim == 2 else axes)
            own.append(th < t_static)
            closer = th < best
            best = np.where(closer, th, best)
            inst[closer] = p.id
        out["range_m"][ti] = np.where(np.isfinite(best), best, np.nan)
        out["instance"][ti] = inst
        for k, p in enumerate(people):
            if own[k] is None or not own[k].any():
                continue
            vis = inst == p.id
            out["visible"][ti, k] = vis.sum() / own[k].sum()
            if vis.any():
                vv, uu = np.nonzero(vis)
                out["box_px"][ti, k] = [uu.min(), vv.min(), uu.max(), vv.max()]
    noise = rng.standard_normal(shape) * room.noise_m
    out["distance"] = (out["range_m"] + noise).astype(np.float32)
    return out


def straight_walk(start_m, end_m, n_frames: int, z_m: float = 0.9) -> np.ndarray:
    """(T, 3) body centres moving at constant speed from start (x, y) to end (x, y) at height z_m."""
    s = np.linspace(0.0, 1.0, n_frames)[:, None]
    xy = (1 - s) * np.asarray(start_m, float) + s * np.asarray(end_m, float)
    return np.column_stack([xy, np.full(n_frames, z_m)])


def stop_for(centre_m: np.ndarray, at_frame: int, n_frames: int) -> np.ndarray:
    """A walk that stands still at frame ``at_frame`` for ``n_frames`` frames, then goes on (n_frames longer)."""
    c = np.asarray(centre_m, float)
    return np.vstack([c[:at_frame], np.repeat(c[at_frame:at_frame + 1], n_frames, axis=0), c[at_frame:]])


def hide_for(centre_m: np.ndarray, from_frame: int, n_frames: int) -> np.ndarray:
    """The same walk with the person absent (NaN rows: fully hidden) for ``n_frames`` frames from ``from_frame``."""
    c = np.array(centre_m, float)
    c[from_frame:from_frame + n_frames] = np.nan
    return c


def side_by_side(start_m, end_m, n_frames: int, apart_m: float, part_after: int, part_to_m: float = 1.6):
    """Two walks shoulder to shoulder ``apart_m`` apart (centres, across the walk), parting after frame
    ``part_after`` linearly to ``part_to_m`` apart at the end; returns the two (T, 3) centre arrays."""
    mid = straight_walk(start_m, end_m, n_frames)
    d = np.asarray(end_m, float) - np.asarray(start_m, float)
    across = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    k = np.arange(n_frames)
    half = 0.5 * (apart_m + np.clip((k - part_after) / max(n_frames - 1 - part_after, 1), 0, 1) * (part_to_m - apart_m))
    off = np.column_stack([half[:, None] * across, np.zeros(n_frames)])
    return mid - off, mid + off


def write_recording(path, room: SyntheticRoom, people: list[SyntheticPerson], frame_rate_hz: float,
                    rng: np.random.Generator) -> dict:
    """Render and write a recording with /distance and the /truth people datasets; returns the rendered dict."""
    from rimproc.io import RecordingWriter

    data = render_sequence(room, people, rng)
    n_t = data["distance"].shape[0]
    time_s = np.arange(n_t) / frame_rate_hz
    with RecordingWriter(path, room.sensor(frame_rate_hz), attrs={"source": "synthetic", "seed": 0}) as w:
        w.append(time_s, {"distance": data["distance"], "truth/range_m": data["range_m"],
                          "truth/instance": data["instance"], "truth/camera_pose": data["camera_pose"],
                          "meta/camera_pose": data["camera_pose"],
                          "truth/people/position_m": data["position_m"], "truth/people/box_px": data["box_px"],
                          "truth/people/visible": data["visible"]})
        w.write("truth/people/ids", np.array([p.id for p in people], dtype=np.int64))
        w.set_attrs("truth/sensor", {**room.intrinsics.as_dict(), **room.distortion.as_dict()})
    return data
