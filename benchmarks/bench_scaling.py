"""Bench throughput with 1 and 2 local worker processes (scenes rendered and scored per second).

Runs the bench's task graph (render -> decode stage scored against truth) on
``--scenes`` copies of one scene with distinct seeds, each time with an empty
render cache, once on 1 worker process and once on 2. The scene is the real
``scenes/wall_sr3000.yaml`` rendered by the ``simbench`` renderer. Each run
includes starting its worker processes (imports and JIT compilation, a few
seconds a process); the default 200 frames a scene make the
work large enough that this start-up is amortised as in a real suite (with 30
frames the start-up of the second worker took as long as the work it shared,
and the measured ratio was ~0.75-0.9 where steady state gives ~1.9). The machine's load average before and
after is reported: on a shared machine other processes take the cores the
second worker would use, and ``cpu_control_ratio`` (a pure-Python loop on 2
processes over 1, measured in the same run) says how much a second process
can gain at all. Last line: JSON {throughput_1, throughput_2, ratio, ...}.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def _suite(tmp: Path, scenes: int, frames: int) -> tuple[Path, str]:
    scene = str(ROOT / "scenes" / "wall_sr3000.yaml")
    doc = {"name": "scaling", "frames": frames,
           "scenes": [{"name": f"s{i}", "scene": scene, "seed": i, "stages": ["decode"]} for i in range(scenes)]}
    path = tmp / "suite.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path, "simbench"


def _spin(n: int) -> int:
    x = 0
    for i in range(n):
        x += i
    return x


def cpu_control_ratio(jobs: int = 4, n: int = 6_000_000) -> float:
    """Throughput of a pure-Python CPU loop on 2 processes over 1, measured now: what the machine offers."""
    import concurrent.futures as cf
    import multiprocessing

    seconds = {}
    for workers in (1, 2):
        with cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            list(pool.map(_spin, [1000] * workers))  # start the workers first
            t0 = time.perf_counter()
            list(pool.map(_spin, [n] * jobs))
            seconds[workers] = time.perf_counter() - t0
    return seconds[1] / seconds[2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=8)
    ap.add_argument("--frames", type=int, default=200)
    args = ap.parse_args()
    from rimproc.executor import Executor
    from simbench.bench import run_bench

    import os

    out = {"cpu_count": os.cpu_count(), "load_avg_1min_before": round(os.getloadavg()[0], 2)}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        suite, renderer = _suite(tmp, args.scenes, args.frames)
        for n in (1, 2):
            t0 = time.perf_counter()
            run = run_bench(suite, tmp / f"out{n}", executor=Executor("processes", n), cache_dir=tmp / f"cache{n}",
                            report=False)
            wall = time.perf_counter() - t0
            bad = [k for k, e in run.results["scenes"].items() if e["stages"]["decode"]["status"] != "ok"]
            if bad:
                sys.exit(f"bench_scaling: scenes failed: {bad}")
            out[f"seconds_{n}"] = round(wall, 3)
            out[f"throughput_{n}"] = args.scenes / wall
    out["ratio"] = out["throughput_2"] / out["throughput_1"]
    out["load_avg_1min_after"] = round(os.getloadavg()[0], 2)  # other processes on the machine compete
    out["cpu_control_ratio"] = cpu_control_ratio()
    out.update({"scenes": args.scenes, "frames": args.frames, "renderer": renderer})
    print(json.dumps(out))


if __name__ == "__main__":
    main()
