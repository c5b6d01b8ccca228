"""Body centres of people cut by the image border, completed offline from the frames where they are wholly in view.

A person entering or leaving at the image's side shows only the part of the body still in
view: the mean of its pixels lies towards the image's inside, by half the width that is out
of view, and the top of the visible part (cut by the side or the top) is not the head, so
the height taken from it is too low. The online tracker keeps a track's height once it has
seen the person whole (:meth:`rimproc.track.multi.MultiTracker`), but a person born at the
border has not been seen whole yet, and nothing online knows the width that is out of view.
Offline, after the whole recording, every track's frames in full view give its height and
its width; in each frame where its box touches the image's side or top the body centre
takes that height, and where the box touches one side and is narrower than the person, the
centre moves out by half the missing width, horizontally and across the line of sight.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

__all__ = ["complete_cut_rows"]


def _camera(T_world_cam: np.ndarray, frame: int) -> np.ndarray:
    return T_world_cam[frame] if T_world_cam.ndim == 3 else T_world_cam


def complete_cut_rows(rows: list, width_px: int, height_px: int, T_world_cam: np.ndarray | None,
                      fx: float) -> list:
    """Rows whose body centres are completed where their boxes touch the image's side or top.

    Parameters
    ----------
    rows : list of rimproc.track.runner.TrackRow
    width_px, height_px : int
        Image size [px].
    T_world_cam : (4, 4) or (T, 4, 4) float or None
        Camera pose (the world's z axis up); None (positions in the camera frame) returns the
        rows unchanged.
    fx : float
        Horizontal focal length [px] (box widths in metres at the person's range).

    Returns
    -------
    list of TrackRow
        The rows in their order; a track never seen wholly in view keeps its rows.
    """
    if T_world_cam is None or not rows:
        return list(rows)
    T_world_cam = np.asarray(T_world_cam, float)
    box = np.array([r.box_px for r in rows], float)
    pos = np.array([r.position_m for r in rows], float)
    ids = np.array([r.id for r in rows])
    world = np.array([r.frame_name == "world" for r in rows])
    left, right = box[:, 0] <= 0, box[:, 2] >= width_px - 1
    top, bottom = box[:, 1] <= 0, box[:, 3] >= height_px - 1
    cam = np.array([_camera(T_world_cam, r.frame)[:3, 3] for r in rows])
    x_axis = np.array([_camera(T_world_cam, r.frame)[:3, 0] for r in rows])
    range_m = np.linalg.norm(pos - cam, axis=1)
    width_m = (box[:, 2] - box[:, 0] + 1) * range_m / fx
    whole = ~(left | right | top | bottom) & world & np.all(np.isfinite(pos), axis=1)
    out = list(rows)
    for tid in np.unique(ids):
        mine = ids == tid
        if not np.any(mine & whole):
            continue
        height_m = float(np.median(pos[mine & whole, 2]))
        person_m = float(np.median(width_m[mine & whole]))
        for k in np.flatnonzero(mine & world & (left | right | top)):
            p = pos[k].copy()
            p[2] = height_m
            if left[k] != right[k] and width_m[k] < person_m:
                across = x_axis[k].copy()
                across[2] = 0.0
                norm = float(np.linalg.norm(across))
                if norm > 0:
                    p += (1.0 if right[k] else -1.0) * 0.5 * (person_m - width_m[k]) * across / norm
            out[k] = replace(rows[k], position_m=tuple(float(c) for c in p))
    return out
