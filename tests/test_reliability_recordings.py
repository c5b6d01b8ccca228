"""Recordings with wrong types and values are refused by the reader, in one line, whatever the command."""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from rimproc.cli import main
from rimproc.errors import InputError
from rimproc.io import RecordingWriter, open_recording
from tests.support.helpers import small_sensor
from tests.support.refusal import assert_refused
from tests.support.sample_files import valid_calibration, write_valid_recording as write_valid


def _replace(h5, name, data):
    if name in h5:
        del h5[name]
    h5.create_dataset(name, data=data)


def _mutate(name: str, h5: h5py.File) -> None:
    raw = h5["raw"][:]
    if name == "width_text":
        h5.attrs["width"] = "wide"
    elif name == "time_text":
        _replace(h5, "time_s", np.array([b"a", b"b", b"c"]))
    elif name == "raw_group":
        del h5["raw"]
        h5.create_group("raw")
    elif name == "raw_float32":
        _replace(h5, "raw", raw.astype(np.float32))
    elif name == "raw_float64_nan":
        bad = raw.astype(np.float64)
        bad[0, 0, 0, 0] = np.nan
        _replace(h5, "raw", bad)
    elif name == "raw_int64_negative":
        bad = raw.astype(np.int64)
        bad[0, 0, 0, 0] = -5
        _replace(h5, "raw", bad)
    elif name == "modulation_zero":
        h5.attrs["modulation_hz"] = 0.0
    elif name == "modulation_negative":
        h5.attrs["modulation_hz"] = -20e6
    elif name == "modulation_inf":
        h5.attrs["modulation_hz"] = np.inf
    elif name == "frame_rate_negative":
        h5.attrs["frame_rate_hz"] = -10.0
    elif name == "zero_frames":
        _replace(h5, "raw", raw[:0])
        _replace(h5, "time_s", np.zeros(0))
    elif name == "height_array":
        h5.attrs["height"] = np.array([6, 6])
    elif name == "camera_nan":
        h5["camera"].attrs["fx"] = np.nan
    elif name == "meta_pose_shape":
        h5.create_dataset("meta/camera_pose", data=np.zeros((2, 4, 4)))
    elif name == "external_link":
        h5["distance"] = h5py.ExternalLink("/elsewhere.h5", "/distance")
    else:
        raise AssertionError(name)


CASES = {  # mutation -> what the one line says
    "width_text": "'width' must be a whole number",
    "time_text": "/time_s must hold numbers",
    "raw_group": "/raw must be a dataset",
    "raw_float32": "/raw must hold unsigned integers",
    "raw_float64_nan": "/raw must hold unsigned integers",
    "raw_int64_negative": "/raw must hold unsigned integers",
    "modulation_zero": "'modulation_hz' must be a positive finite number",
    "modulation_negative": "'modulation_hz' must be a positive finite number",
    "modulation_inf": "'modulation_hz' must be a positive finite number",
    "frame_rate_negative": "'frame_rate_hz' must be a positive finite number",
    "zero_frames": "has no frames",
    "height_array": "'height' must be a single value",
    "camera_nan": "/camera attribute 'fx' must be a finite number",
    "meta_pose_shape": "/meta/camera_pose has shape",
    "external_link": "link to another file",
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("command", ["info", "decode", "correct"])
def test_bad_recording_is_refused_in_one_line(tmp_path, capsys, case, command):
    rec = write_valid(tmp_path / "rec.h5")
    with h5py.File(rec, "a") as h5:
        _mutate(case, h5)
    out = tmp_path / "out" / "o.h5"
    (tmp_path / "out").mkdir()
    argv = {"info": ["info", rec],
            "decode": ["decode", rec, "-o", out, "--quiet"],
            "correct": ["correct", rec, "--calibration", valid_calibration(tmp_path / "cal.yaml"), "-o", out,
                        "--quiet"]}[command]
    assert_refused(main, argv, capsys, names=rec, problem=CASES[case], inputs=[rec], output=out,
                   folder=tmp_path / "out")


def test_nan_modulation_is_unknown_for_depth_only_recordings(tmp_path):
    """NaN says "not known" (importers write it); a depth-only recording may have it, taps may not."""
    rec = write_valid(tmp_path / "rec.h5")
    with h5py.File(rec, "a") as h5:
        h5.attrs["modulation_hz"] = np.nan
    with pytest.raises(InputError, match="cannot be decoded without it"):
        open_recording(rec)
    with h5py.File(rec, "a") as h5:
        _replace(h5, "distance", np.ones((3, 6, 8), np.float32))
        del h5["raw"]
    with open_recording(rec) as r:
        assert r.num_frames == 3


def test_writer_refuses_a_recording_without_frames(tmp_path):
    out = tmp_path / "empty.h5"
    with pytest.raises(InputError, match="no frames to write"):
        with RecordingWriter(out, small_sensor()):
            pass
    assert list(tmp_path.iterdir()) == []


def test_uint8_taps_are_within_the_adc_range(tmp_path):
    rec = write_valid(tmp_path / "rec.h5")
    with h5py.File(rec, "a") as h5:
        _replace(h5, "raw", (h5["raw"][:] // 256).astype(np.uint8))
    with open_recording(rec) as r:
        assert r.raw.dtype == np.uint8
    shutil.rmtree(tmp_path)
