"""One person, one track: a second track on a person ends, two people passing each other do not."""

import numpy as np

from rimproc.track.duplicates import duplicate_ids
from rimproc.track.multi import TrackOutput, _Track
from rimproc.track.params import TrackerParams


def _track(tid, born_s, velocity, apart=()):
    return _Track(tid, None, np.zeros(3), np.asarray(velocity, float), np.zeros(4), 2.0, born_s,
                  apart_from=set(apart))


def _out(tid, box, pos):
    return TrackOutput(tid, np.asarray(box, float), 1.0, np.asarray(pos, float), "world")


# two boxes, the second 80 % inside the first, centres 0.3 m apart at the same range from the camera (at 0)
BOXES = ((80, 8, 110, 105), (86, 8, 116, 100))
POS = ((3.75, 2.18, 1.0), (3.9, 1.93, 1.02))


def _ended(tracks):
    outputs = [_out(t.id, b, p) for t, b, p in zip(tracks, BOXES, POS)]
    return duplicate_ids(outputs, {t.id: t for t in tracks}, TrackerParams(), 2.0, lambda p: p)


def test_two_people_walking_past_each_other_at_the_same_range_keep_their_tracks():
    """Followed for 2 s, seen apart before, walking in opposite directions: two people, not a part of one."""
    assert _ended([_track(2, 0.0, (-1.0, 0.2, 0), apart=[3]), _track(3, 0.0, (0.9, 0.5, 0), apart=[2])]) == set()


def test_a_second_track_on_a_part_of_a_person_ends():
    """The same geometry with one velocity is a part of the person: the younger ends; so when the younger
    is too new for its velocity to count."""
    assert _ended([_track(2, 0.0, (-1.0, 0.2, 0), apart=[3]), _track(3, 0.5, (-0.9, 0.2, 0), apart=[2])]) == {3}
    assert _ended([_track(2, 0.0, (-1.0, 0.2, 0), apart=[3]), _track(3, 1.8, (0.9, 0.5, 0), apart=[2])]) == {3}
