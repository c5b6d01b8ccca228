"""Workers die with their parent: after ``kill -9`` of the command no process of its tree remains and nothing
more is written; SIGTERM stops the tree too; a Dask cluster started as a user would survives a worker's death."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
import yaml

from tests.support import wall_renderer as synth

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
#: simbench with the analytic wall renderer registered first (in this process; workers get the function)
SIMBENCH_WITH_WALL = ("import sys; from simbench.renderers import register_renderer; "
                      "from tests.support.wall_renderer import render; register_renderer('wall', render); "
                      "from simbench.cli import main; sys.exit(main(sys.argv[1:]))")


def _slow_suite(tmp_path: Path, items: int = 2, delay_s: float = 0.4, frames: int = 30, stages=None) -> Path:
    scenes = []
    for k in range(items):
        synth.write_scene(tmp_path / f"wall{k}.yaml", distance_m=2.0 + k, width=12, height=8, frames=frames,
                          delay_s=delay_s)
        entry = {"name": f"wall{k}", "scene": f"wall{k}.yaml"}
        if stages is not None:
            entry["stages"] = stages
        scenes.append(entry)
    (tmp_path / "suite.yaml").write_text(yaml.safe_dump({"name": "slow", "renderer": "wall", "scenes": scenes}))
    return tmp_path / "suite.yaml"


def _tree(pid: int) -> list[psutil.Process]:
    try:
        root = psutil.Process(pid)
        return [root, *root.children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def _alive(procs: list[psutil.Process]) -> list[psutil.Process]:
    out = []
    for p in procs:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


def _snapshot(folder: Path) -> dict:
    snap = {}
    for p in folder.rglob("*"):
        try:
            st = p.stat()
        except FileNotFoundError:
            continue
        snap[str(p.relative_to(folder))] = (st.st_size, st.st_mtime_ns)
    return snap


def _kill_when_busy(cmd: list[str], out: Path, busy, min_children: int = 2, timeout_s: float = 120) -> None:
    """Start ``cmd``, SIGKILL its first process once ``busy(out)`` and its workers run; check the tree goes."""
    proc = subprocess.Popen(cmd, env=ENV, cwd=str(out.parent), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + timeout_s
        tree: list[psutil.Process] = []
        while time.monotonic() < deadline and proc.poll() is None:
            tree = _tree(proc.pid)
            if len(tree) - 1 >= min_children and out.exists() and busy(out):
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the command finished before it could be killed"
        tree = _tree(proc.pid)
        assert len(tree) - 1 >= min_children, [p.cmdline()[:3] for p in tree]
        proc.kill()                     # kill -9 of the command only, not of its process group
        proc.wait()
        t0 = time.monotonic()
        while _alive(tree) and time.monotonic() - t0 < 10:
            time.sleep(0.1)
        left = _alive(tree)
        assert not left, f"still running 10 s after kill -9: {[(p.pid, p.cmdline()[:4]) for p in left]}"
        before = _snapshot(out)
        time.sleep(2.0)
        assert _snapshot(out) == before, "something was written after the workers should have stopped"
    finally:
        with pytest.raises(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)   # nothing of the session is left to kill


def _has_temp(out: Path) -> bool:
    return any(p.name.endswith(".tmp") or ".partial-" in p.name for p in out.rglob(".*"))


def _bag_inputs(folder: Path, n: int, frames: int) -> list[Path]:
    from dataclasses import replace

    from tests.support.bags import write_bag
    from tests.support.import_scene import make_scene

    folder.mkdir(exist_ok=True)
    base = make_scene(frames=frames)
    return [write_bag(folder / f"rec{k}.bag", replace(base, time_s=base.time_s + 10.0 * k)) for k in range(n)]


def test_kill9_of_batch_with_two_workers_stops_the_tree(tmp_path):
    from tests.support.bags import TOPIC_D

    bags = _bag_inputs(tmp_path / "in", 6, frames=150)
    pipe = tmp_path / "pipe.yaml"
    pipe.write_text(f"stages:\n  - import: {{kind: rosbag, distance_topic: {TOPIC_D}}}\n")
    out = tmp_path / "out"
    _kill_when_busy([sys.executable, "-m", "rimproc.cli", "batch", *map(str, bags), "--pipeline", str(pipe), "-o",
                     str(out), "--workers", "2", "--quiet"], out, _has_temp)


def test_kill9_of_generate_local_processes(tmp_path):
    suite = _slow_suite(tmp_path)
    out = tmp_path / "ds"
    _kill_when_busy([sys.executable, "-c", SIMBENCH_WITH_WALL, "generate", str(suite), "--seeds", "0-3", "-o",
                     str(out), "--jobs", "2", "--quiet"], out, _has_temp)


def test_kill9_of_generate_with_two_dask_workers(tmp_path):
    suite = _slow_suite(tmp_path)
    out = tmp_path / "ds"
    _kill_when_busy([sys.executable, "-c", SIMBENCH_WITH_WALL, "generate", str(suite), "--seeds", "0-3", "-o",
                     str(out), "--workers", "2", "--quiet"], out, _has_temp)


def test_kill9_of_bench_with_two_dask_workers(tmp_path):
    suite = _slow_suite(tmp_path, stages=["decode"])
    out = tmp_path / "report"
    cache = tmp_path / "cache"
    # the report folder appears only when complete: watch the render cache, where the workers write
    cache.mkdir()
    _kill_when_busy([sys.executable, "-c", SIMBENCH_WITH_WALL, "bench", str(suite), "-o", str(out), "--workers",
                     "2", "--cache-dir", str(cache), "--quiet"], cache,
                    lambda o: any(p.name.endswith(".tmp") for p in cache.rglob(".*")))
    assert not out.exists()                     # a killed bench leaves no folder under the output name


def test_sigterm_of_generate_stops_the_tree_and_leaves_no_temporary(tmp_path):
    suite = _slow_suite(tmp_path)
    out = tmp_path / "ds"
    proc = subprocess.Popen([sys.executable, "-c", SIMBENCH_WITH_WALL, "generate", str(suite), "--seeds", "0-3",
                             "-o", str(out), "--jobs", "2", "--quiet"], env=ENV, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (out.exists() and _has_temp(out) and len(_tree(proc.pid)) >= 3):
        time.sleep(0.05)
    tree = _tree(proc.pid)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(30) != 0
    t0 = time.monotonic()
    while _alive(tree) and time.monotonic() - t0 < 10:
        time.sleep(0.1)
    assert not _alive(tree)
    assert not _has_temp(out), sorted(p.name for p in out.rglob(".*"))
    assert not list(out.rglob("*.h5")) or all(
        (out / ".manifest" / p.parent.name / f"{int(p.stem.rsplit('seed', 1)[1]):05d}.json").exists()
        for p in out.rglob("*.h5"))


def test_second_generate_on_the_same_folder_is_refused(tmp_path, capsys):
    import fcntl

    from simbench.cli import main as simbench_main
    from simbench.renderers import register_renderer

    register_renderer("wall", synth.render)
    suite = _slow_suite(tmp_path, delay_s=0.0, frames=3)
    out = tmp_path / "ds"
    out.mkdir()
    fd = os.open(out / ".lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)          # what a running generate holds
    try:
        code = simbench_main(["generate", str(suite), "--seeds", "0-1", "-o", str(out), "--jobs", "0", "--quiet"])
    finally:
        os.close(fd)
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "another generate is running" in err
    assert sorted(p.name for p in out.iterdir()) == [".lock"]
