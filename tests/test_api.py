"""The public API: every stage importable from ``rimproc``, and the README's example runs as written."""

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

import rimproc
from tests.support.distance_synth import SynthSensor, write_trackline, write_wall
from tests.support.synthetic import SyntheticPerson, SyntheticRoom, straight_walk, write_recording

README = Path(__file__).resolve().parents[1] / "README.md"
STAGES = ("decode_recording", "calibrate_distance", "calibrate_warmup", "calibrate_geometry", "correct_recording",
          "track_recording", "write_tracks", "score_distance", "score_warmup", "score_geometry", "score_tracking",
          "score_calibration", "import_rosbag", "import_k4a", "import_images", "import_npz", "Calibration")


def test_every_stage_is_exported_and_documented():
    missing = [n for n in STAGES if n not in rimproc.__all__]
    assert not missing
    for name in STAGES:
        obj = getattr(rimproc, name)
        assert obj.__doc__ and len(obj.__doc__.strip()) > 20, name
    with pytest.raises(AttributeError):
        rimproc.no_such_stage  # noqa: B018


@dataclasses.dataclass(frozen=True)
class _RoomSensor(SynthSensor):
    """The distance-test sensor at the synthetic room's size and name (one camera for the whole example)."""

    def info(self):
        return dataclasses.replace(super().info(), sensor="synthetic")


def _readme_example() -> str:
    text = README.read_text()
    section = text[text.index("## Python API"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_example_runs(tmp_path, monkeypatch, capsys):
    room = SyntheticRoom(width=88, height=72, intrinsics=rimproc.Intrinsics(100.0, 100.0, 43.5, 35.5))
    s = _RoomSensor(width=room.width, height=room.height)
    steps = np.round(np.arange(0.6, 7.2, 0.9), 3)
    write_trackline(tmp_path / "tl.h5", s, steps, 3, seed=1)
    write_trackline(tmp_path / "tl_holdout.h5", s, steps, 3, seed=2)
    write_wall(tmp_path / "wall.h5", s, 2.463, 8, seed=3)
    write_wall(tmp_path / "warmup.h5", s, 2.463, 40, seed=4, time0_s=0.0, dt_s=30.0, kind="warmup")
    people = [SyntheticPerson(1, straight_walk((-1.9, 4.2), (1.9, 4.8), 12))]
    write_recording(tmp_path / "walk.h5", room, people, 5.0, np.random.default_rng(7))
    monkeypatch.chdir(tmp_path)
    exec(compile(_readme_example(), "README.md", "exec"), {})
    printed = capsys.readouterr().out.split()
    rms_corrected_m, mota = float(printed[0]), float(printed[1])
    assert rms_corrected_m < 0.005               # the held-out track line, corrected
    assert mota >= 0.8
    assert (tmp_path / "cal.yaml").is_file() and (tmp_path / "cal.npz").is_file()
    assert (tmp_path / "tracks" / "tracks.csv").stat().st_size > 0
    assert (tmp_path / "walk_corrected.h5").is_file()
