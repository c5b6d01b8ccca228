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
    jump_sigmas : float
        With per-pixel noise given, the continuity threshold grows to this many
        standard deviations of the difference of two noisy ranges.
    min_part_pixels : int
        Components smaller than this are dropped before parts are joined.
    merge_distance_m : float
        Components whose median ranges differ by less than this [m] and whose
        boxes touch (within ``merge_gap_px``) are one person (an arm in front
        of the body is a range jump, not a second person); 0 disables.
    merge_gap_px : int
    merge_gap_vertical_m : float
        Vertically the boxes may be this far apart [m] at their range (at
        least ``merge_gap_px``): a head above a body, the narrow neck between
        them lost to the foreground test or the opening.
    max_person_width_m : float
        Parts are joined only while the joined parts are at most this wide [m]: the
        width of their pixels' mass, from the 2nd to the 98th percentile of their
        columns (a thin arm or a stray pixel does not widen a body). A part that
        widens the wider of the two by at most a pixel (a head above a striding
        body, whose feet are 1.3 m apart) joins it whatever its width.
    reconstruct : bool
        The opening of :func:`clean_mask` is by reconstruction (False: a plain opening).
    range_gap_m : float
        A component is cut in two where an interval of its ranges this wide [m] holds at most
        ``range_gap_share`` of its pixels and at least ``min_pixels`` lie on either side: two
        people at different ranges, joined by the mixed (flying) pixels between the near one's
        silhouette and the far one, whose ranges bridge the range jump in small steps. One
        person's ranges have no such gap (a tall person seen from above spans 0.8 m of range
        from head to feet, continuously). 0 disables.
    range_gap_share : float
    """

    opening_iterations: int = 1
    range_jump_m: float = 0.3
    min_pixels: int = 40
    min_height_m: float = 0.4
    jump_sigmas: float = 3.0
    min_part_pixels: int = 8
    merge_distance_m: float = 0.5
    merge_gap_px: int = 4
    merge_gap_vertical_m: float = 0.25
    max_person_width_m: float = 0.85
    reconstruct: bool = True
    range_gap_m: float = 0.3
    range_gap_share: float = 0.02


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
    """Morphological opening of a foreground mask (3x3 cross, ``opening_iterations`` times).

    With ``params.reconstruct`` the opening is by reconstruction: what survives
    the opening grows back, within the foreground, to the whole connected shape
    it came from, so speckle goes while a thin arm, a head or the few columns
    of a person entering at the image border stay. The erosion then treats the
    outside of the image as foreground (a body cut by the border continues
    beyond it).
    """
    from scipy import ndimage

    if params.opening_iterations <= 0:
        return foreground.copy()
    cross = ndimage.generate_binary_structure(2, 1)
    if not params.reconstruct:
        return ndimage.binary_opening(foreground, structure=cross, iterations=params.opening_iterations)
    core = ndimage.binary_erosion(foreground, structure=cross, iterations=params.opening_iterations,
                                  border_value=1)
    return ndimage.binary_propagation(core, structure=cross, mask=foreground)


def find_clusters(distance_m: np.ndarray, foreground: np.ndarray, rays_cam: np.ndarray, fy: float,
                  params: ClusterParams = ClusterParams(),
                  sigma_m: np.ndarray | None = None, fx: float | None = None) -> tuple[list[Cluster], np.ndarray]:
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
    fx : float, optional
        Horizontal focal length [px] (joined widths in metres; default fy).
    params : ClusterParams
    sigma_m : (H, W) float, optional
        Per-pixel range noise [m] (the background's); the continuity test
        then allows ``max(range_jump_m, jump_sigmas * sqrt(s_i^2 + s_j^2))``.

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
    fx = fy if fx is None else fx
    fg = foreground & np.isfinite(distance_m)
    idx = np.arange(h * w).reshape(h, w)
    rows, cols = [], []
    s2 = np.zeros((h, w)) if sigma_m is None else np.nan_to_num(np.asarray(sigma_m, float) ** 2)
    for a, b, ra, rb, sa, sb in ((fg[:, :-1], fg[:, 1:], distance_m[:, :-1], distance_m[:, 1:], s2[:, :-1], s2[:, 1:]),
                                 (fg[:-1, :], fg[1:, :], distance_m[:-1, :], distance_m[1:, :], s2[:-1, :], s2[1:, :])):
        jump = np.maximum(params.range_jump_m, params.jump_sigmas * np.sqrt(sa + sb))
        with np.errstate(invalid="ignore"):
            ok = a & b & (np.abs(ra - rb) < jump)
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
    groups = [g for group in np.split(members, splits) for g in _split_at_range_gaps(group, distance_m, params)]
    for group in groups:
        if group.size < params.min_part_pixels:
            continue
        vv, uu = np.divmod(group, w)
        rng = distance_m[vv, uu]
        med = float(np.median(rng))
        pts = rays_cam[vv, uu] * rng[:, None]
        clusters.append(Cluster(np.array([uu.min(), vv.min(), uu.max(), vv.max()], float),
                                np.column_stack([vv, uu]), med, pts.mean(axis=0)))
    if params.merge_distance_m > 0 and len(clusters) > 1:
        clusters = _merge_parts(clusters, distance_m, params, fx, fy)
    clusters = [cl for cl in clusters if cl.size >= params.min_pixels
                and (cl.box_px[3] - cl.box_px[1] + 1) * cl.median_range_m / fy >= params.min_height_m]
    clusters.sort(key=lambda cl: -cl.size)
    for k, cl in enumerate(clusters):
        labels[cl.pixels[:, 0], cl.pixels[:, 1]] = k
    return clusters, labels


def _range_gap(range_m: np.ndarray, params: ClusterParams) -> float | None:
    """The range [m] at the middle of a component's emptiest gap of ``range_gap_m``; None when it has none."""
    bin_m = params.range_gap_m / 3.0
    lo = float(range_m.min())
    counts = np.bincount(((range_m - lo) / bin_m).astype(np.int64))
    if counts.size < 5:
        return None
    inside = np.convolve(counts, np.ones(3, np.int64), "valid")          # windows of 3 bins
    below = np.concatenate([[0], np.cumsum(counts)])[:inside.size]      # pixels before each window
    above = range_m.size - below - inside
    ok = (inside <= params.range_gap_share * range_m.size) & (below >= params.min_pixels) & (above >= params.min_pixels)
    if not np.any(ok):
        return None
    k = int(np.flatnonzero(ok)[np.argmin(inside[ok])])
    return lo + (k + 1.5) * bin_m


def _split_at_range_gaps(group: np.ndarray, distance_m: np.ndarray, params: ClusterParams,
                         depth: int = 2) -> list[np.ndarray]:
    """A component's flat pixel indices, cut at its range gaps into 4-connected pieces (see ``range_gap_m``)."""
    from scipy import ndimage

    if params.range_gap_m <= 0 or group.size < 2 * params.min_pixels or depth == 0:
        return [group]
    rng = distance_m.ravel()[group]
    cut = _range_gap(rng, params)
    if cut is None:
        return [group]
    h, w = distance_m.shape
    out = []
    for side in (group[rng < cut], group[rng >= cut]):
        vv, uu = np.divmod(side, w)
        v0, u0 = vv.min(), uu.min()
        mask = np.zeros((vv.max() - v0 + 1, uu.max() - u0 + 1), bool)
        mask[vv - v0, uu - u0] = True
        lab, _ = ndimage.label(mask)
        piece = lab[vv - v0, uu - u0]
        order = np.argsort(piece, kind="stable")
        bounds = np.flatnonzero(np.diff(piece[order])) + 1
        for part in np.split(side[order], bounds):
            out += _split_at_range_gaps(part, distance_m, params, depth - 1)
    return out


def _merge_parts(clusters: list[Cluster], distance_m: np.ndarray, params: ClusterParams,
                 fx: float, fy: float | None = None) -> list[Cluster]:
    """Join clusters of one person split by range jumps (limbs in front of the body, noise).

    Two clusters join when their median ranges differ by less than
    ``merge_distance_m``, their boxes are within ``merge_gap_px`` of each other
    (vertically within ``merge_gap_vertical_m`` at the farther one's range)
    and the joined parts' pixel mass (2nd to 98th percentile of the columns) is at
    most ``max_person_width_m`` wide.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    fy = fx if fy is None else fy
    n = len(clusters)
    rng = np.array([c.median_range_m for c in clusters])
    box = np.array([c.box_px for c in clusters])
    g = params.merge_gap_px
    gv = np.maximum(g, params.merge_gap_vertical_m * fy / np.maximum(rng[:, None], rng[None]))
    near = np.abs(rng[:, None] - rng[None]) < params.merge_distance_m
    touch = ((box[:, None, 0] <= box[None, :, 2] + g) & (box[None, :, 0] <= box[:, None, 2] + g)
             & (box[:, None, 1] <= box[None, :, 3] + gv) & (box[None, :, 1] <= box[:, None, 3] + gv))
    # the joined parts must still be one person wide: the width of their pixels' mass (2nd to 98th
    # percentile of the columns), so that a thin arm or a stray pixel does not make a body too wide;
    # measured only for the pairs near in range whose boxes touch
    # (or at most a pixel wider than the wider part alone: a head above a striding body)
    i, j = np.nonzero(np.triu(near & touch, 1))
    one_wide = np.zeros(i.size, bool)
    for k, (a, b) in enumerate(zip(i, j)):
        joined = _mass_width_px(np.concatenate([clusters[a].pixels[:, 1], clusters[b].pixels[:, 1]]))
        widest = max(_mass_width_px(clusters[a].pixels[:, 1]), _mass_width_px(clusters[b].pixels[:, 1]))
        one_wide[k] = min(joined * min(rng[a], rng[b]) / fx - params.max_person_width_m, joined - widest - 1) <= 0
    i, j = i[one_wide], j[one_wide]
    k, comp = connected_components(coo_matrix((np.ones(i.size), (i, j)), shape=(n, n)), directed=False)
    if k == n:
        return clusters
    out = []
    for c in range(k):
        members = [clusters[m] for m in np.flatnonzero(comp == c)]
        if len(members) == 1:
            out.append(members[0])
            continue
        pix = np.vstack([m.pixels for m in members])
        vv, uu = pix[:, 0], pix[:, 1]
        sizes = np.array([m.size for m in members], float)
        centroid = (np.array([m.centroid_cam_m for m in members]) * sizes[:, None]).sum(0) / sizes.sum()
        out.append(Cluster(np.array([uu.min(), vv.min(), uu.max(), vv.max()], float), pix,
                           float(np.median(distance_m[vv, uu])), centroid))
    return out


def _mass_width_px(columns: np.ndarray) -> float:
    """The width [px] of a set of pixels' mass: their columns' 2nd to 98th percentile, plus one."""
    lo, hi = np.percentile(columns, [2.0, 98.0])
    return float(hi - lo + 1)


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
