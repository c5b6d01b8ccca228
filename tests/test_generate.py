"""simbench generate: seeds, manifest, resuming after SIGKILL, checksum verification, Dask parity."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from rimproc.errors import InputError
from rimproc.io import open_recording
from simbench import generate as gen
from rimproc.executor import Executor
from simbench.bench import sha256_file
from simbench.cli import main as simbench_main
from simbench.renderers import register_renderer
from tests.support import wall_renderer as synth

register_renderer("wall", synth.render)  # the analytic wall, registered in this process
SERIAL = Executor("serial")
#: ``simbench generate`` in another process, with the analytic wall renderer registered there first
GENERATE_WITH_WALL = ("import sys; from simbench.renderers import register_renderer; "
                      "from tests.support.wall_renderer import render; register_renderer('wall', render); "
                      "from simbench.cli import main; sys.exit(main(['generate', *sys.argv[1:]]))")

REPO = Path(__file__).resolve().parents[1]


def _suite(tmp_path: Path, delay_s: float = 0.0) -> Path:
    synth.write_scene(tmp_path / "wall.yaml", distance_m=2.0, width=12, height=8, frames=4, delay_s=delay_s)
    synth.write_scene(tmp_path / "far.yaml", distance_m=4.0, width=12, height=8, frames=4, delay_s=delay_s)
    doc = {"name": "ds", "renderer": "wall",
           "scenes": [{"name": "wall", "scene": "wall.yaml"}, {"name": "far", "scene": "far.yaml", "frames": 3}]}
    (tmp_path / "suite.yaml").write_text(yaml.safe_dump(doc))
    return tmp_path / "suite.yaml"


@pytest.mark.parametrize("text, seeds", [("0-3", [0, 1, 2, 3]), ("7", [7]), ("0-1, 5,4-5", [0, 1, 4, 5])])
def test_parse_seeds(text, seeds):
    assert gen.parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["3-1", "a-b", "", "1-2-3", "-4"])
def test_bad_seeds(text):
    with pytest.raises(InputError, match="--seeds"):
        gen.parse_seeds(text)


def test_manifest_lists_every_item_with_verifying_checksums(tmp_path):
    res = gen.generate_dataset(_suite(tmp_path), [0, 1, 2], tmp_path / "ds", executor=SERIAL)
    assert (res.done, res.skipped, res.failed) == (6, 0, [])
    man = json.loads(res.manifest_path.read_text())
    assert man["suite"] == "ds" and man["seeds"] == [0, 2] and man["software_version"]
    assert [(e["scene"], e["seed"]) for e in man["items"]] == [("far", s) for s in range(3)] + \
        [("wall", s) for s in range(3)]
    for e in man["items"]:
        f = tmp_path / "ds" / e["path"]
        assert sha256_file(f) == e["sha256"] and f.stat().st_size == e["bytes"]
        assert e["scene_sha256"] == sha256_file(tmp_path / e["scene_file"])
        with open_recording(f) as rec:  # the seed and frames asked for, with truth
            assert rec.attrs["seed"] == e["seed"] and rec.num_frames == (3 if e["scene"] == "far" else 4)
            assert rec.has_truth
    assert gen.verify_dataset(tmp_path / "ds") == []


def test_rerun_redoes_only_what_does_not_verify(tmp_path):
    suite = _suite(tmp_path)
    gen.generate_dataset(suite, [0, 1], tmp_path / "ds", executor=SERIAL)
    victim = tmp_path / "ds" / "wall" / "wall_seed00001.h5"
    data = bytearray(victim.read_bytes())
    data[-10] ^= 0xFF
    victim.write_bytes(bytes(data))
    assert gen.verify_dataset(tmp_path / "ds") == [f"{victim}: checksum does not match the manifest"]
    (tmp_path / "ds" / ".manifest" / "far" / "00000.json").unlink()  # entry lost: the item is not done
    res = gen.generate_dataset(suite, [0, 1], tmp_path / "ds", executor=SERIAL)
    assert (res.done, res.skipped) == (2, 2)
    assert gen.verify_dataset(tmp_path / "ds") == []
    synth.write_scene(tmp_path / "far.yaml", distance_m=4.5, width=12, height=8, frames=4)  # scene changed
    res = gen.generate_dataset(suite, [0, 1], tmp_path / "ds", executor=SERIAL)
    assert (res.done, res.skipped) == (2, 2)


def test_killed_half_way_then_rerun_completes_without_redoing(tmp_path):
    suite = _suite(tmp_path, delay_s=0.06)  # ~0.25 s an item
    out = tmp_path / "ds"
    env = {**os.environ, "PYTHONPATH": f"{REPO}:{os.environ.get('PYTHONPATH', '')}"}
    proc = subprocess.Popen([sys.executable, "-c", GENERATE_WITH_WALL, str(suite), "--seeds", "0-5",
                             "-o", str(out), "--jobs", "0", "--quiet"], env=env, cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    entries = out / ".manifest"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(entries.rglob("*.json"))) < 4 and proc.poll() is None:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    done_before = {p: p.stat().st_mtime_ns for p in entries.rglob("*.json")}
    recs_before = {p: p.stat().st_mtime_ns for p in out.glob("*/*.h5")}
    assert 4 <= len(done_before) < 12 and not (out / "manifest.json").exists()
    assert len(recs_before) >= len(done_before)  # an item's file lands before its entry

    res = gen.generate_dataset(suite, list(range(6)), out, executor=SERIAL)
    assert res.skipped == len(done_before) and res.done == 12 - len(done_before) and not res.failed
    for p, t in done_before.items():  # finished items untouched
        assert p.stat().st_mtime_ns == t
        rec = out / json.loads(p.read_text())["path"]
        assert rec.stat().st_mtime_ns == recs_before[rec]
    assert gen.verify_dataset(out) == []
    assert len(json.loads((out / "manifest.json").read_text())["items"]) == 12
    assert not list(out.glob("*/.*.tmp"))


def test_cli_generate_and_dask_give_the_same_recordings(tmp_path, capsys, monkeypatch):
    suite = _suite(tmp_path)
    assert simbench_main(["generate", str(suite), "--seeds", "0-1", "-o", str(tmp_path / "a"), "--jobs", "0",
                          "--quiet"]) == 0
    assert "4 rendered, 0 already done" in capsys.readouterr().out
    monkeypatch.setenv("PYTHONPATH", f"{REPO}:{os.environ.get('PYTHONPATH', '')}")
    assert simbench_main(["generate", str(suite), "--seeds", "0-1", "-o", str(tmp_path / "b"), "--workers", "2",
                          "--quiet"]) == 0
    a = json.loads((tmp_path / "a" / "manifest.json").read_text())["items"]
    b = json.loads((tmp_path / "b" / "manifest.json").read_text())["items"]
    assert [(e["scene"], e["seed"], e["scene_sha256"]) for e in a] == [(e["scene"], e["seed"], e["scene_sha256"])
                                                                        for e in b]
    for ea, eb in zip(a, b):
        with open_recording(tmp_path / "a" / ea["path"]) as ra, open_recording(tmp_path / "b" / eb["path"]) as rb:
            assert (ra.raw[:] == rb.raw[:]).all()


def test_generate_bad_input_exit_2(tmp_path, capsys):
    suite = _suite(tmp_path)
    assert simbench_main(["generate", str(suite), "--seeds", "9-2", "-o", str(tmp_path / "x")]) == 2
    assert simbench_main(["generate", str(tmp_path / "none.yaml"), "--seeds", "1", "-o", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "descending" in err[0] and "no such suite file" in err[1]
