"""A person seen in pieces behind someone nearer: the box reaches the pieces of the person, not of others."""

from __future__ import annotations

import numpy as np

from tests.support.synthetic import SyntheticPerson, SyntheticRoom, camera_pose, render_sequence

FAR = np.array([[0.0, 5.0, 0.88]])           # the person behind, 1.76 m tall, 5 m from the camera's foot
TORSO = SyntheticPerson(2, np.array([[0.0, 3.5, 1.3]]), (0.3, 0.15, 0.3))     # someone nearer: 1.0-1.6 m up
LEGS = SyntheticPerson(3, np.array([[0.0, 3.5, 0.5]]), (0.06, 0.06, 0.5))     # ... on one thin leg


def _down(frame, box, room, radius_m=0.35):
    from rimproc.camera import pixel_rays
    from rimproc.track.occlusion import down_to_floor
    from rimproc.track.params import TrackerParams

    p = TrackerParams()
    rays = pixel_rays(room.width, room.height, room.intrinsics, room.distortion)[:, :, 0, :]
    return down_to_floor(box, FAR[0], frame["distance"][0].astype(float), camera_pose(room), room.intrinsics,
                         room.distortion, rays, p.body_depth_m, p.person_depth_m, radius_m,
                         p.clusters.min_part_pixels)


def _head_box(frame, person_id=1):
    """The box of the person's pixels above the nearer one's torso (the cluster the tracker sees)."""
    inst = frame["instance"][0]
    top_of_torso = int(np.nonzero((inst == TORSO.id).any(axis=1))[0][0])
    vv, uu = np.nonzero(inst[:top_of_torso] == person_id)
    return np.array([uu.min(), vv.min(), uu.max(), vv.max()], float)


def test_the_legs_seen_beside_someone_nearer_are_in_the_box_of_the_person_behind():
    """The head shows above the nearer person, the lower legs beside their leg (two pieces of some 5 x 11 px, too
    low for a cluster of their own). The true box is that of every visible piece: the box reaches the lowest
    visible row, where the rule without the pieces stopped above the torso, 47 rows short."""
    room = SyntheticRoom(noise_m=0.0)
    frame = render_sequence(room, [SyntheticPerson(1, FAR), TORSO, LEGS], np.random.default_rng(0))
    true_box = frame["box_px"][0, 0]
    head = _head_box(frame)
    assert true_box[3] - head[3] > 40                                   # the pieces lie far below the head
    grown = _down(frame, head, room)
    # to the floor point beneath the body's axis, not beneath its front (0.14 m nearer): up to 2 px short
    assert np.all(grown[:3] == true_box[:3]) and 0 <= true_box[3] - grown[3] <= 2
    # a radius too small for the body (the pieces lie 0.1-0.2 m off its axis): the box stops above the torso
    assert _down(frame, head, room, radius_m=0.05)[3] == head[3]


def test_a_person_whose_legs_are_wholly_hidden_has_the_box_of_the_head():
    """Someone nearer hides the legs wholly (a torso on wide legs): no piece below, the box stops above the torso."""
    room = SyntheticRoom(noise_m=0.0)
    wide_legs = SyntheticPerson(3, LEGS.centre_m, (0.3, 0.15, 0.5))
    frame = render_sequence(room, [SyntheticPerson(1, FAR), TORSO, wide_legs], np.random.default_rng(0))
    head = _head_box(frame)
    np.testing.assert_array_equal(_down(frame, head, room), head)


def test_the_legs_of_someone_farther_behind_are_not_in_the_box():
    """Where the person behind's legs would show beside the nearer leg, a third person's, 1.2 m farther, show
    (the person behind is an upper body only, hidden below a torso): they lie outside the body's radius and
    the box stops above the torso."""
    room = SyntheticRoom(noise_m=0.0)
    upper = SyntheticPerson(1, np.array([[0.0, 5.0, 1.33]]), (0.22, 0.14, 0.43))      # 0.9-1.76 m up
    torso = SyntheticPerson(2, np.array([[0.0, 3.5, 1.4]]), (0.3, 0.15, 0.2))         # 1.2-1.6 m up
    farther = SyntheticPerson(4, np.array([[0.0, 6.0, 0.88]]))
    frame = render_sequence(room, [upper, torso, LEGS, farther], np.random.default_rng(0))
    inst = frame["instance"][0]
    head = _head_box(frame)
    below = inst[int(head[3]) + 1:, int(head[0]):int(head[2]) + 1]
    assert (below == farther.id).sum() >= 20 and not (below == upper.id).any()    # only the farther one's legs show
    np.testing.assert_array_equal(_down(frame, head, room), head)
