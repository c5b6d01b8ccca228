"""TRACKS_DIR is one unit: a failure or a kill inside ``rimproc track`` leaves nothing under the output name."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from rimproc.cli import main
from tests.support.synthetic import SyntheticPerson, SyntheticRoom, straight_walk, write_recording


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    d = tmp_path_factory.mktemp("atomic")
    people = [SyntheticPerson(1, straight_walk((-1.9, 4.2), (1.9, 4.8), 60))]
    write_recording(d / "walk.h5", SyntheticRoom(), people, 5.0, np.random.default_rng(1))
    return d / "walk.h5"


def test_a_failure_while_writing_leaves_no_folder_and_keeps_an_old_one(walk, tmp_path, monkeypatch, capsys):
    import rimproc.plots_tracking as plots

    def broken(*args, **kwargs):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(plots, "overlay_gif", broken)
    out = tmp_path / "tracks"
    assert main(["track", str(walk), "-o", str(out), "--method", "threshold", "--quiet"]) == 1
    assert not out.exists() and not list(tmp_path.iterdir())          # no folder, no temporary sibling
    assert main(["track", str(walk), "-o", str(out), "--method", "threshold", "--no-plots", "--quiet"]) == 0
    before = sorted(p.name for p in out.iterdir())
    assert main(["track", str(walk), "-o", str(out), "--method", "threshold", "--quiet"]) == 1
    assert sorted(p.name for p in out.iterdir()) == before             # the old result, whole
    assert [p.name for p in tmp_path.iterdir()] == ["tracks"]
    monkeypatch.undo()
    # a later successful run replaces the folder whole: no file of the --no-plots run is left
    assert main(["track", str(walk), "-o", str(out), "--method", "threshold", "--quiet"]) == 0
    assert {"overlay.gif", "trajectories.png", "tracks.csv"} <= {p.name for p in out.iterdir()}


def test_a_kill_while_writing_leaves_no_folder(walk, tmp_path):
    out = tmp_path / "tracks"
    proc = subprocess.Popen([sys.executable, "-m", "rimproc.cli", "track", str(walk), "-o", str(out),
                             "--method", "threshold", "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if any(p.name.startswith(".tracks.") for p in tmp_path.iterdir()):   # writing has begun
            break
        time.sleep(0.01)
    if proc.poll() is not None:
        pytest.fail(f"track finished before its output folder was being written: {proc.stderr.read()!r}")
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not out.exists()
