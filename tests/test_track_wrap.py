"""A wall beyond the unambiguous range reads near (its phase wrapped); a person standing in front of it stays tracked.

Analytic range images of a cylinder person (tests.support.synthetic) whose distances are taken modulo the
unambiguous range of the recording's 20 MHz.
"""

import h5py
import numpy as np

from rimproc import TrackParams, score_tracking, track_recording
from rimproc.track.params import TrackerParams
from tests.support.synthetic import SyntheticPerson, SyntheticRoom, stop_for, straight_walk, write_recording

C_M_S = 299792458.0


def test_a_person_standing_before_a_wall_beyond_the_unambiguous_range_is_not_taken_into_the_background(tmp_path):
    room = SyntheticRoom(wall_y_m=7.7)                         # the wall is 7.7-8.5 m away; 7.49 m is unambiguous
    walk = stop_for(straight_walk((-1.6, 6.7), (1.6, 6.7), 20), 10, 14)   # stands for 14 of 34 frames, 6.8 m away
    path = tmp_path / "wrap.h5"
    write_recording(path, room, [SyntheticPerson(1, walk)], 10.0, np.random.default_rng(3))
    wrap_m = C_M_S / (2 * 20e6)
    with h5py.File(path, "r+") as f:
        d = f["distance"][:]
        assert (d > wrap_m).mean() > 0.2
        f["distance"][...] = np.mod(d, wrap_m)                 # what the camera reads
    scores = {}
    for unwrap in (None, TrackerParams().unwrap_below_m):
        tracker = TrackerParams(method="threshold", unwrap_below_m=unwrap)
        tracks = track_recording(path, None, TrackParams(method="threshold", tracker=tracker))
        scores[unwrap] = score_tracking(path, tracks)
    # read as it is, the wall is nearer than the person, the background starts from a pixel's far ranges and
    # takes the standing person in
    assert scores[None]["mota"] < 0.5
    assert scores[TrackerParams().unwrap_below_m]["mota"] == 1.0
    assert scores[TrackerParams().unwrap_below_m]["idf1"] == 1.0
