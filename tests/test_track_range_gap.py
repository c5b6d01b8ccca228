"""Clusters cut where their ranges have a gap: two people joined by the flying pixels between them."""

import numpy as np

from rimproc.camera import pixel_rays
from rimproc.model import Distortion, Intrinsics
from rimproc.track.threshold import ClusterParams, find_clusters

W, H = 120, 100
INTR = Intrinsics(fx=100.0, fy=100.0, cx=59.5, cy=49.5)


def _rays():
    return pixel_rays(W, H, INTR, Distortion())[:, :, 0, :]


def _scene(bridge: bool):
    """A near person (rows 10-89, columns 30-49) whose range grows 3.0 -> 3.8 m from head to feet (a tall
    person seen from above), and a far one beside them at 4.8-5.0 m (columns 50-69); with ``bridge``, the
    seam's mixed pixels (column 50, rows 30-69) take ranges in between, each within 0.3 m of the next."""
    d = np.full((H, W), 7.0)
    fg = np.zeros((H, W), bool)
    rows = np.arange(10, 90)
    d[10:90, 30:50] = (3.0 + 0.8 * (rows - 10) / 79.0)[:, None]
    d[10:90, 50:70] = 4.8 + 0.2 * np.random.default_rng(0).random((80, 20))
    fg[10:90, 30:70] = True
    if bridge:
        # a staircase down the seam from the near person's range (beside its top) to the far one's (at its
        # bottom), 0.036 m a pixel
        d[30:70, 50] = np.linspace(3.4, 4.8, 40)
    return d, fg


def _owners(clusters, labels):
    """Columns of each cluster's pixels: near (< 50) or far (>= 50)."""
    out = []
    for k in range(len(clusters)):
        uu = np.nonzero(labels == k)[1]
        out.append(((uu < 50).mean(), (uu >= 50).mean()))
    return out


def test_two_people_joined_by_flying_pixels_are_cut_at_the_range_gap():
    d, fg = _scene(bridge=True)
    joined, _ = find_clusters(d, fg, _rays(), INTR.fy, ClusterParams(range_gap_m=0.0, merge_distance_m=0.0))
    assert len(joined) == 1                      # range continuity alone: the bridge joins them
    clusters, labels = find_clusters(d, fg, _rays(), INTR.fy, ClusterParams(merge_distance_m=0.0))
    assert len(clusters) == 2
    shares = sorted(_owners(clusters, labels))
    assert shares[0][1] > 0.97 and shares[1][0] > 0.97      # one person a cluster
    assert all(abs(c.size - 1600) <= 40 for c in clusters)   # each person whole, give or take the bridge


def test_one_persons_continuous_spread_of_range_is_not_cut():
    d, fg = _scene(bridge=False)
    fg[:, 50:] = False                           # the near person alone: 0.8 m of range, head to feet
    clusters, _ = find_clusters(d, fg, _rays(), INTR.fy)
    assert len(clusters) == 1 and clusters[0].size == 80 * 20
