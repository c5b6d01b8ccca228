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
