"""Calibration errors against truth over several rendered LED fields: OpenCV, equal weights, variance components.

Usage::

    python -m benchmarks.geometry_units LED1.h5 [LED2.h5 ...] [-o OUT.json]

Render the fields of different camera units (the fixed pattern, PRNU, is a
property of the unit: ``sensor: {preset: SR2, overrides: {device_seed: N}}``
in a copy of ``scenes/ledfield_sr2.yaml``). One field is one draw of the
detections' errors; only several say which estimator errs less. Prints
JSON: per recording and estimator the errors of fx, fy, cx, cy, k1, k2
[px, -] and the significant additional parameters; over all recordings
the RMS of each error in units of the equal-weight adjustment's sigma.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

NAMES = ("fx", "fy", "cx", "cy", "k1", "k2")


def _truth(rec) -> dict:
    a = rec.truth["sensor"].attrs
    return {n: float(a[n]) for n in NAMES}


def main(argv=None) -> int:
    from rimproc.calib.bundle import BundleOptions, bundle_adjust
    from rimproc.calib.bundle.opencv_peer import calibrate_opencv
    from rimproc.calib.targets import observations_from_recording
    from rimproc.io import open_recording

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recordings", nargs="+", type=Path)
    ap.add_argument("-o", "--output", type=Path)
    args = ap.parse_args(argv)
    rows = []
    for path in args.recordings:
        with open_recording(path) as rec:
            truth = _truth(rec)
            obs, skipped = observations_from_recording(rec, with_ranges=False)
        cv = calibrate_opencv(obs)
        eq = bundle_adjust(obs, BundleOptions(), cv)
        vc = bundle_adjust(obs, BundleOptions(image_weights="components"), cv)
        row = {"recording": path.name, "stations": obs.num_stations, "skipped": skipped,
               "sigma_equal": {n: eq.std[n] for n in NAMES}, "sigma_components": {n: vc.std[n] for n in NAMES},
               "variance_components": vc.variance_components}
        for key, sol in (("opencv", cv), ("equal", eq), ("components", vc)):
            row[key] = {n: sol.params[n] - truth[n] for n in NAMES}
            row[key + "_significant"] = list(getattr(sol, "significant", ()) or ())
        rows.append(row)
    summary = {}
    for key in ("opencv", "equal", "components"):
        z = np.array([[r[key][n] / r["sigma_equal"][n] for n in NAMES] for r in rows])
        summary[key] = {n: float(v) for n, v in zip(NAMES, np.sqrt(np.mean(z ** 2, axis=0)))}
    out = {"recordings": rows, "rms_error_in_equal_sigmas": summary}
    text = json.dumps(out, indent=1)
    if args.output:
        args.output.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
