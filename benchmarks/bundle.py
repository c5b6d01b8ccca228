"""Benchmark: GTSAM self-calibrating bundle adjustment (with marginals) vs OpenCV on the same points.

SR-2 LED field: 35 stations x 25 LEDs, 0.05 px centroid noise. ``seconds`` is
the adjustment (optimisation, Marginals, variance factor, significance,
object-point precision) from OpenCV's initial values; ``opencv_seconds`` is
``cv2.calibrateCameraExtended`` on the same detections. Best of ``--repeats``.
Last line: one JSON object {seconds, opencv_seconds, ratio = opencv_seconds / seconds, ...}.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--stations", type=int, default=35)
    args = parser.parse_args()

    from rimproc.calib.bundle import BundleOptions, bundle_adjust
    from rimproc.calib.bundle.opencv_peer import calibrate_opencv
    from tests.support.bundle_synth import synthetic_network

    net = synthetic_network(np.random.default_rng(35), args.stations, centroid_sigma_px=0.05,
                            max_tilt_rad=np.deg2rad(60))
    obs = net.observations
    init = calibrate_opencv(obs)
    bundle_adjust(obs, BundleOptions(), initial=init)  # warm up imports
    ours, theirs = [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        init = calibrate_opencv(obs)
        theirs.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        sol = bundle_adjust(obs, BundleOptions(), initial=init)
        ours.append(time.perf_counter() - t0)
    seconds, opencv_seconds = min(ours), min(theirs)
    print(json.dumps({"seconds": seconds, "opencv_seconds": opencv_seconds, "ratio": opencv_seconds / seconds,
                      "stations": obs.num_stations, "observations": obs.num_observations,
                      "iterations": sol.iterations, "fx_error_px": sol.params["fx"] - net.intrinsics.fx,
                      "opencv_fx_error_px": init.params["fx"] - net.intrinsics.fx}))


if __name__ == "__main__":
    main()
