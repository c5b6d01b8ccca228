"""The tracker's pixel quantities follow the camera's angular resolution (rimproc.track.pixel_scale)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rimproc.model import Intrinsics
from rimproc.track.params import TrackerParams
from rimproc.track.pixel_scale import pixel_scale, scaled_to_camera
from tests.support.synthetic import SyntheticPerson, SyntheticRoom, straight_walk, write_recording


def test_sizes_of_a_person_scale_with_the_focal_length_and_sizes_of_the_noise_do_not():
    p = TrackerParams()
    two = scaled_to_camera(p, 400.0)
    assert pixel_scale(p, 400.0) == 2.0
    assert two.clusters.min_pixels == 4 * p.clusters.min_pixels  # an area
    assert two.clusters.merge_gap_px == 2 * p.clusters.merge_gap_px
    assert (two.apart_px, two.band_px) == (2 * p.apart_px, 2 * p.band_px)
    n, n2 = p.condensation.noise, two.condensation.noise
    assert (n2.x_px, n2.vy_px_s, n2.ax_px_s2) == (2 * n.x_px, 2 * n.vy_px_s, 2 * n.ax_px_s2)
    assert (n2.lx_m, n2.ly_m) == (n.lx_m, n.ly_m)  # metres
    assert two.condensation.init_margin_px == 2 * p.condensation.init_margin_px
    # per-pixel noise: its specks are as large in pixels on any camera
    assert (two.median_px, two.clusters.opening_iterations, two.clusters.min_part_pixels) == (
        p.median_px, p.clusters.opening_iterations, p.clusters.min_part_pixels)
    assert (two.clusters.min_height_m, two.gate_m, two.person_depth_m) == (
        p.clusters.min_height_m, p.gate_m, p.person_depth_m)
    assert scaled_to_camera(two, 400.0) == two  # scaled once
    # coarser than the reference (or the reference itself): as given
    assert scaled_to_camera(p, 100.0) == p and scaled_to_camera(p, 201.4) == p
    assert pixel_scale(p, 290.0) == 1.5 and pixel_scale(p, 640.0) == 3.25
    assert scaled_to_camera(dataclasses.replace(p, reference_fx_px=None), 400.0).clusters.min_pixels == 40
    with pytest.raises(ValueError, match="positive"):
        pixel_scale(p, 0.0)


@pytest.fixture(scope="module")
def stick_recording(tmp_path_factory):
    """A camera of twice the SR-3000's resolution: a person walking, and a stick carried across at 6 m.

    The stick (5 cm by 46 cm) covers some 105 px here (3-4 px wide, 31 px tall) and 26 px on the
    reference camera, which keeps no such cluster (below its smallest cluster of 40 px, and
    thinner than its opening keeps).
    """
    room = SyntheticRoom(width=352, height=288, intrinsics=Intrinsics(400.0, 400.0, 175.5, 143.5))
    n = 12
    person = SyntheticPerson(1, straight_walk((-1.2, 4.0), (0.0, 3.6), n))
    stick = SyntheticPerson(2, straight_walk((0.8, 6.0), (1.6, 6.0), n, z_m=1.2), (0.025, 0.025, 0.23))
    path = tmp_path_factory.mktemp("scale") / "stick.h5"
    write_recording(path, room, [person, stick], 5.0, np.random.default_rng(3))
    return path


def _track_ids_near(rows, u_lo: float) -> set[int]:
    return {r.id for r in rows if 0.5 * (r.box_px[0] + r.box_px[2]) > u_lo}


@pytest.mark.parametrize("method", ["threshold", "condensation"])
def test_what_the_reference_camera_drops_a_finer_camera_drops_too(stick_recording, method):
    from rimproc import TrackParams, track_recording
    from rimproc.io import open_recording

    with open_recording(stick_recording) as rec:
        stick_u = np.asarray(rec.read("truth/people/box_px"), float)[:, 1, 0]
    u_lo = float(np.nanmin(stick_u)) - 5.0  # the stick is right of the person throughout
    scaled = track_recording(stick_recording, None, TrackParams(method=method, tracker=TrackerParams(method=method)))
    assert len({r.id for r in scaled.rows}) == 1 and not _track_ids_near(scaled.rows, u_lo)
    as_given = track_recording(stick_recording, None, TrackParams(
        method=method, tracker=TrackerParams(method=method, reference_fx_px=None)))
    assert _track_ids_near(as_given.rows, u_lo)  # the reference's pixel counts keep the stick
