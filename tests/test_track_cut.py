"""Body heights of people cut by the image border, completed from the frames where they are wholly in view."""

import numpy as np
import pytest

from rimproc import TrackParams, track_recording
from rimproc.track.cut import complete_cut_rows
from rimproc.track.params import TrackerParams
from rimproc.track.runner import TrackRow
from tests.support.synthetic import SyntheticPerson, SyntheticRoom, straight_walk, write_recording

W, H = 176, 144


def _row(frame, box, pos, track_id=7, frame_name="world"):
    return TrackRow(frame, frame / 25.0, track_id, tuple(float(b) for b in box), 1.0, tuple(pos), frame_name)


def test_a_box_cut_by_the_side_or_top_takes_the_height_of_full_view():
    rows = [_row(0, (100, 30, 124, 120), (0.0, 4.0, 0.95)), _row(1, (110, 30, 134, 120), (0.1, 4.0, 0.97)),
            _row(2, (166, 40, 175, 120), (1.05, 4.0, 0.65)),       # leaving at the right border, top too low
            _row(3, (60, 0, 70, 120), (-0.5, 4.0, 0.40)),          # cut by the top
            _row(4, (0, 50, 8, 120), (-1.0, 4.0, 0.50)),           # entering at the left
            _row(5, (80, 20, 100, 143), (0.2, 2.0, 0.80))]         # cut by the bottom only: measured as it is
    out = complete_cut_rows(rows, W, H)
    assert out[:2] == rows[:2] and out[5] == rows[5]
    for k, xy in ((2, (1.05, 4.0)), (3, (-0.5, 4.0)), (4, (-1.0, 4.0))):
        assert out[k].position_m == pytest.approx((*xy, 0.96))
    # another track's rows, a track never seen whole and positions in the camera frame are left as they are
    other = [_row(6, (0, 50, 8, 120), (-1.0, 4.0, 0.5), track_id=8)]
    assert complete_cut_rows(rows + other, W, H)[-1] == other[0]
    camera = [_row(f, r.box_px, r.position_m, frame_name="camera") for f, r in enumerate(rows)]
    assert complete_cut_rows(camera, W, H) == camera


def test_a_box_within_the_margin_of_the_border_counts_as_cut():
    """The median filter and the border's mixed pixels take a leaving body's outermost columns: a box
    ending 2 px short of the side is cut with a 2 px margin, not without; a box in full view 3 px from
    it is not, and no longer gives the full-view height with a 3 px margin."""
    rows = [_row(0, (100, 30, 124, 120), (0.0, 4.0, 0.95)), _row(1, (140, 30, 172, 120), (0.8, 4.0, 0.97)),
            _row(2, (160, 76, 173, 120), (1.05, 4.0, 0.45)), _row(3, (2, 60, 12, 120), (-1.0, 4.0, 0.5))]
    assert complete_cut_rows(rows, W, H)[2:] == rows[2:]
    out = complete_cut_rows(rows, W, H, margin_px=2)
    assert out[:2] == rows[:2]
    assert out[2].position_m == pytest.approx((1.05, 4.0, 0.96))
    assert out[3].position_m == pytest.approx((-1.0, 4.0, 0.96))
    out3 = complete_cut_rows(rows, W, H, margin_px=3)
    assert out3[1].position_m == pytest.approx((0.8, 4.0, 0.95))   # box 1 is cut now: the median of row 0 alone


@pytest.mark.parametrize("method", ("threshold", "condensation"))
def test_a_person_entering_at_the_border_gets_the_height_of_full_view(tmp_path, method):
    """A person walks in from the left border: on the cut frames the top of the visible part is not the head
    and the height from it is too low; completed, the body centre's height is the person's (synthetic cylinder
    people, truth from the renderer)."""
    walk = straight_walk((-2.2, 4.0), (0.6, 4.0), 30)
    path = tmp_path / "enter.h5"
    data = write_recording(path, SyntheticRoom(), [SyntheticPerson(1, walk)], 10.0, np.random.default_rng(3))
    cut = data["box_px"][:, 0, 0] <= 0
    assert 4 <= cut.sum() <= 15
    dz = {}
    for complete in (False, True):
        tracks = track_recording(path, params=TrackParams(method=method, tracker=TrackerParams(
            method=method, complete_cut=complete, smooth_accel_m_s2=None)))
        err = {r.frame: r.position_m[2] - data["position_m"][r.frame, 0, 2] for r in tracks.rows}
        dz[complete] = np.array([err[f] for f in np.flatnonzero(cut) if f in err])
        # the height error in full view: the share 0.544 of the stature is the humanoid's pelvis, not the
        # synthetic cylinder's centre (0.9 of 1.78 m), 7 cm; the completion can only be as good as full view
        dz_whole = float(np.median([err[f] for f in np.flatnonzero(~cut) if f in err]))
    assert dz[True].size >= 3
    assert np.abs(dz[False] - dz_whole).max() > 0.2              # the visible top is not the head
    assert np.abs(dz[True] - dz_whole).max() < 0.01


def test_a_box_reaches_the_floor_beneath_the_person_unless_something_nearer_hides_the_legs(tmp_path):
    """The feet are never foreground (within the background test's minimum difference of the floor): the box of
    the foreground ends above the soles, the reported box reaches the floor point beneath the body centre. Legs
    hidden by a nearer object (rows set 1 m nearer than the person) stop it above the object."""
    from rimproc.track.multi import MultiTracker
    from rimproc.track.occlusion import down_to_floor
    from tests.support.synthetic import camera_pose, render_sequence

    room = SyntheticRoom()
    walk = straight_walk((-0.6, 4.0), (0.6, 4.0), 12)
    path = tmp_path / "walk.h5"
    data = write_recording(path, room, [SyntheticPerson(1, walk)], 10.0, np.random.default_rng(4))
    bottom = {}
    for floor in (False, True):
        rows = track_recording(path, params=TrackParams(tracker=TrackerParams(floor_box=floor))).rows
        bottom[floor] = np.array([r.box_px[3] - data["box_px"][r.frame, 0, 3] for r in rows])
    assert np.median(bottom[False]) <= -2                 # the foreground's box ends above the soles
    assert abs(np.median(bottom[True])) <= 1

    frame = render_sequence(room, [SyntheticPerson(1, walk[:1])], np.random.default_rng(5))
    d = frame["distance"][0]
    true_box = frame["box_px"][0, 0]
    box = true_box.copy()
    box[3] -= 6                                          # what the foreground gives
    T = camera_pose(room)
    mt = MultiTracker(_background(d), room.intrinsics, room.distortion, TrackerParams(), np.random.default_rng(0))
    p = mt.params

    def down(image):
        return down_to_floor(box, frame["position_m"][0, 0], image, T, room.intrinsics, room.distortion, mt.rays_cam,
                             p.body_depth_m, p.person_depth_m, p.body_radius_m, p.clusters.min_part_pixels)

    grown = down(d)
    # the floor point beneath the body's axis, not beneath its front (0.14 m nearer): up to 2 px short
    assert 0 <= true_box[3] - grown[3] <= 2 and np.all(grown[:3] == box[:3])
    hidden = d.copy()
    hidden[int(box[3]) + 3:, :] = 3.0                    # 1 m nearer than the person, below the box's 3rd row
    grown = down(hidden)
    assert grown[3] == box[3] + 2


def _background(d):
    from rimproc.track.background import Background

    return Background(np.full(d.shape, 9.0), np.full(d.shape, 0.01), np.full(d.shape, 10))
