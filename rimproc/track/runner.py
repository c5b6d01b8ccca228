"""Run a tracker over a recording and write TRACKS_DIR (MOTChallenge tracks.csv, trajectories_3d.csv, plots).

Files written (each atomically):

* ``tracks.csv`` -- MOTChallenge 2D rows ``frame,id,bb_left,bb_top,bb_w,bb_h,conf,-1,-1,-1``
  (frames 1-based; a box covering pixel centres u_min..u_max has
  ``bb_left = u_min`` and ``bb_w = u_max - u_min + 1``; the world columns are -1
  as MOTChallenge 2D files have them, so TrackEval and motmetrics read the file unchanged).
* ``trajectories_3d.csv`` -- ``frame,time_s,id,x_m,y_m,z_m,frame_name``: the body
  centre [m] in the world frame when the camera pose is known, else the camera frame.
* ``trajectories.png`` and ``overlay.gif`` (see :mod:`rimproc.plots_tracking`).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from rimproc.errors import input_error
from rimproc.flags import TRACK_DEFAULT_SKIP, skip_flagged
from rimproc.io import Recording, atomic_output
from rimproc.model import Distortion, Intrinsics
from rimproc.track.background import Background, OnlineBackground, background_from_frames
from rimproc.track.cut import at_side, complete_cut_rows, to_border
from rimproc.track.floor import floor_pose
from rimproc.track.multi import MultiTracker, TrackerParams
from rimproc.track.pixel_scale import scaled_to_camera

__all__ = ["TrackRow", "read_distance", "run_tracker", "write_track_files", "read_mot", "camera_pose",
           "background_frames_of"]


@dataclass(frozen=True)
class TrackRow:
    """One output row: a track in a frame."""

    frame: int           # 0-based frame index
    time_s: float
    id: int
    box_px: tuple        # u_min, v_min, u_max, v_max [px]
    confidence: float
    position_m: tuple    # (x, y, z) [m] in ``frame_name``
    frame_name: str      # "world" or "camera"


def median_filtered(distance_m: np.ndarray, size_px: int) -> np.ndarray:
    """``size x size`` median filter of a range image [m]; invalid (NaN) pixels stay invalid.

    Invalid neighbours are left out of a pixel's median (``scipy.ndimage.generic_filter``
    would be exact but slow: they are replaced by the pixel's own value instead).
    """
    from scipy import ndimage

    if size_px <= 1:
        return distance_m
    bad = ~np.isfinite(distance_m)
    filled = np.where(bad, ndimage.median_filter(np.nan_to_num(distance_m, nan=0.0), size_px), distance_m)
    out = ndimage.median_filter(filled, size_px, mode="nearest")
    out[bad] = np.nan
    return out


def read_distance(rec: Recording, batch: int = 64, median_px: int = 1, with_raw: bool = False,
                  correction=None, skip_flags: int = TRACK_DEFAULT_SKIP, frames=None,
                  unwrap_below_m: float | None = None):
    """Yield ``(index, distance_m (H, W))`` of every frame: /distance, or /raw decoded.

    Where the recording has ``/flags``, pixels with any ``skip_flags`` bit are
    NaN (before the median filter; 0 keeps them).

    ``median_px`` > 1 applies :func:`median_filtered` to every frame;
    ``with_raw`` yields ``(index, filtered, unfiltered)``. ``correction``, a
    pair ``(CorrectionTables, time since power-on (T,) [s] or None)`` (see
    :mod:`rimproc.correct`), applies a distance calibration first (warm-up,
    cyclic error, FPN, reflectivity with the amplitude when there is one).
    ``frames`` (increasing indices): only these frames are decoded, corrected
    and yielded. ``unwrap_below_m``: a reading below this [m] is a surface beyond the
    unambiguous range of the recording's modulation frequency and gets that range added
    (nothing in view is nearer than this; None, or an unknown frequency: no unwrapping).
    """
    chosen = None if frames is None else np.asarray(frames, dtype=int)
    wrap_m = None
    if unwrap_below_m is not None and np.isfinite(rec.sensor.modulation_hz) and rec.sensor.modulation_hz > 0:
        from rimproc.calib.distance.models import unambiguous_range_m

        wrap_m = unambiguous_range_m(float(rec.sensor.modulation_hz))

    def blocks(name):
        """(frame indices, their rows of ``name``), a block of up to ``batch`` frames at a time."""
        for start in range(0, rec.num_frames, batch):
            stop = min(start + batch, rec.num_frames)
            idx = np.arange(start, stop) if chosen is None else chosen[(chosen >= start) & (chosen < stop)]
            if idx.size:
                yield idx, np.asarray(rec.read(name, slice(start, stop)))[idx - start], slice(start, stop)

    def items(idx, dist, amp):
        if correction is not None:
            from rimproc.correct import correct_distance

            tables, t_on = correction
            t = None if t_on is None else np.asarray(t_on, dtype=np.float64)[idx]
            dist = correct_distance(np.asarray(dist, dtype=np.float64),
                                    None if amp is None else np.asarray(amp, dtype=np.float64), t, tables)
        for i, frame in zip(idx, dist):
            frame = np.asarray(frame, dtype=np.float64)
            if wrap_m is not None:
                frame = np.where(frame < unwrap_below_m, frame + wrap_m, frame)
            filt = median_filtered(frame, median_px)
            yield (int(i), filt, frame) if with_raw else (int(i), filt)

    def flagged(block, idx, rows):
        if rec.flags is None or not skip_flags:
            return block
        return skip_flagged(block, np.asarray(rec.read("flags", rows))[idx - rows.start], skip_flags)

    if rec.distance is not None:
        for idx, block, rows in blocks("distance"):
            amp = None
            if correction is not None and rec.amplitude is not None:
                amp = np.asarray(rec.amplitude[rows])[idx - rows.start]
            yield from items(idx, flagged(block, idx, rows), amp)
        return
    from rimproc.decode import DecodeParams, decode

    params = DecodeParams(modulation_hz=rec.sensor.modulation_hz)
    for idx, block, rows in blocks("raw"):
        dec = decode(block, params)
        dist = np.where(dec.valid, dec.distance_m, np.nan)
        yield from items(idx, flagged(dist, idx, rows), dec.amplitude)


def _background(rec: Recording, params: TrackerParams, first_frames: int | None, correction=None,
                skip_flags: int = TRACK_DEFAULT_SKIP) -> Background:
    if first_frames:
        acc = OnlineBackground((rec.height, rec.width), params.background.min_sigma_m)
        for i, frame in read_distance(rec, median_px=params.median_px, correction=correction, skip_flags=skip_flags,
                                      unwrap_below_m=params.unwrap_below_m):
            if i >= first_frames:
                break
            acc.update(frame)
        return acc.result()
    chosen = background_frames_of(rec.num_frames, rec.height, rec.width, params)
    stack = np.zeros((len(chosen), rec.height, rec.width))
    for k, (_, f) in enumerate(read_distance(rec, median_px=params.median_px, correction=correction,
                                             skip_flags=skip_flags, frames=chosen,
                                             unwrap_below_m=params.unwrap_below_m)):
        stack[k] = f
    return background_from_frames(stack, params.background)


#: Float64 copies of its frames the background estimate holds at its peak, the stack included
#: (measured with tracemalloc: 6.4 besides the stack).
BACKGROUND_COPIES = 8


def background_frames_of(num_frames: int, height: int, width: int, params: TrackerParams) -> np.ndarray:
    """The frames (indices) a recording's background is estimated from: all, or as many as
    ``params.background_max_frames`` and ``params.background_memory_bytes`` allow (at least
    ``params.background_min_frames``), spread evenly over it.

    The far mode is a share of each pixel's time, which an even subsample keeps.
    """
    if num_frames <= 0:
        return np.zeros(0, int)
    fit = int(params.background_memory_bytes // (BACKGROUND_COPIES * 8 * max(height * width, 1)))
    n = min(num_frames, params.background_max_frames, max(fit, params.background_min_frames))
    return np.unique(np.linspace(0, num_frames - 1, n).round().astype(int))


def camera_pose(rec: Recording) -> np.ndarray | None:
    """The camera pose ``T_world_cam`` of each frame, (T, 4, 4), from ``/meta/camera_pose``; None when unknown."""
    if rec.has_meta("camera_pose"):
        pose = np.asarray(rec.read("meta/camera_pose"), dtype=float)
        if pose.shape != (rec.num_frames, 4, 4):
            raise input_error(rec.path, f"/meta/camera_pose has shape {pose.shape}, expected "
                                        f"{(rec.num_frames, 4, 4)}")
        return pose
    return None


def run_tracker(rec: Recording, params: TrackerParams, rng: np.random.Generator,
                    intrinsics: Intrinsics | None = None, distortion: Distortion | None = None,
                    T_world_cam: np.ndarray | None = None, background_frames: int | None = None,
                    progress: Callable | None = None, correction=None,
                    skip_flags: int = TRACK_DEFAULT_SKIP) -> tuple[list[TrackRow], Background]:
    """Track the people of a recording.

    Parameters
    ----------
    rec : Recording
    params : TrackerParams
        Its pixel quantities are scaled to the camera's focal length
        (:func:`rimproc.track.pixel_scale.scaled_to_camera`).
    rng : numpy.random.Generator
    intrinsics, distortion : optional
        Calibrated camera model; default the recording's ``/camera``.
    T_world_cam : (4, 4) or (T, 4, 4) float, optional
        Camera pose; default ``/meta/camera_pose`` when present (see
        :func:`camera_pose`), else positions stay in the camera frame (tracked over the floor
        found in the background, :func:`rimproc.track.floor.floor_pose`, when
        ``params.floor_from_background`` and there is one).
    background_frames : int, optional
        Build the background online from the first N frames (an empty scene)
        instead of the seed's mean and variance over the whole sequence.
    progress : callable, optional
        Wraps the frame iterator (e.g. tqdm).
    correction : (CorrectionTables, (T,) float or None), optional
        Distance calibration applied to every frame (see :func:`read_distance`).
    skip_flags : int
        ``/flags`` bits whose pixels are left out (NaN; see :func:`read_distance`).

    Returns
    -------
    (list of TrackRow, Background)
    """
    intr = intrinsics or rec.sensor.intrinsics
    if intr is None:
        raise input_error(rec.path, "has no /camera intrinsics; give --calibration")
    dist = distortion or rec.sensor.distortion
    params = scaled_to_camera(params, intr.fx)
    if T_world_cam is not None:
        T_world_cam = np.asarray(T_world_cam, float)
    else:
        T_world_cam = camera_pose(rec)
    background = _background(rec, params, background_frames, correction, skip_flags)
    tracker = MultiTracker(background, intr, dist, params, rng)
    floor = None
    if T_world_cam is None and params.floor_from_background:
        floor = floor_pose(background.mean_m, tracker.rays_cam)
        T_world_cam = floor
    rows: list[TrackRow] = []
    frames = read_distance(rec, median_px=params.median_px, with_raw=True, correction=correction,
                           skip_flags=skip_flags, unwrap_below_m=params.unwrap_below_m)
    if progress is not None:
        frames = progress(frames)
    for i, frame, raw in frames:
        t = float(rec.time_s[i])
        pose = None if T_world_cam is None else (T_world_cam[i] if T_world_cam.ndim == 3 else T_world_cam)
        for out in tracker.step(t, frame, pose, raw if params.median_px > 1 else None):
            rows.append(TrackRow(i, t, out.id, tuple(float(b) for b in out.box_px), out.confidence,
                                 tuple(float(c) for c in out.position_m), out.frame_name))
    if params.to_border:
        rows = to_border(rows, rec.width, rec.height, margin_px=params.median_px // 2 + 1)
    if params.complete_cut:
        rows = complete_cut_rows(rows, rec.width, rec.height, margin_px=params.median_px // 2 + 1)
    if params.smooth_accel_m_s2 is not None:
        rows = smooth_rows(rows, params.smooth_accel_m_s2, params.smooth_meas_sigma_m, params.smooth_side_sigma_m,
                           rec.width, params.median_px // 2 + 1, rec.num_frames, params.smooth_side_window_s,
                           params.smooth_side_reach_m)
    if floor is not None:
        # the floor's frame is the tracker's own (its x, y origin is arbitrary): positions go out in the camera's
        R, t = floor[:3, :3], floor[:3, 3]
        rows = [replace(r, position_m=tuple(float(c) for c in R.T @ (np.asarray(r.position_m) - t)),
                        frame_name="camera") for r in rows]
    return rows, background


def crossing_rows(frames: np.ndarray, cut: np.ndarray, time_s: np.ndarray, num_frames: int,
                  window_s: float) -> np.ndarray:
    """Which of a track's rows show the person walking in or out of the image's side.

    The rows cut by the side (``cut``) in the unbroken run that starts the track, when it starts
    after the recording's first frame (the person walked in), or ends it, when it ends before the
    last (the person walked out), and within ``window_s`` [s] of its start or end. A person cut
    by the side when the recording starts or ends, or for longer (standing or walking along the
    side), is not walking in or out there.
    """
    out = np.zeros(len(frames), bool)
    n = len(frames)
    if n and frames[0] > 0:
        k = 0
        while k < n and cut[k] and time_s[k] - time_s[0] <= window_s:
            out[k] = True
            k += 1
    if n and frames[-1] < num_frames - 1:
        k = n - 1
        while k >= 0 and cut[k] and time_s[-1] - time_s[k] <= window_s:
            out[k] = True
            k -= 1
    return out


def smooth_rows(rows: list[TrackRow], accel_sigma_m_s2: float, meas_sigma_m: float,
                side_sigma_m: float | None = None, width_px: int = 0, margin_px: int = 0,
                num_frames: int = 0, side_window_s: float = 0.6, side_reach_m: float = 0.25) -> list[TrackRow]:
    """Rows with each track's 3D positions replaced by their RTS-smoothed values (boxes unchanged).

    With ``side_sigma_m``, a row of a person walking in or out of the image's left or right side
    (:func:`crossing_rows`: the box within ``margin_px`` of the side of an image ``width_px``
    wide, at the start or end of a track within a recording of ``num_frames``) is a measurement
    of that standard deviation [m] instead of ``meas_sigma_m``: its centre is that of the part in
    view, not of the body. That is on the floor plane (world x, y; the camera's x, z without a
    pose); the height keeps ``meas_sigma_m``, since the track keeps the height it had in full view
    while cut (a runner's bobbing velocity had carried it 0.2-0.3 m down). Its smoothed centre
    stays within ``side_reach_m`` of the measured one (the part in view lies within half a body's
    width of the body's axis), so that a poor velocity does not carry it away.
    """
    from dataclasses import replace

    from rimproc.track.trajectory import smooth_trajectory

    out = list(rows)
    by_id: dict[int, list[int]] = {}
    for k, r in enumerate(rows):
        by_id.setdefault(r.id, []).append(k)
    for idx in by_id.values():
        t = np.array([rows[k].time_s for k in idx])
        p = np.array([rows[k].position_m for k in idx])
        ok = np.all(np.isfinite(p), axis=1)
        if ok.sum() < 3:
            continue
        sigma = np.full((len(idx), 3), float(meas_sigma_m))
        crossing = np.zeros(len(idx), bool)
        if side_sigma_m is not None:
            cut = at_side(np.array([rows[k].box_px for k in idx], float), width_px, margin_px)
            frames = np.array([rows[k].frame for k in idx])
            crossing = crossing_rows(frames, cut, t, num_frames, side_window_s)
            floor_axes = [0, 1] if rows[idx[0]].frame_name == "world" else [0, 2]
            sigma[np.ix_(crossing, floor_axes)] = side_sigma_m
        sm = smooth_trajectory(t[ok], p[ok], accel_sigma_m_s2, sigma[ok])
        off = sm - p[ok]
        reach = np.linalg.norm(off, axis=1)
        far = crossing[ok] & (reach > side_reach_m)
        sm[far] = p[ok][far] + off[far] * (side_reach_m / reach[far])[:, None]
        for k, s in zip(np.asarray(idx)[ok], sm):
            out[k] = replace(rows[k], position_m=tuple(float(c) for c in s))
    return out


def write_track_files(rows: list[TrackRow], tracks_dir: Path, params: TrackerParams | None = None) -> dict[str, Path]:
    """Write ``tracks.csv`` (MOTChallenge) and ``trajectories_3d.csv``; returns their paths."""
    tracks_dir = Path(tracks_dir)
    tracks_dir.mkdir(parents=True, exist_ok=True)
    paths = {"tracks": tracks_dir / "tracks.csv", "trajectories": tracks_dir / "trajectories_3d.csv"}
    with atomic_output(paths["tracks"]) as tmp, open(tmp, "w", newline="") as fh:
        wr = csv.writer(fh)
        for r in rows:
            u0, v0, u1, v1 = r.box_px
            wr.writerow([r.frame + 1, r.id, f"{u0:.3f}", f"{v0:.3f}", f"{u1 - u0 + 1:.3f}", f"{v1 - v0 + 1:.3f}",
                         f"{r.confidence:.4f}", -1, -1, -1])
    with atomic_output(paths["trajectories"]) as tmp, open(tmp, "w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["frame", "time_s", "id", "x_m", "y_m", "z_m", "frame_name"])
        for r in rows:
            wr.writerow([r.frame + 1, f"{r.time_s:.6f}", r.id, *(f"{c:.4f}" for c in r.position_m), r.frame_name])
    if params is not None:
        paths["params"] = tracks_dir / "params.json"
        with atomic_output(paths["params"]) as tmp:
            Path(tmp).write_text(json.dumps(asdict(params), indent=2, default=float) + "\n")
    return paths


#: Largest frame number a MOTChallenge file may hold (frames are 1-based whole numbers).
MOT_MAX_FRAME = 2**31 - 1


def read_mot(path) -> np.ndarray:
    """Read a MOTChallenge file into an (n, 10) float array (frame, id, left, top, w, h, conf, x, y, z).

    Raises
    ------
    InputError
        Missing file, rows that are not numbers or have fewer than 6 columns,
        a frame number that is not a whole number in 1..:data:`MOT_MAX_FRAME`,
        an id that is not a whole number, a non-finite box or confidence, a
        negative box size, or an id given twice in one frame. Memory is
        proportional to the rows.
    """
    path = Path(path)
    if not path.is_file():
        raise input_error(path, "no such file" if not path.exists() else "is not a file")
    rows = []
    seen: set[tuple[float, float]] = set()
    try:
        with open(path, newline="") as fh:
            for k, line in enumerate(csv.reader(fh), start=1):
                if not line or not "".join(line).strip():
                    continue
                try:
                    vals = [float(x) for x in line]
                except ValueError:
                    raise input_error(path, f"line {k}: not a MOTChallenge row of numbers: "
                                            f"{','.join(line)[:60]}") from None
                if len(vals) < 6:
                    raise input_error(path, f"line {k}: {len(vals)} columns, MOTChallenge rows have at least 6")
                row = vals[:10] + [np.nan] * (10 - len(vals[:10]))
                _check_mot_row(path, k, row, len(vals) >= 7)
                if (row[0], row[1]) in seen:
                    raise input_error(path, f"line {k}: id {row[1]:g} occurs twice in frame {row[0]:g}")
                seen.add((row[0], row[1]))
                rows.append(row)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise input_error(path, f"not a MOTChallenge text file ({type(exc).__name__})") from None
    return np.array(rows, dtype=float).reshape(-1, 10)


def _check_mot_row(path, k: int, row: list, has_conf: bool) -> None:
    frame, ident = row[0], row[1]
    if not (math.isfinite(frame) and frame.is_integer() and 1 <= frame <= MOT_MAX_FRAME):
        raise input_error(path, f"line {k}: frame {frame!r} is not a whole number from 1 to {MOT_MAX_FRAME}")
    if not (math.isfinite(ident) and ident.is_integer() and abs(ident) <= MOT_MAX_FRAME):
        raise input_error(path, f"line {k}: id {ident!r} is not a whole number")
    box = row[2:7] if has_conf else row[2:6]
    if not all(math.isfinite(v) for v in box):
        raise input_error(path, f"line {k}: box and confidence must be finite numbers")
    if row[4] < 0 or row[5] < 0:
        raise input_error(path, f"line {k}: negative box width or height")
