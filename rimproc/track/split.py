"""Split a cluster that holds several tracked people: k-means on the floor plane seeded by their predictions.

Two people at a similar range who walk side by side, or who cross, touch in the
range image and the threshold filter's range-continuity clustering
(:func:`rimproc.track.threshold.find_clusters`) makes one cluster of them. When
the predicted body centres of two or more tracks all fall on one cluster, its
pixels are divided between those tracks: every pixel's 3D point goes to the
nearest centre in the horizontal plane (the world's x, y, z up; the camera's x,
z without a pose), the centres start at the tracks' predictions moved towards
the camera by the body depth (the visible surface) and move to their points'
means (Lloyd's k-means, a few iterations). A part too small to be a person
(the track is hidden behind the other one) is no part; the split is kept only
when at least two parts remain and their centres are apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rimproc.track.threshold import Cluster

__all__ = ["SplitParams", "floor_xy", "split_cluster"]


@dataclass(frozen=True)
class SplitParams:
    """Choices of the split.

    Attributes
    ----------
    min_separation_m : float
        Predictions closer than this on the floor are one person (no split),
        and so are parts whose centres end up closer.
    iterations : int
        Lloyd iterations.
    min_part_fraction : float
        A part keeps at least this share of the cluster's pixels (and the
        threshold filter's ``min_pixels // 2``), else that track gets none.
    wide_m : float
        A cluster wider than this across the line of sight [m] is tried as
        people side by side (:func:`split_wide`); one person swinging their
        arms is 0.35-0.65 m wide.
    head_dip_m : float or None
        The parts of :func:`split_wide` are people only when each has a head: between
        the tops of neighbouring parts the cluster's height profile across the line of
        sight dips at least this far [m] below the lower top (the neck and shoulders
        between two heads, or the gap between two people). A striding person split
        front and back has one head: the profile falls from it without a dip. None: no test
        (the tracker's choice where two or more tracks' predictions fall on the cluster).
    """

    min_separation_m: float = 0.25
    iterations: int = 6
    min_part_fraction: float = 0.12
    wide_m: float = 0.7
    head_dip_m: float | None = 0.2


def floor_xy(points_cam: np.ndarray, T_world_cam: np.ndarray | None) -> np.ndarray:
    """Horizontal coordinates (n, 2) [m] of camera-frame points: world x, y with a pose, else camera x, z."""
    p = np.asarray(points_cam, float)
    if T_world_cam is None:
        return p[..., [0, 2]]
    return (p @ T_world_cam[:3, :3].T + T_world_cam[:3, 3])[..., :2]


def split_cluster(cluster: Cluster, distance_m: np.ndarray, rays_cam: np.ndarray, seeds_xy: np.ndarray,
                  T_world_cam: np.ndarray | None, body_depth_m: float, min_pixels: int,
                  params: SplitParams = SplitParams()) -> list[Cluster | None] | None:
    """Divide one cluster between k >= 2 predicted people.

    Parameters
    ----------
    cluster : Cluster
    distance_m : (H, W) float
        The range image the cluster was found in [m].
    rays_cam : (H, W, 3) float
        Unit rays of the pixels (camera frame).
    seeds_xy : (k, 2) float
        Predicted body centres on the floor plane (see :func:`floor_xy`) [m].
    T_world_cam : (4, 4) float or None
        Camera pose (the seeds move towards the camera by ``body_depth_m``).
    body_depth_m : float
    min_pixels : int
        The threshold filter's smallest cluster; a part needs half of it.
    params : SplitParams

    Returns
    -------
    list of Cluster or None, or None
        One entry a seed (None: no part for that seed), or None when the
        cluster is not split (fewer than two parts, or parts too close).
    """
    seeds = np.asarray(seeds_xy, float)
    k = len(seeds)
    if k < 2:
        return None
    gap = np.linalg.norm(seeds[:, None] - seeds[None], axis=-1) + np.eye(k) * 1e9
    if gap.min() < params.min_separation_m:
        return None
    vv, uu = cluster.pixels[:, 0], cluster.pixels[:, 1]
    r = distance_m[vv, uu]
    pts = rays_cam[vv, uu] * r[:, None]
    xy = floor_xy(pts, T_world_cam)
    camera_xy = np.zeros(2) if T_world_cam is None else T_world_cam[:2, 3]
    return _lloyd(cluster, pts, xy, seeds, camera_xy, body_depth_m, min_pixels, distance_m, params)


def _lloyd(cluster, pts, xy, seeds, camera_xy, body_depth_m, min_pixels, distance_m, params):
    """k-means of the points' floor coordinates from the seeds; the parts, or None (see :func:`split_cluster`)."""
    centres = seeds.copy()
    away = centres - np.asarray(camera_xy, float)
    n = np.linalg.norm(away, axis=1, keepdims=True)
    centres = centres - body_depth_m * away / np.maximum(n, 1e-9)
    lab = np.zeros(len(xy), int)
    for _ in range(params.iterations):
        lab = np.argmin(((xy[:, None, :] - centres[None]) ** 2).sum(-1), axis=1)
        for c in range(len(centres)):
            if np.any(lab == c):
                centres[c] = xy[lab == c].mean(axis=0)
    need = max(min_pixels // 2, int(params.min_part_fraction * len(xy)), 1)
    parts: list[Cluster | None] = []
    for c in range(len(centres)):
        sel = lab == c
        if sel.sum() < need:
            parts.append(None)
            continue
        pix = cluster.pixels[sel]
        parts.append(Cluster(np.array([pix[:, 1].min(), pix[:, 0].min(), pix[:, 1].max(), pix[:, 0].max()], float),
                             pix, float(np.median(distance_m[pix[:, 0], pix[:, 1]])), pts[sel].mean(axis=0)))
    kept = [c for c, p in enumerate(parts) if p is not None]
    if len(kept) < 2:
        return None
    kc = centres[kept]
    gap = np.linalg.norm(kc[:, None] - kc[None], axis=-1) + np.eye(len(kept)) * 1e9
    if gap.min() < params.min_separation_m:
        return None
    return parts


def split_wide(cluster: Cluster, distance_m: np.ndarray, rays_cam: np.ndarray, T_world_cam: np.ndarray | None,
               max_width_m: float, min_pixels: int, params: SplitParams = SplitParams(),
               min_extent_ratio: float = 0.7) -> list[Cluster] | None:
    """Split a cluster wider than one person into people standing side by side (no track needed).

    The points' floor coordinates across the line of sight span more than
    ``max_width_m`` (2nd to 98th percentile): k = 2 or 3 parts (by width) are
    made by k-means seeded at evenly spaced quantiles across. The split is kept
    only when every part reaches at least ``min_extent_ratio`` of the whole
    cluster's vertical extent, so a person with an arm out is no two people, and
    when between the parts' tops the height profile dips by ``params.head_dip_m``
    (:func:`_heads_apart`), so a person striding or running, whose feet are 1.3 m
    apart, is no two people either.

    Returns
    -------
    list of Cluster or None
        The parts, or None when the cluster stays whole.
    """
    vv, uu = cluster.pixels[:, 0], cluster.pixels[:, 1]
    pts = rays_cam[vv, uu] * distance_m[vv, uu][:, None]
    xy = floor_xy(pts, T_world_cam)
    cam = np.zeros(2) if T_world_cam is None else T_world_cam[:2, 3]
    los = xy.mean(axis=0) - cam
    los /= max(float(np.linalg.norm(los)), 1e-9)
    across = xy @ np.array([-los[1], los[0]])
    lo, hi = np.percentile(across, [2.0, 98.0])
    if hi - lo <= max_width_m:
        return None
    k = 2 if hi - lo < 1.6 * max_width_m else 3
    q = np.percentile(across, np.linspace(0, 100, 2 * k + 1)[1::2])
    seeds = np.array([xy[np.argmin(np.abs(across - x))] for x in q])
    parts = _lloyd(cluster, pts, xy, seeds, cam, 0.0, min_pixels, distance_m, params)
    if parts is None or any(p is None for p in parts):
        return None
    height = (lambda p: (p @ T_world_cam[:3, :3].T)[:, 2]) if T_world_cam is not None else (lambda p: -p[:, 1])
    z = height(pts)
    full = np.ptp(z)
    members = []
    for part in parts:
        sel = np.zeros(len(cluster.pixels), bool)
        sel[_rows_of(cluster.pixels, part.pixels)] = True
        if np.ptp(z[sel]) < min_extent_ratio * full:
            return None
        members.append(sel)
    if params.head_dip_m is not None and not _heads_apart(z, across, members, params.head_dip_m):
        return None
    return parts


def _rows_of(pixels: np.ndarray, subset: np.ndarray) -> np.ndarray:
    """The indices into ``pixels`` (n, 2) of the rows of ``subset`` (m, 2), a subset of them."""
    key = pixels[:, 0].astype(np.int64) * 65536 + pixels[:, 1]
    order = np.argsort(key)
    return order[np.searchsorted(key[order], subset[:, 0].astype(np.int64) * 65536 + subset[:, 1])]


def _heads_apart(height_m: np.ndarray, across_m: np.ndarray, members: list[np.ndarray], dip_m: float,
                 bin_m: float = 0.08, min_points: int = 3) -> bool:
    """Whether between the tops of neighbouring parts the height profile dips by ``dip_m``.

    A part's top is the 98th percentile of its heights, at the median position across
    of its points within 0.1 m of it. The profile is the 90th percentile of the heights
    of all points in ``bin_m`` bins across, strictly between two tops; a bin of fewer
    than ``min_points`` points is a gap between people (a full dip). Tops closer than
    two bins have nothing between them: one head.
    """
    tops = []
    for sel in members:
        z, a = height_m[sel], across_m[sel]
        top = float(np.percentile(z, 98.0))
        tops.append((float(np.median(a[z >= top - 0.1])), top))
    tops.sort()
    for (a0, z0), (a1, z1) in zip(tops, tops[1:]):
        edges = np.arange(a0 + bin_m, a1 - bin_m + 1e-9, bin_m)
        if edges.size == 0:
            return False
        low = np.inf
        for e in edges:
            inside = (across_m >= e - 0.5 * bin_m) & (across_m < e + 0.5 * bin_m)
            low = min(low, float(np.percentile(height_m[inside], 90.0)) if inside.sum() >= min_points else -np.inf)
        if min(z0, z1) - low < dip_m:
            return False
    return True
