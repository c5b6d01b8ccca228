"""Body centres of people cut by the image border, completed from the frames where they are wholly in view."""

import numpy as np
import pytest

from rimproc import TrackParams, track_recording
from rimproc.track.cut import complete_cut_rows
from rimproc.track.params import TrackerParams
from rimproc.track.runner import TrackRow
from tests.support.synthetic import SyntheticPerson, SyntheticRoom, straight_walk, write_recording

FX = 200.0
W, H = 176, 144


def _pose() -> np.ndarray:
    """Camera at the origin, 1.5 m high, looking along the world's +y (x right, z up)."""
    T = np.eye(4)
    T[:3, :3] = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
    T[:3, 3] = [0.0, 0.0, 1.5]
    return T


def _row(frame, u0, u1, v0, pos):
    return TrackRow(frame, frame / 25.0, 7, (float(u0), float(v0), float(u1), 120.0), 1.0, tuple(pos), "world")


def test_a_person_cut_by_the_side_gets_the_height_and_the_missing_half_width_of_full_view():
    """Rows built analytically: a 0.5 m wide person 4 m ahead, wholly in view in two frames, then leaving at the
    right border with 0.2 m of the body in view, its visible part's centre 0.15 m inside and 0.3 m too low."""
    T = _pose()
    rng_m = 4.0
    whole_px = 0.5 * FX / rng_m                       # 25 px
    rows = [_row(0, 100, 100 + whole_px - 1, 30, (0.0, 4.0, 0.95)), _row(1, 110, 110 + whole_px - 1, 30, (0.1, 4.0, 0.95))]
    visible_px = 0.2 * FX / rng_m                     # 10 px against the right border
    rows.append(_row(2, W - visible_px, W - 1, 40, (1.05, 4.0, 0.65)))
    rows.append(_row(3, 60, 70, 0, (-0.5, 4.0, 0.40)))              # cut by the top only: height only
    out = complete_cut_rows(rows, W, H, T, FX)
    assert out[:2] == rows[:2]
    x, y, z = out[2].position_m
    # widths in metres at the range of each row's centre: 25 px at 4.04 m in full view, 10 px at 4.22 m cut
    person_m = whole_px * np.mean([np.linalg.norm([x0, 4.0, 0.95 - 1.5]) for x0 in (0.0, 0.1)]) / FX
    seen_m = visible_px * np.linalg.norm([1.05, 4.0, 0.65 - 1.5]) / FX
    assert z == pytest.approx(0.95)
    assert x == pytest.approx(1.05 + 0.5 * (person_m - seen_m))
    assert y == pytest.approx(4.0)
    assert out[3].position_m == pytest.approx((-0.5, 4.0, 0.95))
    # a track never seen whole, and positions in the camera frame, are left as they are
    assert complete_cut_rows(rows[2:3], W, H, T, FX) == rows[2:3]
    assert complete_cut_rows(rows, W, H, None, FX) == rows


@pytest.mark.parametrize("method", ("threshold", "condensation"))
def test_a_person_entering_at_the_border_is_placed_by_full_view_not_by_the_visible_part(tmp_path, method):
    """A person walks in from the left border: on the cut frames the body centre from the visible part lies
    inside and low; completed, it is where the person is (synthetic cylinder people, truth from the renderer)."""
    walk = straight_walk((-2.2, 4.0), (0.6, 4.0), 30)
    path = tmp_path / "enter.h5"
    data = write_recording(path, SyntheticRoom(), [SyntheticPerson(1, walk)], 10.0, np.random.default_rng(3))
    cut = data["box_px"][:, 0, 0] <= 0
    assert 4 <= cut.sum() <= 15
    errors = {}
    for complete in (False, True):
        tracks = track_recording(path, params=TrackParams(method=method, tracker=TrackerParams(
            method=method, complete_cut=complete, smooth_accel_m_s2=None)))
        err = {r.frame: np.linalg.norm(np.asarray(r.position_m) - data["position_m"][r.frame, 0]) for r in tracks.rows}
        errors[complete] = np.array([err[f] for f in np.flatnonzero(cut) if f in err])
    assert errors[True].size >= 3
    assert np.sqrt(np.mean(errors[True] ** 2)) < 0.5 * np.sqrt(np.mean(errors[False] ** 2))
    assert errors[True].max() < 0.12
