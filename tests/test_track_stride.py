"""A person striding or running, feet 1.0-1.3 m apart, is one person: not split, head and leg joined to the body.

Analytic range images: a camera looking along +z, blocks of constant range.
"""

import numpy as np

from rimproc.camera import pixel_rays
from rimproc.model import Distortion, Intrinsics
from rimproc.track.background import Background
from rimproc.track.limbs import limbs_of
from rimproc.track.multi import MultiTracker, TrackerParams
from rimproc.track.split import SplitParams, split_wide
from rimproc.track.threshold import Cluster, ClusterParams, _merge_parts

W, H = 120, 100
INTR = Intrinsics(fx=100.0, fy=100.0, cx=59.5, cy=49.5)   # at 4 m a pixel is 4 cm


def _rays(w=W, h=H, intr=INTR):
    return pixel_rays(w, h, intr, Distortion())[:, :, 0, :]


def _cluster(mask, d):
    vv, uu = np.nonzero(mask)
    pix = np.column_stack([vv, uu])
    return Cluster(np.array([uu.min(), vv.min(), uu.max(), vv.max()], float), pix, float(np.median(d[vv, uu])),
                   np.zeros(3))


def _person(mask, u_mid, stride_px=0, top=20):
    """Draw a 1.8 m person (45 rows at 4 m) centred on column ``u_mid``: head 0.16 m wide, torso 0.4 m,
    legs from the hip to feet ``stride_px`` apart (0: side by side under the torso)."""
    mask[top:top + 6, u_mid - 2:u_mid + 2] = True                  # head, 0.24 m
    mask[top + 6:top + 25, u_mid - 5:u_mid + 5] = True             # torso
    for k, v in enumerate(range(top + 25, top + 45)):              # legs, 0.8 m
        off = int(round(0.5 * stride_px * k / 19))
        mask[v, u_mid - 4 - off:u_mid - 1 - off] = True
        mask[v, u_mid + 1 + off:u_mid + 4 + off] = True
    return mask


def test_a_striding_person_wider_than_two_is_not_split_but_two_people_side_by_side_are():
    d = np.full((H, W), 4.0)
    striding = _person(np.zeros((H, W), bool), 60, stride_px=22)      # feet 1.0 m apart
    cl = _cluster(striding, d)
    cols = np.percentile(cl.pixels[:, 1], [2, 98])
    assert (cols[1] - cols[0]) * 0.04 > 0.7                          # wider than one person
    # without the heads' test (the previous rule) each half reaches the full height and the person is two
    assert split_wide(cl, d, _rays(), None, 0.7, 40, SplitParams(head_dip_m=None)) is not None
    assert split_wide(cl, d, _rays(), None, 0.7, 40, SplitParams()) is None
    # two people, shoulders 0.2 m apart: two heads, the profile dips to the shoulders between them
    pair = _person(_person(np.zeros((H, W), bool), 52), 67)
    parts = split_wide(_cluster(pair, d), d, _rays(), None, 0.7, 40, SplitParams())
    assert parts is not None and len(parts) == 2
    halves = sorted(np.median(p.pixels[:, 1]) for p in parts)
    assert abs(halves[0] - 52) <= 2 and abs(halves[1] - 67) <= 2


def test_a_head_above_a_striding_body_joins_it_though_the_body_is_wider_than_a_person():
    d = np.full((H, W), 4.0)
    body = _person(np.zeros((H, W), bool), 60, stride_px=30)
    head = np.zeros((H, W), bool)
    head[20:26] = body[20:26]
    body[20:26] = False
    d[head] = 3.8                                   # the head leans forward: a range jump at the neck
    parts = [_cluster(body, d), _cluster(head, d)]
    assert (np.ptp(np.percentile(parts[0].pixels[:, 1], [2, 98])) + 1) * 3.8 / INTR.fx > 0.85
    joined = _merge_parts(parts, d, ClusterParams(), INTR.fx)
    assert len(joined) == 1 and joined[0].size == body.sum() + head.sum()
    # a second person's head beside the body, beyond its columns, is not the striding person's
    other = np.zeros((H, W), bool)
    other[20:26, 82:86] = True
    d[other] = 3.9
    assert len(_merge_parts([parts[0], _cluster(other, d)], d, ClusterParams(), INTR.fx)) == 2


def test_limbs_are_the_unclaimed_clusters_low_beside_a_claimed_one_at_its_range():
    def box_cluster(u0, v0, u1, v1, r):
        return Cluster(np.array([u0, v0, u1, v1], float), np.zeros((0, 2), int), r, np.zeros(3))

    body = box_cluster(36, 15, 41, 38, 3.0)
    leg = box_cluster(42, 28, 49, 38, 3.35)               # touching the body's lower half, 0.35 m further
    beside = box_cluster(42, 15, 47, 38, 3.35)            # a person beside: the head at the body's top
    far_leg = box_cluster(42, 28, 49, 38, 3.8)            # 0.8 m further: another person's
    clusters = [body, leg, beside, far_leg]
    meas = [(c.box_px, np.zeros(3)) for c in clusters]
    assert limbs_of(clusters, meas, {0: 0}, 4, 0.5) == {1: 0}
    # with heights above the floor: the leg's top at 0.95 m against the body's 1.78 m is a leg (the hip at
    # 0.53 of a person's height); a child's head at 1.25 m beside an adult of 1.95 m is not
    tops = {id(body): 1.78, id(leg): 0.95, id(beside): 1.25, id(far_leg): 0.9}
    assert limbs_of(clusters, meas, {0: 0}, 4, 0.5, top_height_m=lambda c: tops[id(c)]) == {1: 0}
    tops[id(body)] = 1.95
    assert limbs_of(clusters[::2], meas[::2], {0: 0}, 4, 0.5, top_height_m=lambda c: tops[id(c)]) == {}


def _step_frames(second):
    """A tracker fed a person at 3 m (frame 0), then the same person with ``second`` drawn at 3.35 m."""
    intr = Intrinsics(fx=40.0, fy=40.0, cx=39.5, cy=29.5)          # at 3 m a pixel is 7.5 cm
    bg = Background(np.full((60, 80), 6.0), np.full((60, 80), 1e-4), np.full((60, 80), 50))
    mt = MultiTracker(bg, intr, Distortion(), TrackerParams(method="threshold"), np.random.default_rng(0))
    frame = np.full((60, 80), 6.0)
    frame[15:39, 36:42] = 3.0                                        # 1.8 m tall, 0.45 m wide
    first = mt.step(0.0, frame.copy())
    frame[second] = 3.35
    return first, mt.step(0.04, frame)


def test_a_leg_cut_off_by_a_range_jump_is_no_new_person_but_a_person_beside_is():
    leg = (slice(28, 39), slice(42, 50))          # the trailing leg, 0.6 m out behind, from the hip down
    first, out = _step_frames(leg)
    assert len(first) == 1
    assert len(out) == 1 and out[0].id == first[0].id
    assert out[0].box_px[2] == 49                 # the person's box takes the leg in
    beside = (slice(15, 39), slice(42, 48))       # a second person of the same height beside them
    _, out = _step_frames(beside)
    assert len(out) == 2
