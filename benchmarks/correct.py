"""Correction throughput: the fused numba kernel against the plain numpy reference.

Corrects 1000 frames of 176x144 distances (SR-3000 size) with a B-spline
cyclic model, an FPN map, a reflectivity term and a warm-up model, and prints
one JSON object: corrected frames/s of each, in the same run, their ratio
(ours / reference) and the largest difference between them [m].
"""

from __future__ import annotations

import json
import time

import numpy as np

from rimproc.calib.distance import DistanceCalibration, ReflectivityModel, fit_cyclic
from rimproc.calib.warmup import ExpDrift, WarmupModel
from rimproc.correct import CorrectionTables, correct_distance, correct_distance_reference


def best_time(fn, repeats: int = 3) -> float:
    """Best wall time [s] over ``repeats`` runs of ``fn()``."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    n, h, w = 1000, 144, 176
    rng = np.random.default_rng(0)
    x = np.linspace(0.4, 7.45, 20000)
    g = fit_cyclic("bspline", x, 0.03 * np.sin(2 * np.pi * x / 1.874) + 0.003 * np.cos(6 * np.pi * x / 1.874),
                   np.ones_like(x), 20e6)
    cal = DistanceCalibration(g, 0.02 * rng.standard_normal((h, w)), ReflectivityModel(4.0, (0.004, -0.0004)),
                              20e6, {})
    tables = CorrectionTables.build(cal, WarmupModel(ExpDrift(0.0, 0.04, 110.0), None))
    dist = rng.uniform(0.5, 7.4, size=(n, h, w)).astype(np.float32)
    amp = rng.uniform(5.0, 3000.0, size=(n, h, w)).astype(np.float32)
    t = np.linspace(0, 600, n)
    correct_distance(dist[:2], amp[:2], t[:2], tables)  # compile (cached on disk after the first run)
    fast = n / best_time(lambda: correct_distance(dist, amp, t, tables))
    ref_n = 100
    ref = ref_n / best_time(lambda: [correct_distance_reference(dist[i:i + 1], amp[i:i + 1], t[i:i + 1], tables)
                                     for i in range(ref_n)], repeats=2)
    diff = float(np.max(np.abs(correct_distance(dist[:ref_n], amp[:ref_n], t[:ref_n], tables)
                               - correct_distance_reference(dist[:ref_n], amp[:ref_n], t[:ref_n], tables))))
    try:
        import numba
        threads = numba.get_num_threads()
    except ImportError:  # pragma: no cover
        threads = None
    print(json.dumps({"benchmark": "correct", "frames": n, "width": w, "height": h,
                      "frames_per_s": round(fast, 1), "reference_frames_per_s": round(ref, 1),
                      "ratio": round(fast / ref, 2), "max_abs_difference_m": diff, "threads": threads}))


if __name__ == "__main__":
    main()
