"""Nothing but our one line: no OpenCV log line before it on a corrupt image, no numpy warnings from track."""

import subprocess
import sys
from pathlib import Path

import numpy as np

REAL = Path(__file__).resolve().parent / "data" / "real" / "tum_fr2_desk_slambook"


def test_a_truncated_png_gives_one_line_and_nothing_from_opencv(tmp_path):
    good = sorted(REAL.glob("*.png"))
    (tmp_path / "a.png").write_bytes(good[0].read_bytes())
    (tmp_path / "b.png").write_bytes(good[1].read_bytes()[:3000])           # a valid header, cut data
    r = subprocess.run([sys.executable, "-m", "rimproc.cli", "import", "images", str(tmp_path), "--scale", "tum",
                        "-o", str(tmp_path / "r.h5")], capture_output=True, text=True)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "b.png" in lines[0], r.stderr
    assert not (tmp_path / "r.h5").exists()


def test_track_on_a_recording_without_valid_pixels_warns_nothing(tmp_path):
    from rimproc.io import RecordingWriter
    from rimproc.model import Intrinsics, SensorInfo

    info = SensorInfo("synthetic", 16, 12, 20e6, 1e-3, 5.0, Intrinsics(20.0, 20.0, 7.5, 5.5))
    with RecordingWriter(tmp_path / "nan.h5", info) as w:
        w.append(np.arange(6) / 5.0, {"distance": np.full((6, 12, 16), np.nan, np.float32)})
    r = subprocess.run([sys.executable, "-W", "always", "-m", "rimproc.cli", "track", str(tmp_path / "nan.h5"),
                        "-o", str(tmp_path / "t"), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stderr.strip() == "", r.stderr
    assert (tmp_path / "t" / "tracks.csv").read_text() == ""
