"""correct, track and calibrate leave flagged pixels out by default and keep them with --keep-flags."""

import argparse

import numpy as np
import pytest

from rimproc.errors import InputError
from rimproc.flags import DEFAULT_SKIP, FLAG_BITS, INVALID, NEAR_WRAP, SATURATED, TAP_INCONSISTENT, TRACK_DEFAULT_SKIP
from rimproc.io import RecordingWriter, open_recording
from tests.support.helpers import small_sensor


def _flagged_recording(path, frames=4):
    rng = np.random.default_rng(4)
    dist = rng.uniform(1.0, 3.0, (frames, 6, 8)).astype(np.float32)
    flags = np.zeros((frames, 6, 8), np.uint8)
    flags[:, 1, 2] = TAP_INCONSISTENT
    flags[:, 3, 4] = SATURATED | INVALID
    flags[:, 5, 7] = NEAR_WRAP
    with RecordingWriter(path, small_sensor()) as w:
        w.append(np.arange(frames) * 0.1, {"distance": dist, "amplitude": np.full_like(dist, 500.0),
                                            "flags": flags})
        w.set_dataset_attrs("flags", FLAG_BITS)
    return dist, flags


def test_read_frames_and_read_distance_skip_the_default_bits_and_keep_on_request(tmp_path):
    from rimproc.calib.trackline import read_frames
    from rimproc.track.runner import read_distance

    dist, flags = _flagged_recording(tmp_path / "f.h5")
    skipped = (flags & DEFAULT_SKIP) != 0
    with open_recording(tmp_path / "f.h5") as rec:
        d, _, _ = read_frames(rec, 0, rec.num_frames)
        assert np.all(np.isnan(d[skipped])) and np.array_equal(d[~skipped], dist[~skipped])
        assert not np.isnan(d[:, 5, 7]).any()                       # near_wrap is kept by default
        np.testing.assert_array_equal(read_frames(rec, 0, rec.num_frames, skip_flags=0)[0], dist)
        tracked = np.stack([f for _, f in read_distance(rec)])        # the tracker keeps the moving edges
        track_skipped = (flags & TRACK_DEFAULT_SKIP) != 0
        assert not np.isnan(tracked[:, 1, 2]).any() and np.isnan(tracked[:, 3, 4]).all()
        assert np.all(np.isnan(tracked[track_skipped])) and np.array_equal(tracked[~track_skipped],
                                                                            dist[~track_skipped])
        np.testing.assert_array_equal(np.isnan(np.stack([f for _, f in read_distance(rec, skip_flags=DEFAULT_SKIP)])),
                                      skipped)
        np.testing.assert_array_equal(np.stack([f for _, f in read_distance(rec, skip_flags=0)]), dist)


def test_correct_carries_flags_and_nans_the_skipped_pixels(tmp_path):
    from rimproc.calib.distance import DistanceCalibration, ReflectivityModel, fit_cyclic
    from rimproc.calibration import write_calibration_sections
    from rimproc.cli import main

    src = tmp_path / "f.h5"
    dist, flags = _flagged_recording(src)
    x = np.linspace(0.4, 7.4, 400)
    g = fit_cyclic("bspline", x, np.zeros_like(x), np.ones_like(x), 20e6)
    cal = DistanceCalibration(g, np.zeros((6, 8)), ReflectivityModel(500.0, (0.0, 0.0)), 20e6, {})
    sec, arrays = cal.to_section()
    calf = tmp_path / "c.yaml"
    write_calibration_sections(calf, {"sensor": "TEST", "image_size": [8, 6], "distance": sec}, arrays)
    out, kept = tmp_path / "out.h5", tmp_path / "kept.h5"
    assert main(["correct", str(src), "--calibration", str(calf), "-o", str(out), "--quiet"]) == 0
    assert main(["correct", str(src), "--calibration", str(calf), "-o", str(kept), "--quiet", "--keep-flags"]) == 0
    skipped = (flags & DEFAULT_SKIP) != 0
    with open_recording(out) as a, open_recording(kept) as b:
        np.testing.assert_array_equal(a.flags[:], flags)
        assert a.flag_bits() == FLAG_BITS
        assert np.all(np.isnan(a.distance[:][skipped])) and not np.isnan(a.distance[:][~skipped]).any()
        assert not np.isnan(b.distance[:]).any()


def test_keep_flags_option_names_flags():
    from rimproc.commands._flags import add_keep_flags, skip_flags

    p = argparse.ArgumentParser()
    add_keep_flags(p)
    assert skip_flags(p.parse_args([])) == DEFAULT_SKIP
    assert skip_flags(p.parse_args(["--keep-flags"])) == 0
    assert skip_flags(p.parse_args(["--keep-flags", "tap_inconsistent"])) == DEFAULT_SKIP & ~TAP_INCONSISTENT
    with pytest.raises(InputError, match="unknown flag 'motion'"):
        skip_flags(p.parse_args(["--keep-flags", "motion"]))
    assert skip_flags(p.parse_args([]), track=True) == TRACK_DEFAULT_SKIP
    assert skip_flags(p.parse_args(["--keep-flags", "low_amplitude"]), track=True) == SATURATED | INVALID
