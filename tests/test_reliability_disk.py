"""A full disk is bad circumstance, not a crash: exit 2, one line, no temporary file left, inputs untouched.

Runs on a 400 KiB tmpfs, which needs root to mount (CI runs as root); skipped
with the reason otherwise.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rimproc.atomic import remove_stale_temps
from rimproc.cli import main
from simbench.cli import main as simbench_main
from tests.support.refusal import assert_refused, listing
from tests.support.sample_files import write_valid_recording

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def small_disk(tmp_path):
    """A folder on a 400 KiB tmpfs."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a 400 KiB tmpfs needs root")
    p = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=400k", "tmpfs", str(disk)], capture_output=True, text=True)
    if p.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {p.stderr.strip() or p.returncode}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def _fill(disk: Path, leave_bytes: int) -> None:
    """Fill the disk with one file so that about ``leave_bytes`` stay free."""
    st = os.statvfs(disk)
    free = st.f_bavail * st.f_frsize
    (disk / "filler").write_bytes(b"\0" * max(0, free - leave_bytes))


def test_decode_onto_a_full_disk(small_disk, tmp_path, capsys):
    rec = write_valid_recording(tmp_path / "big.h5", frames=1000)
    out = small_disk / "out.h5"
    assert_refused(main, ["decode", rec, "-o", out, "--quiet"], capsys, names=out, problem="free space",
                   inputs=[rec], output=out, folder=small_disk)


def test_a_small_output_still_fits(small_disk, tmp_path):
    rec = write_valid_recording(tmp_path / "small.h5", frames=20)
    assert main(["decode", str(rec), "-o", str(small_disk / "out.h5"), "--quiet"]) == 0
    assert listing(small_disk) == ["out.h5"]


def test_render_onto_a_full_disk(small_disk, capsys):
    out = small_disk / "wall.h5"
    assert_refused(simbench_main, ["render", ROOT / "scenes" / "wall_sr3000.yaml", "-o", out, "--frames", "5",
                                   "--quiet"], capsys, names=out, problem="free space", output=out, folder=small_disk)


def test_decode_in_a_subprocess_never_crashes(small_disk, tmp_path):
    """The real process: exit 2 and one line, not a segfault with HDF5's error stack."""
    rec = write_valid_recording(tmp_path / "big.h5", frames=1000)
    _fill(small_disk, 150_000)
    p = subprocess.run([sys.executable, "-m", "rimproc.cli", "decode", str(rec), "-o", str(small_disk / "o.h5"),
                        "--quiet"], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert p.returncode == 2, p.stderr[-2000:]
    assert len(p.stderr.strip().splitlines()) == 1 and "o.h5" in p.stderr
    assert listing(small_disk) == ["filler"]


def test_track_onto_a_full_disk_leaves_no_folder(small_disk, tmp_path, capsys):
    import numpy as np

    from tests.support.synthetic import SyntheticPerson, SyntheticRoom, straight_walk, write_recording

    rec = tmp_path / "walk.h5"
    room = SyntheticRoom()
    write_recording(rec, room, [SyntheticPerson(1, straight_walk((-1.0, 3.0), (1.0, 3.0), 12))], 10.0,
                    np.random.default_rng(0))
    _fill(small_disk, 30_000)
    out = small_disk / "tracks"
    assert_refused(main, ["track", rec, "-o", out, "--method", "threshold", "--quiet"], capsys, names=out,
                   problem="no space left on device", inputs=[rec], output=out, folder=small_disk)


def test_stale_temps_of_killed_runs_are_removed_by_the_next_run(tmp_path):
    rec = write_valid_recording(tmp_path / "in.h5")
    out = tmp_path / "out.h5"
    stale = tmp_path / ".out.h5.k1ll3d.h5.tmp"
    live = tmp_path / ".out.h5.w0rk1n.h5.tmp"     # another writer that is still at work
    other = tmp_path / ".other.h5.k1ll3d.h5.tmp"  # another output's
    for p in (stale, live, other):
        p.write_bytes(b"partial")
    old = time.time() - 3600
    os.utime(stale, (old, old))
    os.utime(other, (old, old))
    assert main(["decode", str(rec), "-o", str(out), "--quiet"]) == 0
    assert not stale.exists() and live.exists() and other.exists()
    assert remove_stale_temps(tmp_path / "other.h5") == 1 and not other.exists()
