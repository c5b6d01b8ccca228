"""Decode throughput: the batched numba decoder against a plain per-frame numpy reference.

Decodes 1000 frames of 176x144 uint16 taps (SR-3000 size) and prints one JSON
object: frames/s of each, in the same run, and their ratio (ours / reference).
"""

from __future__ import annotations

import json
import time

import numpy as np

from rimproc.decode import DecodeParams, decode, decode_reference


def best_rate(fn, frames: int, repeats: int = 3) -> float:
    """Best frames/s over ``repeats`` runs of ``fn()`` that decodes ``frames`` frames."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return frames / best


def main() -> None:
    n, h, w = 1000, 144, 176
    rng = np.random.default_rng(0)
    taps = rng.integers(0, 65536, size=(n, 4, h, w), dtype=np.uint16)
    params = DecodeParams()
    decode(taps[:2], params)  # compile (cached on disk after the first run)
    batched = best_rate(lambda: decode(taps, params), n)
    ref_n = 200
    reference = best_rate(lambda: [decode_reference(taps[i], params) for i in range(ref_n)], ref_n)
    try:
        import numba
        threads = numba.get_num_threads()
    except ImportError:  # pragma: no cover
        threads = None
    print(json.dumps({"benchmark": "decode", "frames": n, "width": w, "height": h,
                      "frames_per_s": round(batched, 1), "reference_frames_per_s": round(reference, 1),
                      "ratio": round(batched / reference, 2), "threads": threads}))


if __name__ == "__main__":
    main()
