"""Sensor-model throughput: simulate_taps alone at 176x144 (SR-3000), 1 and 3x3 sub-samples a pixel, one core.

The scene is a white wall at 2.463 m whose per-sub-sample ranges are jittered
(every pixel different, as in a rendered room), with ambient light, every
effect and the default "fast" noise on. The process is pinned to one CPU and
runs single-threaded; ``frames_per_s`` is frames per CPU-second of the process
(``time.process_time``, best of several batches), i.e. the throughput of one
dedicated core even when the machine is shared; the wall-clock rate of the same
batches is given as ``wall_frames_per_s`` (lower when other processes share the
core). For reference the "exact" noise path (numpy Poisson) is timed too.
Prints one JSON object as its last line: frames_per_s, frames_per_s_3x3, ...
"""

from __future__ import annotations

import json
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from simbench.sensor import SR3000, simulate_taps, wall_samples  # noqa: E402


def rates(fn, frames: int, repeats: int = 7) -> tuple[float, float]:
    """(best wall-clock frames/s, best CPU-time frames/s) over ``repeats`` batches of ``frames`` calls."""
    wall, cpu = np.inf, np.inf
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(frames):
            fn()
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return frames / wall, frames / cpu


def scene(k: int, rng: np.random.Generator):
    s = wall_samples(SR3000, 2.463, 0.8, subsamples=k, ambient_w_m2=0.2)
    s.range_m = (s.range_m * rng.uniform(0.8, 1.2, s.range_m.shape)).astype(np.float32)
    return s


def main() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    rng = np.random.default_rng(0)
    out = {"benchmark": "sensor", "sensor": SR3000.name, "width": SR3000.width, "height": SR3000.height,
           "cores": 1}
    for key, k, frames in (("", 1, 400), ("_3x3", 3, 100)):
        s = scene(k, rng)
        simulate_taps(s, np.inf, SR3000, rng)            # compile (cached on disk after the first run)
        wall, cpu = rates(lambda: simulate_taps(s, np.inf, SR3000, rng), frames)
        out[f"frames_per_s{key}"] = round(cpu, 1)
        out[f"wall_frames_per_s{key}"] = round(wall, 1)
    s = scene(1, rng)
    simulate_taps(s, np.inf, SR3000, rng, noise="exact")
    out["exact_noise_frames_per_s"] = round(rates(lambda: simulate_taps(s, np.inf, SR3000, rng, noise="exact"),
                                                  50, repeats=3)[1], 1)
    out["goal_frames_per_s"] = 2000
    out["timer"] = "process_time"
    print(json.dumps(out))


if __name__ == "__main__":
    main()
