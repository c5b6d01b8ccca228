"""People cut by the image's side: boxes that reach the side, and body centres from the frames in full view."""

from dataclasses import replace

import numpy as np
import pytest

from rimproc import TrackParams, track_recording
from rimproc.track.cut import to_border
from rimproc.track.params import TrackerParams
from rimproc.track.runner import TrackRow, smooth_rows
from rimproc.track.trajectory import smooth_trajectory
from tests.support.synthetic import SyntheticPerson, SyntheticRoom, straight_walk, write_recording

W, H = 176, 144


def _row(frame, box, pos=(0.0, 4.0, 0.9), track_id=7):
    return TrackRow(frame, frame / 25.0, track_id, tuple(float(b) for b in box), 1.0, tuple(pos), "world")


def test_a_box_within_the_margin_of_a_side_reaches_it():
    rows = [_row(0, (2, 30, 20, 120)), _row(1, (150, 1, 173, 141)), _row(2, (3, 30, 172, 140)),
            _row(3, (0, 0, 175, 143))]
    out = to_border(rows, W, H, margin_px=2)
    assert out[0].box_px == (0.0, 30.0, 20.0, 120.0)
    assert out[1].box_px == (150.0, 0.0, 175.0, 143.0)
    assert out[2] == rows[2] and out[3] == rows[3]            # 3 px short of every side; already at them
    assert to_border(rows, W, H, margin_px=0) == rows


def test_a_measurement_of_large_sigma_is_followed_by_the_motion_of_the_others():
    """A straight walk whose last four positions are biased 0.3 m (the centre of the part in view): given
    their own large sigma the smoother keeps to the line of the others; with one sigma it follows the bias."""
    t = np.arange(30) / 25.0
    truth = np.column_stack([1.0 + 1.2 * t, 2.0 - 0.3 * t, np.full_like(t, 0.95)])
    rng = np.random.default_rng(1)
    meas = truth + 0.03 * rng.standard_normal(truth.shape)
    meas[-4:, 0] -= 0.3 * np.arange(1, 5) / 4
    sigma = np.full(len(t), 0.06)
    sigma[-4:] = 0.5
    err_one = np.abs(smooth_trajectory(t, meas, 2.0, 0.06)[-4:, 0] - truth[-4:, 0])
    err_own = np.abs(smooth_trajectory(t, meas, 2.0, sigma)[-4:, 0] - truth[-4:, 0])
    assert err_one.max() > 0.15
    assert err_own.max() < 0.06
    np.testing.assert_allclose(smooth_trajectory(t, truth, 2.0, sigma), truth, atol=1e-9)


def test_rows_cut_by_a_side_get_the_side_sigma():
    t = np.arange(12)
    pos = [(1.0 + 0.05 * k, 4.0, 0.9) for k in t]
    boxes = [(100 + 5 * k, 30, 124 + 5 * k, 120) for k in t]
    boxes[-3:] = [(160, 30, 175, 120), (165, 40, 174, 120), (170, 60, 175, 110)]
    pos[-3:] = [(p[0] - 0.2, p[1], p[2]) for p in pos[-3:]]    # the part in view: its centre lags
    rows = [_row(int(k), b, p) for k, b, p in zip(t, boxes, pos)]
    plain = smooth_rows(rows, 2.0, 0.06)
    side = smooth_rows(rows, 2.0, 0.06, side_sigma_m=0.5, width_px=W, margin_px=2, num_frames=20)
    assert [r.box_px for r in side] == [r.box_px for r in rows]
    x_true = 1.0 + 0.05 * t[-3:]
    assert np.abs([r.position_m[0] for r in plain[-3:]] - x_true).max() > 0.1
    assert np.abs([r.position_m[0] for r in side[-3:]] - x_true).max() < 0.05
    # a lag beyond half a body's width is not all mended: the centre moves out by 0.25 m at most
    far = [replace(r, position_m=(r.position_m[0] - 0.3, *r.position_m[1:])) if k >= 9 else r
           for k, r in enumerate(rows)]
    moved = [a.position_m[0] - b.position_m[0]
             for a, b in zip(smooth_rows(far, 2.0, 0.06, side_sigma_m=0.5, width_px=W, margin_px=2, num_frames=20)[-3:],
                             far[-3:])]
    assert max(moved) == pytest.approx(0.25, abs=1e-9)
    # the recording ends with the person still cut by the side (standing there, or walking along it): no one
    # walked out, and the rows are measurements as any other
    assert smooth_rows(rows, 2.0, 0.06, side_sigma_m=0.5, width_px=W, margin_px=2, num_frames=12) == plain


def test_the_side_sigma_is_on_the_floor_plane_the_height_kept_in_full_view_stays():
    """A runner's body centre bobs (here it falls 0.1 m over the last frames in view, then the track keeps its
    height while cut): the crossing frames' heights stay measurements of ``meas_sigma_m``, so the falling
    velocity does not carry them down, while their horizontal centres follow the walk."""
    t = np.arange(12)
    z = [0.95 - (0.025 * (k - 5) if 5 <= k < 9 else 0.0) for k in t]
    z[-3:] = [z[8]] * 3                                       # the height kept while cut
    pos = [(1.0 + 0.05 * k, 4.0, zk) for k, zk in zip(t, z)]
    boxes = [(100 + 5 * k, 30, 124 + 5 * k, 120) for k in t]
    boxes[-3:] = [(160, 30, 175, 120), (165, 40, 174, 120), (170, 60, 175, 110)]
    pos[-3:] = [(p[0] - 0.2, p[1], p[2]) for p in pos[-3:]]
    rows = [_row(int(k), b, p) for k, b, p in zip(t, boxes, pos)]
    side = smooth_rows(rows, 2.0, 0.06, side_sigma_m=0.5, width_px=W, margin_px=2, num_frames=20)
    plain = smooth_rows(rows, 2.0, 0.06)
    assert np.abs([r.position_m[0] for r in side[-3:]] - (1.0 + 0.05 * t[-3:])).max() < 0.05
    np.testing.assert_allclose([r.position_m[2] for r in side], [r.position_m[2] for r in plain], atol=1e-9)
    # in the camera frame (no pose) the floor plane is x, z and the height is y
    cam = [replace(r, position_m=(r.position_m[0], -r.position_m[2], r.position_m[1]), frame_name="camera")
           for r in rows]
    side_cam = smooth_rows(cam, 2.0, 0.06, side_sigma_m=0.5, width_px=W, margin_px=2, num_frames=20)
    np.testing.assert_allclose([r.position_m[1] for r in side_cam], [-r.position_m[2] for r in plain], atol=1e-9)
    np.testing.assert_allclose([r.position_m[0] for r in side_cam], [r.position_m[0] for r in side], atol=1e-9)


def test_crossing_rows_are_the_cut_runs_that_start_or_end_a_track_inside_the_recording():
    from rimproc.track.runner import crossing_rows

    frames = np.arange(5, 25)
    t = frames / 10.0
    cut = np.zeros(20, bool)
    cut[:3] = cut[-9:] = cut[10] = True
    got = crossing_rows(frames, cut, t, 40, window_s=0.6)
    assert np.flatnonzero(got).tolist() == [0, 1, 2, 13, 14, 15, 16, 17, 18, 19]   # the last 0.6 s of the run
    assert not crossing_rows(frames, cut, t, 25, 0.6)[-9:].any()                   # the recording ends there
    assert not crossing_rows(frames - 5, cut, t - 0.5, 40, 0.6)[:3].any()          # it starts there


@pytest.mark.parametrize("method", ("threshold", "condensation"))
def test_a_person_leaving_at_the_side_keeps_the_horizontal_position_of_the_walk(tmp_path, method):
    """A person walks out of the right side: the centre of the part in view lags the body's, more the less
    is in view; the smoother, told these frames are cut, keeps them on the walk (synthetic cylinder people,
    truth from the renderer)."""
    walk = straight_walk((-0.6, 4.0), (3.0, 4.0), 38)       # out of view for the last frames
    path = tmp_path / "leave.h5"
    data = write_recording(path, SyntheticRoom(), [SyntheticPerson(1, walk)], 10.0, np.random.default_rng(4))
    cut = data["box_px"][:, 0, 2] >= W - 1
    assert 4 <= cut.sum() <= 15
    err = {}
    for side in (None, TrackerParams().smooth_side_sigma_m):
        tracks = track_recording(path, params=TrackParams(method=method, tracker=TrackerParams(
            method=method, smooth_side_sigma_m=side)))
        xy = {r.frame: np.asarray(r.position_m[:2]) - data["position_m"][r.frame, 0, :2] for r in tracks.rows}
        err[side] = np.array([np.linalg.norm(xy[f]) for f in np.flatnonzero(cut) if f in xy])
        whole = np.array([np.linalg.norm(xy[f]) for f in np.flatnonzero(~cut) if f in xy])
    told = err[TrackerParams().smooth_side_sigma_m]
    assert told.size >= 3
    assert err[None].max() > 0.15                                 # the centre of the part in view
    assert told.max() < 0.7 * err[None].max()
    assert np.sqrt(np.mean(told ** 2)) < max(0.1, 2 * np.sqrt(np.mean(whole ** 2)))
