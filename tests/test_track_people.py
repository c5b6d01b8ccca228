"""The multi-person tracker on what people do: walk side by side and part, stop and stand, hide and come back.

Analytic range images of cylinder people (tests.support.synthetic); both methods.
"""

import numpy as np
import pytest

from rimproc import TrackParams, score_tracking, track_recording
from tests.support.synthetic import (SyntheticPerson, SyntheticRoom, hide_for, side_by_side, stop_for,
                                     straight_walk, write_recording)

METHODS = ("threshold", "condensation")


def _iou(a, b):
    w = min(a[2], b[2]) - max(a[0], b[0]) + 1
    h = min(a[3], b[3]) - max(a[1], b[1]) + 1
    if w <= 0 or h <= 0:
        return 0.0
    area = lambda x: (x[2] - x[0] + 1) * (x[3] - x[1] + 1)  # noqa: E731
    return w * h / (area(a) + area(b) - w * h)


@pytest.mark.parametrize("method", METHODS)
def test_two_boxes_merging_and_parting_stay_two_tracks(tmp_path, method):
    # shoulders 0.04 m apart (semi-axis 0.22 m, centres 0.48 m): one cluster until they part
    a, b = side_by_side((-0.2, 2.8), (0.3, 5.8), 40, apart_m=0.48, part_after=25)
    path = tmp_path / "pair.h5"
    data = write_recording(path, SyntheticRoom(), [SyntheticPerson(1, a), SyntheticPerson(2, b)], 5.0,
                           np.random.default_rng(3))
    assert np.nanmax(data["box_px"][:20, 0, 2]) >= np.nanmin(data["box_px"][:20, 1, 0]) - 2  # they touch
    tracks = track_recording(path, params=TrackParams(method=method))
    s = score_tracking(path, tracks)
    assert s["id_switches"] == 0
    assert s["mota"] >= 0.9 and s["idf1"] >= 0.9


@pytest.mark.parametrize("method", METHODS)
def test_box_that_stops_keeps_its_box_while_standing(tmp_path, method):
    walk = stop_for(straight_walk((-1.6, 4.0), (1.6, 4.6), 30), 15, 40)  # 8 s standing at 5 Hz
    path = tmp_path / "stop.h5"
    data = write_recording(path, SyntheticRoom(), [SyntheticPerson(1, walk)], 5.0, np.random.default_rng(4))
    tracks = track_recording(path, params=TrackParams(method=method))
    assert tracks.ids == [1]
    by_frame = {r.frame: r.box_px for r in tracks.rows}
    ious = [_iou(by_frame[f], data["box_px"][f, 0]) if f in by_frame else 0.0 for f in range(16, 55)]
    assert min(ious) >= 0.7


@pytest.mark.parametrize("method", METHODS)
def test_box_hidden_for_frames_comes_back_with_its_identity(tmp_path, method):
    walk = hide_for(straight_walk((-1.8, 4.2), (1.8, 4.2), 40), 18, 6)  # 1.2 s unseen at 5 Hz
    path = tmp_path / "hide.h5"
    write_recording(path, SyntheticRoom(), [SyntheticPerson(1, walk)], 5.0, np.random.default_rng(5))
    tracks = track_recording(path, params=TrackParams(method=method))
    assert len(tracks.ids) == 1
    frames = {r.frame for r in tracks.rows}
    assert max(frames) >= 38 and min(frames) <= 2
    assert not frames & set(range(19, 24))  # nothing reported where nobody is to be seen
    assert score_tracking(path, tracks)["id_switches"] == 0


def test_covered_fraction_of_a_box_by_the_union_of_others():
    from rimproc.track.boxes import covered as _covered

    box = np.array([10, 0, 19, 9])                        # 10 x 10 pixels
    assert _covered(box, []) == 0.0
    assert _covered(box, [np.array([0, 0, 14, 9])]) == pytest.approx(0.5)
    # two people's boxes on either side of a gap of 2 columns (16, 17): 80 % covered
    assert _covered(box, [np.array([0, 0, 15, 9]), np.array([18, 0, 40, 9])]) == pytest.approx(0.8)
    assert _covered(box, [np.array([0, 0, 40, 40])]) == 1.0


def test_one_person_tracked_twice_keeps_the_older_track_and_two_people_side_by_side_keep_both():
    from rimproc.model import Distortion, Intrinsics
    from rimproc.track.background import Background
    from rimproc.track.multi import MultiTracker, TrackerParams, TrackOutput, _Track

    bg = Background(np.full((20, 30), 5.0), np.full((20, 30), 1e-4), np.full((20, 30), 10))
    mt = MultiTracker(bg, Intrinsics(20.0, 20.0, 15.0, 10.0, 0.0), Distortion(), TrackerParams(),
                      np.random.default_rng(0))
    pos = {1: [0.0, 3.0, 1.0], 2: [0.45, 3.0, 1.0], 3: [0.05, 3.1, 1.0]}  # 3 is 1 again (0.11 m), 2 beside it
    mt.tracks = [_Track(i, None, np.array(p), np.zeros(3), np.array([0, 0, 5, 5.0]), 1.0, born)
                 for (i, p), born in zip(pos.items(), (0.0, 0.0, 0.8))]
    boxes = {1: [0, 0, 5, 5.0], 2: [5, 0, 10, 5.0], 3: [0, 0, 5, 5.0]}     # 2 beside 1 in the image too
    outs = [TrackOutput(i, np.array(boxes[i]), 1.0, np.array(p), "world") for i, p in pos.items()]
    kept = mt._merge_duplicates(outs, None, 1.0)
    assert [o.id for o in kept] == [1, 2] and [tr.id for tr in mt.tracks] == [1, 2]
    # a second track on a part of a person: 0.3 m off, its box inside the person's; beside it a person
    # 0.38 m away whose box only overlaps: the part's track ends, the neighbour's stays
    mt.tracks = [_Track(i, None, np.zeros(3), np.zeros(3), np.zeros(4), 1.0, born) for i, born in ((1, 0.0), (4, 0.5),
                                                                                                    (5, 0.6))]
    outs = [TrackOutput(1, np.array([10, 10, 30, 90.0]), 1.0, np.array([0.0, 3.0, 1.0]), "world"),
            TrackOutput(4, np.array([12, 40, 28, 88.0]), 1.0, np.array([0.0, 3.3, 0.8]), "world"),
            TrackOutput(5, np.array([25, 12, 45, 90.0]), 1.0, np.array([0.38, 3.0, 1.0]), "world")]
    assert [o.id for o in mt._merge_duplicates(outs, None, 1.0)] == [1, 5]


def test_two_people_once_apart_stay_two_when_one_passes_behind_the_other():
    """A second track on a part of a person ends (its centre near, its box inside the person's); a track once
    seen apart from the other (boxes with a gap) is another person, and ends only at the same range: a person
    0.35 m behind another, overlapping it in the image, keeps the track; the same offset across the line of
    sight (two tracks on one person) does not."""
    from rimproc.model import Distortion, Intrinsics
    from rimproc.track.background import Background
    from rimproc.track.multi import MultiTracker, TrackerParams, TrackOutput, _gap_px, _Track

    bg = Background(np.full((20, 30), 5.0), np.full((20, 30), 1e-4), np.full((20, 30), 10))
    mt = MultiTracker(bg, Intrinsics(20.0, 20.0, 15.0, 10.0, 0.0), Distortion(), TrackerParams(),
                      np.random.default_rng(0))

    def run(behind_m, across_m, apart):
        mt.tracks = [_Track(1, None, np.zeros(3), np.zeros(3), np.zeros(4), 1.0, 0.0),
                     _Track(2, None, np.zeros(3), np.zeros(3), np.zeros(4), 1.0, 0.5)]
        if apart:       # an earlier frame saw them with a 5 px gap between their boxes
            mt._record_apart([TrackOutput(1, np.array([10, 10, 30, 90.0]), 1.0, np.zeros(3), "camera"),
                              TrackOutput(2, np.array([36, 12, 54, 86.0]), 1.0, np.zeros(3), "camera")])
            assert mt.tracks[1].apart_from == {1} and mt.tracks[0].apart_from == {2}
        else:           # boxes that touch leave no record
            mt._record_apart([TrackOutput(1, np.array([10, 10, 30, 90.0]), 1.0, np.zeros(3), "camera"),
                              TrackOutput(2, np.array([31, 12, 54, 86.0]), 1.0, np.zeros(3), "camera")])
            assert not mt.tracks[1].apart_from
        outs = [TrackOutput(1, np.array([10, 10, 30, 90.0]), 1.0, np.array([0.0, 0.0, 5.0]), "camera"),
                TrackOutput(2, np.array([14, 12, 32, 86.0]), 1.0, np.array([across_m, 0.0, 5.0 + behind_m]),
                            "camera")]
        return [o.id for o in mt._merge_duplicates(outs, None, 1.0)]

    assert run(0.35, 0.0, apart=False) == [1]          # never apart: a part of the person in front
    assert run(0.35, 0.0, apart=True) == [1, 2]        # a person behind
    assert run(0.0, 0.35, apart=True) == [1]           # at the same range: one person tracked twice
    assert _gap_px(np.array([0, 0, 5, 5.0]), np.array([8, 0, 12, 5.0])) == 2        # columns 6 and 7 between
    assert _gap_px(np.array([0, 0, 5, 5.0]), np.array([6, 3, 12, 9.0])) == 0        # touching
    assert _gap_px(np.array([0, 0, 5, 5.0]), np.array([2, 9, 4, 12.0])) == 3        # above and below


def test_two_tracks_reporting_one_box_are_one_person_however_far_their_centres():
    """Boxes overlapping by IoU 0.87 with centres 0.6 m apart (a re-identified track's lagging centre):
    the younger ends; at IoU 0.46 both stay; once seen apart, a 0.5 m range difference keeps both."""
    from rimproc.model import Distortion, Intrinsics
    from rimproc.track.background import Background
    from rimproc.track.multi import MultiTracker, TrackerParams, TrackOutput, _Track

    bg = Background(np.full((20, 30), 5.0), np.full((20, 30), 1e-4), np.full((20, 30), 10))
    mt = MultiTracker(bg, Intrinsics(20.0, 20.0, 15.0, 10.0, 0.0), Distortion(), TrackerParams(),
                      np.random.default_rng(0))
    a = np.array([144, 18, 155, 80.0])

    def run(box_b, centre_b, apart=False):
        mt.tracks = [_Track(1, None, np.zeros(3), np.zeros(3), np.zeros(4), 1.0, 0.0),
                     _Track(4, None, np.zeros(3), np.zeros(3), np.zeros(4), 1.0, 3.6)]
        if apart:
            mt.tracks[0].apart_from.add(4)
            mt.tracks[1].apart_from.add(1)
        outs = [TrackOutput(1, a, 1.0, np.array([0.0, 0.0, 5.0]), "camera"),
                TrackOutput(4, np.asarray(box_b, float), 1.0, np.asarray(centre_b, float), "camera")]
        return [o.id for o in mt._merge_duplicates(outs, None, 1.0)]

    from rimproc.track.boxes import iou
    assert iou(a, np.array([144, 18, 155, 72.0])) == pytest.approx(55 / 63)
    assert run([144, 18, 155, 72], [0.0, 0.6, 5.0]) == [1]                      # one box reported twice
    assert iou(a, np.array([140, 18, 151, 74.0])) == pytest.approx(0.463, abs=1e-3)
    assert run([140, 18, 151, 74], [0.0, 0.6, 5.0]) == [1, 4]                   # two people overlapping
    assert run([144, 18, 155, 72], [0.0, 0.0, 5.5], apart=True) == [1, 4]        # seen apart, 0.5 m behind
    assert run([144, 18, 155, 72], [0.0, 0.6, 5.05], apart=True) == [1]          # seen apart, same range


def test_a_coasting_track_keeps_its_height_and_a_measurement_jump_is_no_run():
    from rimproc.model import Distortion, Intrinsics
    from rimproc.track.background import Background
    from rimproc.track.multi import MultiTracker, TrackerParams, _Track

    bg = Background(np.full((20, 30), 5.0), np.full((20, 30), 1e-4), np.full((20, 30), 10))
    params = TrackerParams()
    mt = MultiTracker(bg, Intrinsics(20.0, 20.0, 15.0, 10.0, 0.0), Distortion(), params, np.random.default_rng(0))
    tr = _Track(1, None, np.array([0.0, 3.0, 0.9]), np.zeros(3), np.array([0, 0, 5, 5.0]), 1.0, 0.0)
    # a head-only window puts the body centre 1 m higher and 0.2 m further within 0.04 s
    mt._update_velocity(tr, np.array([0.0, 3.2, 1.9]), 1.04, 0.04, world=True)
    assert tr.velocity_m_s[2] == 0.0                                    # the height does not coast
    assert np.linalg.norm(tr.velocity_m_s) == pytest.approx(params.velocity_smoothing * params.max_speed_m_s)
    assert tr.predicted(1.5)[2] == pytest.approx(0.9)
    # in the camera frame (no pose) every axis is free: only the speed is bounded
    tr2 = _Track(2, None, np.zeros(3), np.zeros(3), np.array([0, 0, 5, 5.0]), 1.0, 0.0)
    mt._update_velocity(tr2, np.array([0.0, 0.02, 0.0]), 1.04, 0.04, world=False)
    np.testing.assert_allclose(tr2.velocity_m_s, [0.0, params.velocity_smoothing * 0.5, 0.0])


@pytest.mark.parametrize("method", METHODS)
def test_a_person_who_turns_while_hidden_keeps_the_identity(tmp_path, method):
    # walks right at 1.1 m/s, turns away from the camera while unseen for 2.2 s (11 frames at 5 Hz) and
    # comes back more than 2 m from where the straight prediction puts them (beyond its grown gate):
    # re-identified by walking reach from where they were last seen
    there = straight_walk((-2.0, 4.0), (0.0, 4.0), 10)
    turn = straight_walk((0.0, 4.0), (0.0, 6.5), 13)[1:]
    walk = hide_for(np.concatenate([there, turn]), 8, 11)
    path = tmp_path / "turn.h5"
    write_recording(path, SyntheticRoom(), [SyntheticPerson(1, walk)], 5.0, np.random.default_rng(6))
    tracks = track_recording(path, params=TrackParams(method=method))
    assert len(tracks.ids) == 1, tracks.ids
    frames = {r.frame for r in tracks.rows}
    assert max(frames) >= 20 and not frames & set(range(9, 19))


def test_a_piece_of_a_person_seen_in_the_frame_is_no_new_track():
    from rimproc.model import Distortion, Intrinsics
    from rimproc.track.background import Background
    from rimproc.track.multi import MultiTracker, TrackerParams, _Track
    from rimproc.track.threshold import Cluster

    bg = Background(np.full((20, 30), 5.0), np.full((20, 30), 1e-4), np.full((20, 30), 10))
    mt = MultiTracker(bg, Intrinsics(20.0, 20.0, 15.0, 10.0, 0.0), Distortion(), TrackerParams(method="threshold"),
                      np.random.default_rng(0))
    mt.tracks = [_Track(1, None, np.array([0.0, 3.0, 0.9]), np.zeros(3), np.array([10, 2, 14, 18.0]), 2.0, 0.0)]
    mt._next_id = 2
    cl = [Cluster(np.array([2, 4, 6, 16.0]), np.zeros((0, 2), int), 3.0, np.zeros(3)) for _ in range(2)]
    # the first 0.2 m from the person seen in this frame (an arm cut off by a range jump), the second 0.6 m
    meas = [(cl[0].box_px, np.array([0.2, 3.0, 0.9])), (cl[1].box_px, np.array([0.6, 3.0, 0.9]))]
    born = mt._births(2.0, np.full((20, 30), 3.0), cl, np.full((20, 30), -1), meas, {}, {}, "world")
    assert [b.position_m[0] for b in born] == [0.6] and [tr.id for tr in mt.tracks] == [1, 2]
    # the same two clusters as parts of a split between tracks' predictions are people of their own; as parts
    # of a cluster wider than one person (split without any track), the near one is half of the person seen
    for kind, born_x in (("tracks", [0.2, 0.6]), ("wide", [0.6])):
        mt.tracks = mt.tracks[:1]
        born = mt._births(2.0, np.full((20, 30), 3.0), cl, np.full((20, 30), -1), meas, {}, {0: kind, 1: kind},
                          "world")
        assert [b.position_m[0] for b in born] == born_x, kind



def test_a_person_cut_by_the_border_whose_particles_do_not_start_is_followed_on_the_cluster(tmp_path, monkeypatch):
    """The seed's start rule (more than a share of the particles must match the target histogram) can fail on
    a body cut by the image border, most of the particles' windows lying outside. Such a person is still
    born and reported with the cluster until the particles start; a person inside the image whose particles
    do not start is not born (the rule still filters clusters that are no person)."""
    import rimproc.track.multi as multi

    real = multi.initialise

    def start_only_uncut(d, background, box_px, *args, **kw):
        if box_px[0] <= 0:               # the start rule fails on every cluster cut by the left border
            return None, 0.0
        return real(d, background, box_px, *args, **kw)

    monkeypatch.setattr(multi, "initialise", start_only_uncut)
    walk = stop_for(straight_walk((-2.0, 4.0), (1.0, 4.0), 20), 0, 10)   # 2 s cut by the left border, then in
    path = tmp_path / "enter.h5"
    data = write_recording(path, SyntheticRoom(), [SyntheticPerson(1, walk)], 5.0, np.random.default_rng(8))
    assert data["box_px"][0, 0, 0] == 0 and data["box_px"][0, 0, 2] > 8
    tracks = track_recording(path, params=TrackParams(method="condensation"))
    assert tracks.ids == [1]
    by_frame = {r.frame: r.box_px for r in tracks.rows}
    assert all(_iou(by_frame[f], data["box_px"][f, 0]) > 0.7 for f in range(0, 10))
    assert score_tracking(path, tracks)["mota"] >= 0.95

    across = straight_walk((-0.8, 4.5), (0.8, 4.5), 12)          # inside the image all the time
    inside = tmp_path / "inside.h5"
    data = write_recording(inside, SyntheticRoom(), [SyntheticPerson(1, across)], 5.0, np.random.default_rng(9))
    assert np.all(data["box_px"][:, 0, 0] > 0) and np.all(data["box_px"][:, 0, 2] < 175)
    assert track_recording(inside, params=TrackParams(method="condensation")).ids == [1]
    monkeypatch.setattr(multi, "initialise", lambda *a, **k: (None, 0.0))
    assert track_recording(inside, params=TrackParams(method="condensation")).rows == []


def test_a_person_coming_out_from_behind_something_nearer_is_followed_on_the_cluster(tmp_path, monkeypatch):
    """A person half hidden by something nearer shows a strip of the body beside it; the seed's start rule can
    fail on that strip as on a body cut by the image border (the particles' windows lie on the occluder). Such
    a person is born and followed on the cluster until the particles start. The occluder here is a person who
    never moves (background, and nearer); the start rule is made to fail on every cluster beside it."""
    import rimproc.track.multi as multi

    still = np.repeat([[0.0, 2.5, 0.9]], 14, axis=0)                    # never moves: background, 2.5 m away
    walk = straight_walk((-0.25, 4.5), (1.3, 4.5), 14)                 # comes out from behind it, 4.5 m away
    path = tmp_path / "behind.h5"
    data = write_recording(path, SyntheticRoom(), [SyntheticPerson(1, still), SyntheticPerson(2, walk)], 5.0,
                           np.random.default_rng(12))
    occluder_right = int(data["box_px"][0, 0, 2])
    first = int(np.flatnonzero(np.all(np.isfinite(data["box_px"][:, 1]), axis=1))[0])
    assert data["box_px"][first, 1, 0] <= occluder_right + 2          # the strip starts at the occluder's side
    real = multi.initialise

    def start_only_away_from_the_occluder(d, background, box_px, *args, **kw):
        if box_px[0] <= occluder_right + 3:
            return None, 0.0
        return real(d, background, box_px, *args, **kw)

    monkeypatch.setattr(multi, "initialise", start_only_away_from_the_occluder)
    tracks = track_recording(path, params=TrackParams(method="condensation"))
    assert tracks.ids == [1]
    seen = sorted(r.frame for r in tracks.rows)
    visible = [f for f in range(len(walk)) if data["visible"][f, 1] > 0.2]
    assert seen[0] <= visible[0] + 1
    assert all(_iou(r.box_px, data["box_px"][r.frame, 1]) > 0.5 for r in tracks.rows)


def test_a_head_above_someone_nearer_is_its_persons_measurement_though_its_body_centre_is_too_high():
    """A person behind someone nearer shows the head above them; the head's body centre, taken from the part
    as from a whole body, is 0.7 m too high. The cluster is hidden below (something nearer lies under it), so
    only the distance on the floor counts: 0.1 m from the track's prediction, and the track takes the head,
    not a piece of the person behind 0.6 m away (three people crossing at 25 Hz). A cluster with the
    background below it keeps the 3D distance."""
    from rimproc.model import Distortion, Intrinsics
    from rimproc.track.background import Background
    from rimproc.track.multi import MultiTracker, TrackerParams, _Track
    from rimproc.track.threshold import Cluster

    bg = Background(np.full((20, 30), 5.0), np.full((20, 30), 1e-4), np.full((20, 30), 10))
    mt = MultiTracker(bg, Intrinsics(20.0, 20.0, 15.0, 10.0, 0.0), Distortion(), TrackerParams(method="threshold"),
                      np.random.default_rng(0))
    d = np.full((20, 30), 5.0)
    d[2:6, 3:8] = 4.0                     # the head, 4 x 5 px at 4 m
    d[6:20, 1:10] = 3.0                   # someone nearer right below it
    head = Cluster(np.array([3, 2, 7, 5.0]), np.argwhere(d == 4.0), 4.0, np.zeros(3))
    assert mt._hidden_below(head, d)
    d[6:20, 1:10] = 5.0                   # the background below it
    assert not mt._hidden_below(head, d)

    def taken(hidden_below):
        mt.tracks = [_Track(1, None, np.array([0.0, 3.0, 0.8]), np.zeros(3), np.array([10, 2, 14, 18.0]), 2.0, 0.0)]
        cl = [Cluster(np.array([2, 4, 6, 16.0]), np.zeros((0, 2), int), 3.0, np.zeros(3)) for _ in range(2)]
        meas = [(cl[0].box_px, np.array([0.1, 3.0, 1.54])), (cl[1].box_px, np.array([0.6, 3.0, 0.85]))]
        return mt._associate(2.04, cl, meas, hidden_below).get(0)

    assert taken([True, False]) == 0      # the head
    assert taken([False, False]) == 1     # in 3D the head is beyond the 0.7 m gate
    # its reported body centre keeps the height the track had in full view
    tr = mt.tracks[0]
    tr.height_m = 0.85
    kept = mt._keep_height(tr, np.array([0.1, 3.0, 1.54]), np.array([3, 2, 7, 5.0]), np.eye(4), partial_view=True)
    np.testing.assert_allclose(kept, [0.1, 3.0, 0.85])
    assert tr.height_m == 0.85


def _wall_camera(wall_m: float, h: int = 60, w: int = 80):
    """A threshold tracker of a 100 px camera looking level at a wall ``wall_m`` away (camera frame), its rays
    and a function giving the clusters of a range image."""
    from rimproc.camera import pixel_rays
    from rimproc.model import Distortion, Intrinsics
    from rimproc.track.background import Background, foreground_mask
    from rimproc.track.multi import MultiTracker, TrackerParams
    from rimproc.track.threshold import find_clusters

    intr = Intrinsics(100.0, 100.0, 40.0, 30.0, 0.0)
    bg = Background(np.full((h, w), wall_m), np.full((h, w), 1e-4), np.full((h, w), 10))
    params = TrackerParams(method="threshold")
    mt = MultiTracker(bg, intr, Distortion(), params, np.random.default_rng(0))
    rays = pixel_rays(w, h, intr, Distortion())[:, :, 0, :]

    def clusters_of(d):
        return find_clusters(d, foreground_mask(d, bg, params.background), rays, intr.fy, params.clusters,
                             bg.sigma_m, intr.fx)

    return mt, rays, clusters_of


def test_a_track_unseen_for_a_while_claims_no_part_of_a_cluster_its_prediction_falls_on():
    """A hidden person's coasting prediction falls on the person who hides them: the near person's cluster is
    not split for it (a part would put the hidden track on the near person; three people crossing at 25 Hz,
    then a re-identification 2 m off). A track seen in the previous frame still gets its part."""
    from rimproc.track.multi import _Track

    mt, _, clusters_of = _wall_camera(6.0)
    d = np.full((60, 80), 6.0)
    d[10:51, 30:50] = 3.0                     # two people side by side at 3 m, 0.6 m wide together: one cluster
    clusters, labels = clusters_of(d)
    assert len(clusters) == 1
    meas = [mt._measure(d, c.pixels, None) for c in clusters]
    centre = meas[0][1]
    box = clusters[0].box_px

    def split(unseen_s):
        mt.tracks = [_Track(1, None, centre - [0.15, 0, 0], np.zeros(3), box, 1.96, 0.0),
                     _Track(2, None, centre + [0.15, 0, 0], np.zeros(3), box, 2.0 - unseen_s, 0.0)]
        out, _, _, parts = mt._split_merged(2.0, d, clusters, labels, meas, None, None)
        return len(out), parts

    assert split(0.04) == (2, {0: "tracks", 1: "tracks"})
    assert split(1.0) == (1, {})


def test_a_track_seen_by_its_particles_alone_keeps_the_height_it_had_in_full_view(monkeypatch):
    """A Condensation track without a cluster reports the foreground in its particles' window, a view of the
    person that may be a piece (a hand 3 px from the side as the person leaves: its body centre, taken as
    from a whole body, 0.39 m low at 10 Hz). The track keeps the height it had in full view. Here the
    clustering finds nothing in the last frame while the particles still see the whole person."""
    import rimproc.track.multi as multi
    from rimproc.track.background import background_from_frames
    from tests.support.synthetic import camera_pose, render_sequence

    room = SyntheticRoom()
    n = 8
    data = render_sequence(room, [SyntheticPerson(1, straight_walk((-0.6, 4.0), (0.0, 4.0), n))],
                           np.random.default_rng(5))
    empty = render_sequence(room, [SyntheticPerson(1, np.full((n, 3), np.nan))], np.random.default_rng(6))
    params = multi.TrackerParams(method="condensation")
    mt = multi.MultiTracker(background_from_frames(empty["distance"], params.background), room.intrinsics,
                            room.distortion, params, np.random.default_rng(0))
    real = multi.find_clusters
    heights, frame = [], {"t": 0}
    monkeypatch.setattr(multi, "find_clusters", lambda d, fg, *a, **k: (
        ([], np.full(d.shape, -1)) if frame["t"] == n - 1 else real(d, fg, *a, **k)))
    for t in range(n):
        frame["t"] = t
        out = mt.step(t / 5.0, data["distance"][t], camera_pose(room))
        assert [o.id for o in out] == [1]
        heights.append(out[0].position_m[2])
    assert np.std(heights[:-1]) < 0.03
    assert heights[-1] == heights[-2]  # kept, not taken anew from the window's pixels


def test_without_a_camera_pose_the_body_centre_is_at_the_persons_own_range():
    """With no camera pose a body centre lies on the ray through the box centre at the range of the person's
    own pixels plus half a torso; the box's other pixels are the wall behind (between the legs, beside the
    body) and had put the centre up to 0.9 m too far. Synthetic room without /meta/camera_pose."""
    from rimproc.track.background import background_from_frames
    from rimproc.track.multi import MultiTracker, TrackerParams
    from tests.support.synthetic import camera_pose, render_sequence

    room = SyntheticRoom(noise_m=0.0)
    n = 6
    data = render_sequence(room, [SyntheticPerson(1, straight_walk((-0.8, 4.0), (0.4, 3.6), n))],
                           np.random.default_rng(2))
    empty = render_sequence(room, [SyntheticPerson(1, np.full((n, 3), np.nan))], np.random.default_rng(3))
    T = camera_pose(room)
    for method in METHODS:
        params = TrackerParams(method=method)
        mt = MultiTracker(background_from_frames(empty["distance"], params.background), room.intrinsics,
                          room.distortion, params, np.random.default_rng(0))
        for t in range(n):
            d = data["distance"][t].copy()
            # arms held out: thin, at the body's range, 8 px beside it, so that most of the box is the wall
            v, u = np.nonzero(data["instance"][t] == 1)
            r = float(np.median(d[v, u]))
            sh, hip = v.min() + (v.max() - v.min()) // 5, v.min() + (v.max() - v.min()) // 2
            d[sh, u.min() - 8:u.max() + 9] = r
            d[sh:hip, u.min() - 8] = d[sh:hip, u.max() + 8] = r
            out = mt.step(t / 5.0, d, None)
            assert [o.frame_name for o in out] == ["camera"]
            truth_cam = T[:3, :3].T @ (data["position_m"][t, 0] - T[:3, 3])
            # the cylinder's semi-axis along the ray is 0.14-0.22 m; body_depth_m is 0.08
            assert np.linalg.norm(out[0].position_m - truth_cam) < 0.2, (method, t)


def test_a_cluster_whose_measurement_is_beyond_a_tracks_gate_is_still_split_for_the_track_it_falls_on():
    """A person 1.2 m behind another, joined to them by the flying pixels between their ranges: one cluster,
    whose measurement is the near person's. The far track's prediction lies beyond the gate of that measurement
    (three people crossing at 25 Hz, seed 163: all three in one cluster, measured as none of them), but it
    projects onto the cluster: the cluster is split between both tracks, and the far track's part is the far
    person's pixels. A person wholly hidden behind the near one is not: the cluster has no pixel at their range."""
    from rimproc.camera import project
    from rimproc.track.multi import _Track

    mt, rays, clusters_of = _wall_camera(7.0)
    params = mt.params
    d = np.full((60, 80), 7.0)
    d[10:51, 26:45] = 3.0                                   # the near person
    for k, r in enumerate((3.25, 3.5, 3.75, 4.0)):
        d[10:51, 45 + k] = r                                # flying pixels between the two ranges
    d[4:48, 49:56] = 4.2                                    # the far person, beside and above the near one
    d[4:10, 40:49] = 4.2
    clusters, labels = clusters_of(d)
    assert len(clusters) == 1
    meas = [mt._measure(d, c.pixels, None) for c in clusters]
    near_m = meas[0][1]
    far_m = rays[26, 52] * (4.2 + params.body_depth_m)       # the far person's body centre
    assert np.linalg.norm(far_m - near_m) > params.gate_m
    u, v = project(far_m, mt.intr, mt.dist)
    assert labels[int(round(v)), int(round(u))] == 0         # ... projects onto the cluster
    box = clusters[0].box_px
    mt.tracks = [_Track(1, None, near_m, np.zeros(3), box, 1.96, 0.0),
                 _Track(2, None, far_m, np.zeros(3), box, 1.96, 0.0)]
    out, _, _, parts = mt._split_merged(2.0, d, clusters, labels, meas, None, None)
    assert parts == {0: "tracks", 1: "tracks"}
    far_part = out[1]
    assert np.mean(np.abs(d[far_part.pixels[:, 0], far_part.pixels[:, 1]] - 4.2) < 0.3) > 0.8
    assert np.mean(d[out[0].pixels[:, 0], out[0].pixels[:, 1]] == 3.0) > 0.9
    # a person wholly hidden behind the near one projects onto the near one's cluster, which has no pixel at
    # their range: it is not theirs to split (held-out seed 168: a part of the near person had put the hidden
    # track on them, 1 m off)
    alone = np.full((60, 80), 7.0)
    alone[10:51, 26:45] = 3.0
    near_clusters, near_labels = clusters_of(alone)
    hidden_m = rays[30, 35] * (4.2 + params.body_depth_m)
    assert mt._falls_on(hidden_m, alone, near_clusters, near_labels, None) is None
    assert mt._falls_on(far_m, d, clusters, labels, None) == 0


def test_without_a_pose_a_persons_legs_below_a_gap_are_no_second_person():
    """In the camera frame y points down the image: a torso and its legs, two clusters with rows lost between
    them, lie 1.1 m apart in camera x, y but 0.1 m apart in camera x, z, the plane the floor is nearest to.
    The legs are a piece of the person seen in the frame, not a new person (side by side at 25 Hz without a
    pose or a floor in view: MOTA .477 with two tracks on each person)."""
    mt, _, clusters_of = _wall_camera(7.0)
    d = np.full((60, 80), 7.0)
    d[8:30, 35:46] = 4.0                      # the torso
    d[38:58, 36:45] = 4.1                     # the legs, 8 rows (0.32 m) below it
    clusters, _ = clusters_of(d)
    assert len(clusters) == 2
    out = mt.step(0.0, d)
    assert len(out) == 1
