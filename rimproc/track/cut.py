"""Body heights of people cut by the image border, completed offline from the frames where they are wholly in view.

A person entering or leaving at the image's side or top shows only the part of the body
still in view, and the top of that part is not the head, so the body centre's height taken
from it is too low (by up to 0.4 m on the first frames of a person walking in). The online
tracker keeps a track's height once it has seen the person whole
(:class:`rimproc.track.multi.MultiTracker`), but a person born at the border has not been
seen whole yet. Offline, after the whole recording, every track's frames in full view give
its height, and each frame where its box touches the image's side or top (within a margin:
the median filter and the border's mixed pixels take a leaving body's outermost columns)
takes it.

The horizontal position is left as measured here: moving the centre out by half the width out
of view (from the track's width in full view) helped a person walking straight out of the side
but moved people leaving at an angle, or turning, too far (three people crossing: 3D RMSE
worst 0.089 -> 0.092 m over 5 seeds), so it is not done. The runner's smoother gives those
frames little weight instead (:func:`rimproc.track.runner.smooth_rows`).

The box of a person cut by the image's side reaches the side, since the body goes on beyond the
image; the measured box often stops a pixel or two short, as the median filter gives the body's
outermost pixels the range of the background beside them and the border's pixels, which see
little light, are noisy. :func:`to_border` takes a box within the margin to the side.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

__all__ = ["at_side", "complete_cut_rows", "to_border"]


def at_side(box_px: np.ndarray, width_px: int, margin_px: float = 0) -> np.ndarray:
    """Whether boxes (n, 4: u_min, v_min, u_max, v_max) lie within ``margin_px`` of the image's left or right side."""
    box = np.asarray(box_px, float).reshape(-1, 4)
    return (box[:, 0] <= margin_px) | (box[:, 2] >= width_px - 1 - margin_px)


def complete_cut_rows(rows: list, width_px: int, height_px: int, margin_px: int = 0) -> list:
    """Rows whose body centres take the track's height in full view where their boxes touch the image's side or top.

    Parameters
    ----------
    rows : list of rimproc.track.runner.TrackRow
    width_px, height_px : int
        Image size [px].
    margin_px : int
        A box within this many pixels of the side or top counts as touching it (the range
        image's median filter and the mixed pixels at the border take the outermost columns
        of a body leaving the view).

    Returns
    -------
    list of TrackRow
        The rows in their order. Only rows in the world frame (z up: a height) change; a track
        never seen wholly in view keeps its rows.
    """
    if not rows:
        return []
    box = np.array([r.box_px for r in rows], float)
    pos = np.array([r.position_m for r in rows], float)
    ids = np.array([r.id for r in rows])
    world = np.array([r.frame_name == "world" for r in rows])
    m = float(margin_px)
    side_or_top = at_side(box, width_px, m) | (box[:, 1] <= m)
    whole = ~side_or_top & (box[:, 3] < height_px - 1 - m) & world & np.all(np.isfinite(pos), axis=1)
    out = list(rows)
    for tid in np.unique(ids):
        mine = ids == tid
        if not np.any(mine & whole):
            continue
        height_m = float(np.median(pos[mine & whole, 2]))
        for k in np.flatnonzero(mine & world & side_or_top):
            out[k] = replace(rows[k], position_m=(rows[k].position_m[0], rows[k].position_m[1], height_m))
    return out


def to_border(rows: list, width_px: int, height_px: int, margin_px: int) -> list:
    """Rows whose boxes within ``margin_px`` of an image side reach that side.

    Parameters
    ----------
    rows : list of rimproc.track.runner.TrackRow
    width_px, height_px : int
        Image size [px].
    margin_px : int
        A box this close to a side [px] (and not at it) is taken to it.

    Returns
    -------
    list of TrackRow
        The rows in their order; only boxes change.
    """
    out = []
    for r in rows:
        u0, v0, u1, v1 = r.box_px
        box = (0.0 if u0 <= margin_px else u0, 0.0 if v0 <= margin_px else v0,
               width_px - 1.0 if u1 >= width_px - 1 - margin_px else u1,
               height_px - 1.0 if v1 >= height_px - 1 - margin_px else v1)
        out.append(r if box == tuple(r.box_px) else replace(r, box_px=box))
    return out
