"""One person, one track: which of the tracks seen in a frame are a second track on a person already tracked.

The rules (the younger of two tracks ends):

* body centres closer than ``merge_m``;
* closer than ``merge_inside_m`` with more than ``merge_cover`` of the younger's box inside the
  older's (a second track on a part of the person, its centre offset by the part);
* boxes overlapping by more than ``merge_iou`` however far their centres (one visible body
  reported twice: a person wholly behind another has no box of their own).

Two tracks once seen in one frame with a gap between their boxes (``apart_px``) were two people:
the second and third rules then need their centres at the same range (within ``apart_depth_m``: a
person passing behind another overlaps them in the image from further away). Nor do the second and
third rules apply to two tracks each followed for ``merge_min_age_s`` whose velocities differ by
more than ``merge_speed_m_s``: one person has one velocity, and two people walking past each other
have opposite ones.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from rimproc.track.boxes import covered, iou

__all__ = ["duplicate_ids"]


def duplicate_ids(outputs: list, tracks: dict, params, t_s: float, to_cam: Callable) -> set[int]:
    """Ids of the tracks seen in a frame that are a second track on a person (see the module's rules).

    Parameters
    ----------
    outputs : list of rimproc.track.multi.TrackOutput
        The tracks seen in the frame.
    tracks : dict of int to rimproc.track.multi._Track
        Every live track by id (birth time, velocity, the tracks it was seen apart from).
    params : rimproc.track.params.TrackerParams
    t_s : float
        The frame's time [s].
    to_cam : callable
        A position of the tracks' frame to the camera frame (ranges).

    Returns
    -------
    set of int
    """
    p = params
    order = sorted(outputs, key=lambda o: (tracks[o.id].born_s, o.id))          # oldest first

    def same(o, k) -> bool:
        dist = float(np.linalg.norm(o.position_m - k.position_m))
        if dist < p.merge_m:
            return True
        a_part = dist < p.merge_inside_m and covered(o.box_px, [k.box_px]) > p.merge_cover
        if not (a_part or iou(o.box_px, k.box_px) > p.merge_iou):
            return False
        to, tk = tracks[o.id], tracks[k.id]
        if (min(t_s - to.born_s, t_s - tk.born_s) >= p.merge_min_age_s
                and float(np.linalg.norm(to.velocity_m_s - tk.velocity_m_s)) > p.merge_speed_m_s):
            return False
        if k.id in to.apart_from:
            depth = abs(float(np.linalg.norm(to_cam(o.position_m))) - float(np.linalg.norm(to_cam(k.position_m))))
            return depth < p.apart_depth_m
        return True

    kept: list = []
    for o in order:
        if not any(same(o, k) for k in kept):
            kept.append(o)
    return {o.id for o in outputs} - {k.id for k in kept}
