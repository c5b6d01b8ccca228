"""A person's path with pauses: standing still at a waypoint for the given time, then walking on."""

import numpy as np
import pytest

from simbench.person_path import PathTimeline, PersonSpec


def test_pause_at_inner_waypoint_holds_position_and_delays_arrival():
    spec = PersonSpec(id=1, waypoints_m=((0.0, 0.0), (2.0, 0.0), (2.0, 3.0)), speed_m_s=1.0, pauses_s=(0.0, 8.0))
    tl = PathTimeline(spec)
    assert tl.arrive_s == pytest.approx(2.0 + 8.0 + 3.0)
    for t in (2.0, 4.0, 9.9):
        np.testing.assert_allclose(tl.point_at_arc(tl.arc_at(t)), [2.0, 0.0], atol=1e-12)
        assert tl.walking_at(t) is None or t == 2.0
    assert tl.walking_at(1.0) == (0.0, 2.0)
    assert tl.walking_at(11.0) == (10.0, 13.0)
    np.testing.assert_allclose(tl.point_at_arc(tl.arc_at(11.5)), [2.0, 1.5], atol=1e-12)
    assert tl.walked_time_s(11.5) == pytest.approx(3.5)  # the clip's clock skips the pause


def test_no_pause_timeline_is_unchanged_and_first_pause_delays_start():
    plain = PathTimeline(PersonSpec(id=1, waypoints_m=((0.0, 0.0), (3.0, 0.0)), start_s=0.5))
    assert plain.legs == [(0.5, 0.5 + 3.0 / 1.2, 0.0)]
    assert plain.walked_time_s(1.7) == 1.7 - 0.5
    late = PathTimeline(PersonSpec(id=1, waypoints_m=((0.0, 0.0), (3.0, 0.0)), start_s=0.5, pauses_s=(2.0,)))
    assert late.start_s == 2.5 and late.arc_at(2.4) == 0.0


def test_pauses_are_checked():
    with pytest.raises(ValueError, match="pauses_s"):
        PersonSpec(id=1, waypoints_m=((0.0, 0.0), (1.0, 0.0)), pauses_s=(0.0, -1.0))
    with pytest.raises(ValueError, match="pauses_s"):
        PersonSpec(id=1, waypoints_m=((0.0, 0.0),), pauses_s=(1.0, 2.0))
