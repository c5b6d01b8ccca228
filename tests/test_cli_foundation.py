"""The rimproc command line: help, info, decode, exit codes, cheap imports."""

import json
import subprocess
import sys

import numpy as np

from rimproc.cli import main
from rimproc.decode import DecodeParams, decode
from rimproc.io import RecordingWriter, open_recording
from tests.support.helpers import small_sensor


def _rec(path):
    rng = np.random.default_rng(5)
    taps = rng.integers(20000, 40000, size=(7, 4, 6, 8), dtype=np.uint16)
    taps[0, 1, 0, 0] = 65535
    with RecordingWriter(path, small_sensor()) as w:
        w.append(np.arange(7) * 0.2, {"raw": taps, "truth/range_m": np.ones((7, 6, 8), np.float32)})
    return taps


def test_help_does_not_import_heavy_libraries():
    code = ("import sys; from rimproc.cli import build_parser; from simbench.cli import COMMANDS, main;"
            "from rimproc.cli import build_parser as b; b(); b(COMMANDS, prog='simbench');"
            "heavy = [m for m in ('open3d', 'pybullet', 'gtsam', 'dask', 'distributed', 'cv2', 'matplotlib',"
            " 'trimesh', 'numba', 'h5py', 'scipy') if m in sys.modules]; print(heavy)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]", r.stdout


def test_decode_command_writes_distance_amplitude_intensity(tmp_path, capsys):
    src, out = tmp_path / "in.h5", tmp_path / "out.h5"
    taps = _rec(src)
    assert main(["decode", str(src), "-o", str(out), "--quiet"]) == 0
    ref = decode(taps, DecodeParams(modulation_hz=20e6))
    with open_recording(out) as rec:
        np.testing.assert_array_equal(rec.distance[:], ref.distance_m)
        np.testing.assert_array_equal(rec.amplitude[:], ref.amplitude)
        np.testing.assert_array_equal(rec.intensity[:], ref.offset)
        np.testing.assert_array_equal(rec.raw[:], taps)
        assert np.isnan(rec.distance[0, 0, 0])
        np.testing.assert_array_equal(rec.read("truth/range_m"), 1.0)


def test_info_json_and_text(tmp_path, capsys):
    src = tmp_path / "in.h5"
    _rec(src)
    assert main(["info", str(src), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["frames"] == 7 and info["width"] == 8 and info["ground_truth"] is True
    assert info["datasets"]["raw"] == [7, 4, 6, 8]
    assert main(["info", str(src)]) == 0
    assert "frames     7" in capsys.readouterr().out


def test_decode_of_depth_only_recording_is_exit_2(tmp_path, capsys):
    p = tmp_path / "d.h5"
    with RecordingWriter(p, small_sensor()) as w:
        w.append([0.0], {"distance": np.ones((1, 6, 8), np.float32)})
    assert main(["decode", str(p), "-o", str(tmp_path / "o.h5")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no /raw" in err[0] and str(p) in err[0]
    assert not (tmp_path / "o.h5").exists()


def test_usage_error_is_exit_2():
    r = subprocess.run([sys.executable, "-m", "rimproc.cli", "decode"], capture_output=True, text=True)
    assert r.returncode == 2 and "required" in r.stderr


def test_zero_batch_is_exit_2_not_an_internal_error(tmp_path, capsys):
    src = tmp_path / "in.h5"
    _rec(src)
    assert main(["decode", str(src), "-o", str(tmp_path / "o.h5"), "--batch", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "batch must be at least 1" in err[0]
    assert main(["correct", str(src), "--calibration", str(tmp_path / "c.yaml"), "-o", str(tmp_path / "o.h5"),
                 "--batch", "0"]) == 2
    assert "batch must be at least 1" in capsys.readouterr().err
    assert not (tmp_path / "o.h5").exists()
