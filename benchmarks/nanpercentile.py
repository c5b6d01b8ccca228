"""The background's NaN-aware percentiles over time: ours (vectorised) against numpy's nanpercentile.

Eight VGA frames (640x480, the size of the Kinect depth imports) with 30 % of
the readings invalid (NaN), as a depth-only recording with holes has them;
prints one JSON object: seconds of each, in the same run, their ratio
(numpy / ours) and the largest difference between them.
"""

from __future__ import annotations

import json
import time
import warnings

import numpy as np

from rimproc.nanstats import nanpercentile_axis0


def main() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(3.0, 0.02, size=(8, 480, 640))
    x[rng.random(x.shape) < 0.3] = np.nan
    q = [90.0, 75.0]
    t0 = time.perf_counter()
    ours = nanpercentile_axis0(x, q)
    t_ours = time.perf_counter() - t0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        t0 = time.perf_counter()
        ref = np.nanpercentile(x, q, axis=0)
        t_ref = time.perf_counter() - t0
    print(json.dumps({"benchmark": "nanpercentile", "frames": 8, "size": [640, 480], "nan_fraction": 0.3,
                      "ours_s": round(t_ours, 4), "numpy_s": round(t_ref, 3), "ratio": round(t_ref / t_ours, 1),
                      "max_abs_difference": float(np.nanmax(np.abs(ours - ref)))}))


if __name__ == "__main__":
    main()
