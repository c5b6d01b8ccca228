"""Likelihood throughput of the Condensation tracker: frames per second per target at 1028 particles, one core.

Each "frame" is one full likelihood evaluation of the particle set (every
particle's reduced range histogram and Bhattacharyya coefficient) plus the
propagation, weighting and resampling of :class:`Condensation.step`; the
reference is the plain-numpy likelihood (one box at a time) on the same
particles. Prints one JSON object as its last line:
``{frames_per_s, reference_frames_per_s, ratio, particles, ...}``.

Usage: python -m benchmarks.track [--particles N] [--repeats R]
"""

from __future__ import annotations

import argparse
import json
import os
import time

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from rimproc.track.background import background_from_frames, foreground_mask  # noqa: E402
from rimproc.track.condensation import CondensationParams, initialise  # noqa: E402
from rimproc.track.histogram import rho_batch, rho_batch_reference  # noqa: E402
from tests.support.synthetic import SyntheticPerson, SyntheticRoom, render_sequence, straight_walk  # noqa: E402


def _best_time(fn, repeats: int, inner: int) -> float:
    fn()
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(inner):
            fn()
        best = min(best, (time.process_time() - t0) / inner)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=1028)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    room = SyntheticRoom()
    person = SyntheticPerson(1, straight_walk((-1.0, 4.0), (1.0, 4.0), 20))  # ~4 m away: a 24 x 80 px box
    data = render_sequence(room, [person], np.random.default_rng(0))
    bg = background_from_frames(data["distance"])
    frames = [d.astype(float) for d in data["distance"]]
    masks = [~foreground_mask(d, bg) for d in frames]
    params = CondensationParams(particles=args.particles)
    fx, fy = room.intrinsics.fx, room.intrinsics.fy
    filt, _ = initialise(frames[0], masks[0], data["box_px"][0, 0], fx, fy, params, np.random.default_rng(1))
    # a converged particle set for a fair box size: run the filter over the sequence once
    for d, m in zip(frames[1:], masks[1:]):
        filt.step(d, m, 0.2)
    s = filt.particles.copy()
    d, m = frames[-1], masks[-1]
    args_l = (d, m, s[:, 0], s[:, 1], s[:, 6], s[:, 7], fx, fy, filt.target)
    np.testing.assert_allclose(rho_batch(*args_l), rho_batch_reference(*args_l), atol=1e-12)
    t_fast = _best_time(lambda: rho_batch(*args_l), args.repeats, 20)
    t_ref = _best_time(lambda: rho_batch_reference(*args_l), max(2, args.repeats // 2), 1)

    def full_step():
        filt.particles = s.copy()
        filt.step(d, m, 0.2)

    t_step = _best_time(full_step, args.repeats, 20)
    box = np.median(s[:, 6:8], axis=0) * np.array([fx, fy]) / float(np.nanmedian(d[m == 0])) * 2
    print(json.dumps({"frames_per_s": 1.0 / t_fast, "reference_frames_per_s": 1.0 / t_ref,
                      "ratio": t_ref / t_fast, "particles": int(args.particles),
                      "step_frames_per_s": 1.0 / t_step, "box_px": [round(float(b), 1) for b in box],
                      "clock": "process_time, best of repeats"}))


if __name__ == "__main__":
    main()
