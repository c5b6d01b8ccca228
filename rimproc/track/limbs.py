"""A leg cut off from its person: which untracked clusters are the lower limbs of a tracked person beside them.

A person who runs or strides far has the trailing leg further away than the body
(0.17-0.23 m on ``run_sr3000_25hz`` seed 73), and the threshold filter's range-continuity
clustering cuts it off at the hip; joined to the body the two would be wider than one person
(the feet 1.3 m apart), so
:func:`rimproc.track.threshold.find_clusters` leaves it a cluster of its own. Nobody is
born there: a cluster none of the tracks claimed, and not a part of a split (a person
deliberately cut from another), is a limb of a claimed cluster when

* its box touches that cluster's (``merge_gap_px`` across, overlapping in rows),
* its median range is within ``merge_distance_m`` of that cluster's,
* it does not reach further down than that box (by ``merge_gap_px``), and its top is at most
  ``leg_share`` of that cluster's top above the floor (the hip is at 0.53 of a person's
  height; without a floor, its top row is below ``1 - leg_share`` of that box, from its top):
  a leg, not a person beside them, whose head is higher (a child of 1.25 m beside an adult
  of 1.95 m: 0.64).

The limb then counts as a part of the person's cluster.
"""

from __future__ import annotations

from typing import Callable, Container

import numpy as np

from rimproc.track.threshold import Cluster

__all__ = ["join_limbs", "limbs_of"]


def limbs_of(clusters: list, meas: list, claimed: dict[int, int], merge_gap_px: int,
             merge_distance_m: float, top_height_m: Callable | None = None, leg_share: float = 0.6,
             split_parts: Container[int] = ()) -> dict[int, int]:
    """Which unclaimed clusters are limbs of a claimed one (see the module's rules).

    Parameters
    ----------
    clusters : list of rimproc.track.threshold.Cluster
    meas : list of (box, position) or None
        The clusters' measurements (None: no person measured, not a limb).
    claimed : dict of int to int
        Cluster index -> the index of the track that claimed it.
    merge_gap_px : int
    merge_distance_m : float
    top_height_m : callable or None
        A cluster -> the height of its top above the floor [m]; None: the rows tell.
    leg_share : float
    split_parts : container of int
        The indices of the clusters that are parts of a split (never a limb).

    Returns
    -------
    dict of int to int
        Limb cluster index -> the claimed cluster index it belongs to (the nearest in range).
    """
    out: dict[int, int] = {}
    for j, cl in enumerate(clusters):
        if j in claimed or j in split_parts or meas[j] is None:
            continue
        u0, v0, u1, v1 = cl.box_px
        best, best_dr = None, np.inf
        for i in claimed:
            a0, b0, a1, b1 = clusters[i].box_px
            touch = u0 <= a1 + merge_gap_px and a0 <= u1 + merge_gap_px and v0 <= b1 and b0 <= v1
            dr = abs(cl.median_range_m - clusters[i].median_range_m)
            if not (touch and v1 <= b1 + merge_gap_px and dr < merge_distance_m and dr < best_dr):
                continue
            if top_height_m is None:
                low = v0 >= b0 + (1.0 - leg_share) * (b1 - b0)
            else:
                low = top_height_m(cl) <= leg_share * top_height_m(clusters[i])
            if low:
                best, best_dr = i, dr
        if best is not None:
            out[j] = best
    return out


def join_limbs(distance_m: np.ndarray, clusters: list, labels: np.ndarray, meas: list, limbs: dict[int, int],
               measure: Callable) -> None:
    """Join each limb to its person's cluster, in place: pixels, box, labels and measurement.

    Parameters
    ----------
    distance_m : (H, W) float
        The range image the clusters were found in [m].
    clusters, meas : list
        The clusters and their measurements; a limb's measurement becomes None.
    labels : (H, W) int
        Cluster index of each pixel; a limb's pixels take its person's.
    limbs : dict of int to int
        :func:`limbs_of`.
    measure : callable
        Pixels (n, 2) of v, u -> the measurement of a person.
    """
    for j, i in limbs.items():
        a, b = clusters[i], clusters[j]
        pix = np.vstack([a.pixels, b.pixels])
        centroid = (a.centroid_cam_m * a.size + b.centroid_cam_m * b.size) / (a.size + b.size)
        box = np.r_[np.minimum(a.box_px[:2], b.box_px[:2]), np.maximum(a.box_px[2:], b.box_px[2:])]
        clusters[i] = Cluster(box, pix, float(np.median(distance_m[pix[:, 0], pix[:, 1]])), centroid)
        labels[b.pixels[:, 0], b.pixels[:, 1]] = i
        meas[i], meas[j] = measure(pix), None
