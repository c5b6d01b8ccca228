"""Pixel boxes of the tracker: overlap, coverage, containment and the window a track's particles see.

Boxes are inclusive pixel extents ``(u_min, v_min, u_max, v_max)``, as ``tracks.csv`` has them.
"""

from __future__ import annotations

import numpy as np

__all__ = ["iou", "window_mask", "connected_to", "covered", "inside"]


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """IoU of two inclusive pixel boxes (u_min, v_min, u_max, v_max)."""
    w = min(a[2], b[2]) - max(a[0], b[0]) + 1
    h = min(a[3], b[3]) - max(a[1], b[1]) + 1
    if w <= 0 or h <= 0:
        return 0.0
    area = lambda x: (x[2] - x[0] + 1) * (x[3] - x[1] + 1)  # noqa: E731
    return float(w * h / (area(a) + area(b) - w * h))


def window_mask(mask: np.ndarray, box: np.ndarray, margin: float) -> np.ndarray:
    """``mask`` where a pixel centre lies in ``box`` grown by ``margin`` of its width and height, else False."""
    grow = margin * np.array([box[2] - box[0], box[3] - box[1]])
    h, w = mask.shape
    u0, v0 = max(int(np.ceil(box[0] - grow[0])), 0), max(int(np.ceil(box[1] - grow[1])), 0)
    u1, v1 = min(int(np.floor(box[2] + grow[0])), w - 1), min(int(np.floor(box[3] + grow[1])), h - 1)
    out = np.zeros_like(mask, dtype=bool)
    if u1 >= u0 and v1 >= v0:
        out[v0:v1 + 1, u0:u1 + 1] = mask[v0:v1 + 1, u0:u1 + 1]
    return out


def connected_to(mask: np.ndarray, own: np.ndarray) -> np.ndarray:
    """The pieces of ``mask`` (8-connected) that touch ``own`` or lie next to it (``own`` itself excluded).

    A Condensation track's window holds, besides its own cluster, foreground no cluster took: the
    person's own thin parts, but also flying pixels at the silhouette of someone nearer (their
    range lies between that person's and the background's, so they pass the window's range test)
    and pieces of a person behind. Only the pieces attached to the track's own cluster are its person.
    """
    from scipy import ndimage

    eight = np.ones((3, 3), bool)
    extra = mask & ~own
    comp, n = ndimage.label(extra, structure=eight)
    if n == 0:
        return np.zeros_like(extra)
    hit = np.unique(comp[ndimage.binary_dilation(own, structure=eight) & extra])
    return np.isin(comp, hit[hit > 0])


def covered(box: np.ndarray, others: list) -> float:
    """Fraction of the pixels of ``box`` that lie inside at least one of the boxes ``others``."""
    if not others:
        return 0.0
    u0, v0, u1, v1 = (int(round(x)) for x in box)
    if u1 < u0 or v1 < v0:
        return 0.0
    hit = np.zeros((v1 - v0 + 1, u1 - u0 + 1), bool)
    for b in others:
        a0, b0 = max(int(round(b[0])), u0) - u0, max(int(round(b[1])), v0) - v0
        a1, b1 = min(int(round(b[2])), u1) - u0, min(int(round(b[3])), v1) - v0
        if a1 >= a0 and b1 >= b0:
            hit[b0:b1 + 1, a0:a1 + 1] = True
    return float(hit.mean())


def inside(box: np.ndarray, u: float, v: float) -> bool:
    """Whether the point (u, v) lies in ``box``."""
    return box[0] <= u <= box[2] and box[1] <= v <= box[3]
