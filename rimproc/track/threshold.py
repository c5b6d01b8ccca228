"""Threshold filter: foreground clean-up, clusters with range continuity, boxes and 3D centroids.

The baseline detector and the birth detector of the Condensation tracker.

References
----------
Seed paper, section 4.2 (background subtraction, thresholding, clustering).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ClusterParams", "Cluster", "clean_mask", "find_clusters", "assign"]


@dataclass(frozen=True)
class ClusterParams:
    """Choices of the clustering.

    Attributes
    ----------
    opening_iterations : int
        Binary opening (3x3 cross) iterations that remove speckle.
    range_jump_m : float
        Neighbouring foreground pixels belong to the same cluster only when
        their ranges differ by less than this [m] (range continuity).
    min_pixels : int
        Smaller clusters are dropped.
    min_height_m : float
        Clusters whose vertical extent (at their range) is below this are dropped [m].
    """

    opening_iterations: int = 1
    range_jump_m: float = 0.3
    min_pixels: int = 40
    min_height_m: float = 0.4


@dataclass(frozen=True)
class Cluster:
    """One cluster of foreground pixels.

    Attributes
    ----------
    box_px : (4,) float
        u_min, v_min, u_max, v_max (inclusive pixel centres).
    pixels : (n, 2) int
        (v, u) of the member pixels.
    median_range_m : float
    centroid_cam_m : (3,) float
        Mean of the member pixels' 3D points in the camera frame [m].
    """

    box_px: np.ndarray
    pixels: np.ndarray
    median_range_m: float
    centroid_cam_m: np.ndarray

    @property
    def size(self) -> int:
        """Number of pixels."""
        return int(self.pixels.shape[0])


def clean_mask(foreground: np.ndarray, params: ClusterParams = ClusterParams()) -> np.ndarray:
    """Morphological opening of a foreground mask (3x3 cross, ``opening_iterations`` times)."""
    from scipy import ndimage

    if params.opening_iterations <= 0:
        return foreground.copy()
    return ndimage.binary_opening(foreground, structure=ndimage.generate_binary_structure(2, 1),
                                  iterations=params.opening_iterations)


def find_clusters(distance_m: np.ndarray, foreground: np.ndarray, rays_cam: np.ndarray, fy: float,
                  params: ClusterParams = ClusterParams()) -> tuple[list[Cluster], np.ndarray]:
    """Connected components of foreground pixels whose neighbours are continuous in range.

    Parameters
    ----------
    distance_m : (H, W) float
        Range image [m].
    foreground : (H, W) bool
        Cleaned foreground mask.
    rays_cam : (H, W, 3) float
        Unit ray of every pixel in the camera frame.
    fy : float
        Focal length [px] (cluster heights in metres).
    params : ClusterParams

    Returns
    -------
    (list of Cluster, (H, W) int)
        Clusters, largest first, and the label image (-1 outside every kept cluster).

    Notes
    -----
    4-neighbours i, j are joined when both are foreground and
    ``|r_i - r_j| < range_jump_m``; components come from
    ``scipy.sparse.csgraph.connected_components``.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    h, w = distance_m.shape
    fg = foreground & np.isfinite(distance_m)
    idx = np.arange(h * w).reshape(h, w)
    rows, cols = [], []
    for a, b, ra, rb in ((fg[:, :-1], fg[:, 1:], distance_m[:, :-1], distance_m[:, 1:]),
                         (fg[:-1, :], fg[1:, :], distance_m[:-1, :], distance_m[1:, :])):
        with np.errstate(invalid="ignore"):
            ok = a & b & (np.abs(ra - rb) < params.range_jump_m)
        if a.shape[1] == w - 1:
            rows.append(idx[:, :-1][ok]); cols.append(idx[:, 1:][ok])
        else:
            rows.append(idx[:-1, :][ok]); cols.append(idx[1:, :][ok])
    r = np.concatenate(rows); c = np.concatenate(cols)
    graph = coo_matrix((np.ones(r.size, np.int8), (r, c)), shape=(h * w, h * w))
    _, comp = connected_components(graph, directed=False)
    comp = comp.reshape(h, w)
    labels = np.full((h, w), -1, np.int64)
    clusters: list[Cluster] = []
    members = np.flatnonzero(fg.ravel())
    if members.size == 0:
        return clusters, labels
    order = np.argsort(comp.ravel()[members], kind="stable")
    members = members[order]
    comp_ids = comp.ravel()[members]
    splits = np.flatnonzero(np.diff(comp_ids)) + 1
    for group in np.split(members, splits):
        if group.size < params.min_pixels:
            continue
        vv, uu = np.divmod(group, w)
        rng = distance_m[vv, uu]
        med = float(np.median(rng))
        if (vv.max() - vv.min() + 1) * med / fy < params.min_height_m:
            continue
        pts = rays_cam[vv, uu] * rng[:, None]
        clusters.append(Cluster(np.array([uu.min(), vv.min(), uu.max(), vv.max()], float),
                                np.column_stack([vv, uu]), med, pts.mean(axis=0)))
    clusters.sort(key=lambda cl: -cl.size)
    for k, cl in enumerate(clusters):
        labels[cl.pixels[:, 0], cl.pixels[:, 1]] = k
    return clusters, labels


def assign(cost: np.ndarray, gate: float) -> list[tuple[int, int]]:
    """Hungarian assignment (``scipy.optimize.linear_sum_assignment``) keeping pairs with cost <= gate.

    Parameters
    ----------
    cost : (n_tracks, n_detections) float
        E.g. 3D distances [m]; NaN or inf forbids a pair.
    gate : float

    Returns
    -------
    list of (track index, detection index)
    """
    from scipy.optimize import linear_sum_assignment

    if cost.size == 0:
        return []
    c = np.where(np.isfinite(cost) & (cost <= gate), cost, gate * 1e3 + 1e6)
    ti, di = linear_sum_assignment(c)
    return [(int(a), int(b)) for a, b in zip(ti, di) if np.isfinite(cost[a, b]) and cost[a, b] <= gate]
