"""What a recording is made of before any ray is cast: the frame plan and the sensor of a scene.

:func:`plan_frames` gives every frame's time, camera pose and track-line step
or LED-field station (the LED-field stations from :func:`ledfield_stations`,
the board's LEDs from :func:`led_layout`); :func:`build_sensor` the scene's
true sensor model and the nominal preset. :mod:`simbench.render` renders the
plan.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from rimproc.errors import input_error
from simbench import geometry as geo
from simbench.scene import Scene, trackline_steps

__all__ = ["FramePlan", "plan_frames", "build_sensor", "ledfield_stations", "led_layout"]


@dataclass(frozen=True)
class FramePlan:
    """Per-frame schedule of a scene.

    Attributes
    ----------
    time_s : (T,) float
        Recording time of each frame [s], strictly increasing, first 0.
    time_since_power_on_s : (T,) float
        Sensor on-time at each frame [s].
    T_world_cam : (T, 4, 4) float
        Camera pose of each frame.
    step : (T,) int
        Track-line step or LED-field station of each frame (0 otherwise).
    reference_distance_m : (T,) float or None
        Perpendicular distance of the plate / wall (track line, wall, warm-up).
    """

    time_s: np.ndarray
    time_since_power_on_s: np.ndarray
    T_world_cam: np.ndarray
    step: np.ndarray
    reference_distance_m: np.ndarray | None


def _camera_pose(cam, t: float) -> np.ndarray:
    if not cam.trajectory:
        return geo.look_at(cam.position_m, cam.look_at_m, cam.up, cam.roll_rad)
    keys = cam.trajectory
    ts = np.array([k.time_s for k in keys])
    pos = np.array([k.position_m for k in keys])
    tgt = np.array([k.look_at_m for k in keys])
    p = [np.interp(t, ts, pos[:, j]) for j in range(3)]
    q = [np.interp(t, ts, tgt[:, j]) for j in range(3)]
    return geo.look_at(p, q, cam.up, cam.roll_rad)


def led_layout(lf) -> tuple[list[str], np.ndarray]:
    """Target ids and board-frame coordinates (K, 3) [m] of an LED field (grid, then the cue LED).

    For a checkerboard field, the chessboard's inner corners (:func:`simbench.geometry.checkerboard_corners`).
    """
    if lf.checkerboard is not None:
        return geo.checkerboard_corners(lf.checkerboard)
    if lf.layout == "default":
        from rimproc.calib.targets import LedBoard

        board = LedBoard.default()
        ids = list(board.ids) + [board.cue_id]
        pts = np.vstack([np.asarray(board.points_m, float), np.asarray(board.cue_point_m, float)[None]])
        return ids, pts
    return list(lf.layout.ids), np.asarray(lf.layout.points_m, dtype=float)


def ledfield_stations(lf, T_world_board: np.ndarray, points_board: np.ndarray, intr, dist,
                      width: int, height: int) -> np.ndarray:
    """Camera stations around the LED board, well spread in depth, angle, roll and image position.

    Parameters
    ----------
    lf : LedFieldSpec
    T_world_board : (4, 4) float
    points_board : (K, 3) float
        LED coordinates in the board frame [m].
    intr, dist, width, height
        True camera model and image size (to keep every LED inside the image).

    Returns
    -------
    (count, 4, 4) float
        ``T_world_cam`` of each station.

    Notes
    -----
    Station j (of n): distance from a Weyl sequence over
    ``[distance_min_m, distance_max_m]``; viewing direction on a Fibonacci
    spiral over the cap of half-angle ``max_view_angle_rad`` about the board
    normal; roll cycling through ``rolls_rad``; the optical axis aimed at a
    board point offset along a Halton (2, 3) sequence so the board appears in
    different parts of the image (distortion is observed towards the edges),
    the offset shrunk until every LED is at least ``image_margin_px`` inside.
    Deterministic: no random numbers (seed sec. 3.2: 35 stations, rotated views).
    """
    from rimproc.camera import project

    st = lf.stations
    n = st.count
    golden = (np.sqrt(5.0) - 1.0) / 2.0
    R_b, c_b = T_world_board[:3, :3], T_world_board[:3, 3]
    pts_w = points_board @ R_b.T + c_b
    poses = []
    for j in range(n):
        frac = (0.5 + j * golden) % 1.0
        d = st.distance_min_m + (st.distance_max_m - st.distance_min_m) * frac
        theta = st.max_view_angle_rad * np.sqrt((j + 0.5) / n)
        phi = j * np.pi * (3.0 - np.sqrt(5.0))
        v_b = np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
        pos = c_b + d * (R_b @ v_b)
        roll = st.rolls_rad[j % len(st.rolls_rad)]
        hx, hy = 2.0 * _halton(j + 1, 2) - 1.0, 2.0 * _halton(j + 1, 3) - 1.0
        reach = 0.5 * d * (width / intr.fx)  # half the view width at the board [m]
        pose = None
        for scale in np.linspace(1.0, 0.0, 11):
            target = c_b + scale * reach * (hx * R_b[:, 0] + hy * R_b[:, 1]) * 0.6
            T = geo.look_at(pos, target, R_b[:, 1], roll)
            p_cam = (pts_w - T[:3, 3]) @ T[:3, :3]
            if np.any(p_cam[:, 2] <= 0):
                continue
            uv = project(p_cam, intr, dist)
            m = st.image_margin_px
            if np.all((uv[:, 0] >= m) & (uv[:, 0] <= width - 1 - m) & (uv[:, 1] >= m)
                      & (uv[:, 1] <= height - 1 - m)):
                pose = T
                break
        if pose is None:
            pose = geo.look_at(pos, c_b, R_b[:, 1], roll)
        poses.append(pose)
    return np.array(poses)


def _halton(i: int, base: int) -> float:
    f, r = 1.0, 0.0
    while i > 0:
        f /= base
        r += f * (i % base)
        i //= base
    return r


def _jittered(stations: np.ndarray, st, seed: int) -> np.ndarray:
    """Stations moved by N(0, jitter_m) per axis and turned by N(0, jitter_rad) per axis about their centres.

    A checkerboard's corners then fall on other sub-pixel phases at every seed, so that the
    renderer's sub-sampled square edges do not repeat the same small corner errors seed after seed.
    """
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng([int(seed), 0x57A7])
    out = stations.copy()
    for k in range(len(out)):
        dR = Rotation.from_rotvec(rng.normal(0.0, st.jitter_rad, 3)).as_matrix()
        out[k, :3, :3] = dR @ out[k, :3, :3]
        out[k, :3, 3] += rng.normal(0.0, st.jitter_m, 3)
    return out


def plan_frames(scene: Scene, intr=None, dist=None, width: int = 0, height: int = 0,
                max_frames: int | None = None, seed: int | None = None) -> FramePlan:
    """Frame times, sensor on-times, camera poses and steps of a scene.

    ``max_frames`` keeps the first N frames, or for the LED field the first N stations.
    The camera model is needed for the LED-field stations only; ``seed`` (default the
    scene's) draws the stations' jitter when the scene asks for one.
    """
    dt = 1.0 / scene.frame_rate_hz
    ref = None
    if scene.kind == "trackline":
        tl = scene.trackline
        steps = trackline_steps(tl)
        j = np.repeat(np.arange(steps), tl.frames_per_step)
        f = np.tile(np.arange(tl.frames_per_step), steps)
        t = j * (tl.frames_per_step * dt + tl.step_time_s) + f * dt
        ref = tl.start_m + j * tl.step_m
        step = j
        poses = np.array([_camera_pose(scene.camera, ti) for ti in t])
    elif scene.kind == "ledfield":
        lf = scene.ledfield
        st = lf.stations
        nst = st.count if max_frames is None else min(st.count, max_frames)
        T_wb = geo.board_pose(lf.center_m, lf.normal, lf.up)
        _, pts = led_layout(lf)
        if lf.checkerboard is not None:  # the whole board inside the image, not only its inner corners
            pts = np.vstack([pts, geo.checkerboard_outline(lf.checkerboard)])
        stations = ledfield_stations(lf, T_wb, pts, intr, dist, width, height)
        if st.jitter_m > 0 or st.jitter_rad > 0:
            stations = _jittered(stations, st, scene.seed if seed is None else seed)
        stations = stations[:nst]
        j = np.repeat(np.arange(nst), st.frames_per_station)
        f = np.tile(np.arange(st.frames_per_station), nst)
        t = j * st.station_interval_s + f * dt
        step = j
        poses = stations[j]
        max_frames = None
    else:
        n = scene.num_frames()
        t = np.arange(n) * dt
        step = np.zeros(n, dtype=int)
        poses = np.array([_camera_pose(scene.camera, ti) for ti in t])
        if scene.kind in ("wall", "warmup"):
            ref = np.full(n, scene.wall.distance_m)
    if max_frames is not None:
        t, step, poses = t[:max_frames], step[:max_frames], poses[:max_frames]
        ref = None if ref is None else ref[:max_frames]
    return FramePlan(np.asarray(t, float), scene.time_since_power_on_s + np.asarray(t, float),
                     np.asarray(poses, float), np.asarray(step, int),
                     None if ref is None else np.asarray(ref, float))


#: Overrides that describe one unit's true geometry, which its recordings do not know (they get
#: the datasheet's intrinsics and no distortion).
_UNIT_GEOMETRY = ("intrinsics", "distortion")


def build_sensor(scene: Scene):
    """The true sensor model of a scene and the nominal preset.

    Returns
    -------
    sensor : simbench.sensor.SensorModel
        Preset with the scene's overrides (effects off when ``effects: false``).
    nominal : simbench.sensor.SensorModel
        The preset with the overrides that change the camera's design (size, pixel pitch, focal
        length, modulation, integration time, ...), not those of this unit's true ``intrinsics``
        and ``distortion``: its size, rates and datasheet intrinsics go to the recording and
        ``/camera``, so a scene may model a camera other than the preset's (another resolution).

    Raises
    ------
    InputError
        Unknown preset, unknown override key or an override of the wrong type.
    """
    from rimproc.model import Distortion, Intrinsics
    from simbench.sensor import PRESETS, SensorModel

    spec = scene.sensor
    if spec.preset not in PRESETS:
        raise input_error(scene.path, f"sensor.preset: unknown preset {spec.preset!r} "
                                      f"(known: {', '.join(sorted(PRESETS))})")
    nominal = PRESETS[spec.preset]
    names = {f.name: f for f in dataclasses.fields(SensorModel)}
    kw = {}
    for k, v in spec.overrides.items():
        key = f"sensor.overrides.{k}"
        if k not in names or k == "name":
            raise input_error(scene.path, f"{key}: unknown key (allowed: "
                                          f"{', '.join(sorted(n for n in names if n != 'name'))})")
        cur = getattr(nominal, k)
        try:
            if isinstance(cur, (Intrinsics, Distortion)):
                if not isinstance(v, dict):
                    raise TypeError("expected a mapping")
                allowed = {f.name for f in dataclasses.fields(type(cur))}
                bad = set(v) - allowed
                if bad:
                    raise TypeError(f"unknown key {sorted(bad)[0]!r}")
                kw[k] = dataclasses.replace(cur, **{a: float(b) for a, b in v.items()})
            elif isinstance(cur, bool):
                if not isinstance(v, bool):
                    raise TypeError("expected true or false")
                kw[k] = v
            elif isinstance(cur, int):
                if isinstance(v, bool) or not isinstance(v, int):
                    raise TypeError("expected an integer")
                kw[k] = v
            elif isinstance(cur, float):
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise TypeError("expected a number")
                kw[k] = float(v)
            else:
                kw[k] = v
        except (TypeError, ValueError) as exc:
            raise input_error(scene.path, f"{key}: {exc}") from None
    sensor = nominal.replace(**kw) if kw else nominal
    design = {k: v for k, v in kw.items() if k not in _UNIT_GEOMETRY}
    nominal = nominal.replace(**design) if design else nominal
    if not spec.effects:
        sensor = sensor.with_effects_off()
    return sensor, nominal


def with_pixel_scale(scene: Scene, scale: float) -> Scene:
    """``scene`` seen by a camera of ``scale`` times its preset's resolution over the same view.

    The sensor gets ``scale`` times the columns, rows and focal length in pixels (pixels ``scale``
    times smaller, the same lens and distortion, the principal point at the same place in the
    view) and ``scale**2`` times the emitter power, so every pixel collects the emitter's light it
    did, with the same shot noise (the ambient light a pixel falls with its area): a finer camera
    of the same class, to check that processing does not hang
    on the SR-3000's pixel counts. The sizes, the pitch, the power and the true intrinsics are
    those of the scene's sensor (its overrides included) scaled.

    Parameters
    ----------
    scene : Scene
    scale : float
        Positive; the sizes are rounded to whole pixels.

    Returns
    -------
    Scene
    """
    if not scale > 0:
        raise ValueError(f"pixel scale must be positive, got {scale!r}")
    p, _ = build_sensor(scene)
    i = p.intrinsics
    over = {"width": int(round(p.width * scale)), "height": int(round(p.height * scale)),
            "pixel_pitch_m": p.pixel_pitch_m / scale, "emitter_power_w": p.emitter_power_w * scale * scale,
            "intrinsics": {"fx": i.fx * scale, "fy": i.fy * scale, "cx": (i.cx + 0.5) * scale - 0.5,
                           "cy": (i.cy + 0.5) * scale - 0.5, "skew": i.skew * scale}}
    sensor = dataclasses.replace(scene.sensor, overrides={**scene.sensor.overrides, **over})
    return dataclasses.replace(scene, sensor=sensor, name=f"{scene.name}_x{scale:g}")
