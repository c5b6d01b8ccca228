"""Tracking scores of both methods on synthetic scenes (or on given recordings with truth).

Synthetic scenes (cylinder people in the room of :mod:`tests.support.synthetic`):
one person at 5 Hz and 25 Hz, two people crossing (the far one hidden), three
people at 25 Hz.
Prints a table and, as its last line, one JSON object
``{scene: {method: tracking section}}``.

Usage: python -m benchmarks.track_scores [REC.h5 ...] [--calibration CAL.yaml]
(rendered scenes: ``simbench render scenes/walk_one.yaml -o walk_one.h5`` first)
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np

from rimproc import TrackParams, score_tracking, track_recording, write_tracks
from tests.support.synthetic import SyntheticPerson, SyntheticRoom, straight_walk, write_recording


def scenes():
    """name -> (rate_hz, people)."""
    out = {}
    out["walk_one_5hz"] = (5.0, [SyntheticPerson(1, straight_walk((-1.9, 4.2), (1.9, 4.8), 30))])
    out["walk_one_25hz"] = (25.0, [SyntheticPerson(1, straight_walk((-1.9, 4.2), (1.9, 4.8), 150))])
    out["walk_cross_5hz"] = (5.0, [SyntheticPerson(1, straight_walk((-1.9, 3.8), (1.9, 3.8), 30)),
                                   SyntheticPerson(2, straight_walk((1.9, 5.2), (-1.9, 5.2), 30))])
    out["walk_three_25hz"] = (25.0, [SyntheticPerson(1, straight_walk((-1.9, 3.6), (1.9, 4.0), 125)),
                                     SyntheticPerson(2, straight_walk((1.9, 4.8), (-1.9, 4.6), 125)),
                                     SyntheticPerson(3, straight_walk((-1.0, 5.6), (1.2, 5.6), 125))])
    return out


def evaluate(path: Path, work: Path, calibration=None) -> dict:
    """Scores of both methods on one recording, tracked with ``calibration`` (a CAL.yaml) when given."""
    res = {}
    for method in ("threshold", "condensation"):
        tracks = track_recording(path, calibration, TrackParams(method=method))
        out = write_tracks(tracks, work / f"{path.stem}_{method}", plots=False)
        res[method] = score_tracking(path, out)
    return res


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recordings", nargs="*", metavar="REC.h5")
    ap.add_argument("--calibration", metavar="CAL.yaml",
                    help="intrinsics and distortion to track with; its distance section corrects the frames")
    args = ap.parse_args()
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        paths = [Path(p) for p in args.recordings]
        if not paths:
            for name, (rate, people) in scenes().items():
                p = work / f"{name}.h5"
                write_recording(p, SyntheticRoom(), people, rate, np.random.default_rng(7))
                paths.append(p)
        for p in paths:
            results[p.stem] = evaluate(p, work, args.calibration)
    keys = ("mota", "idf1", "hota", "id_switches", "trajectory_rmse_m")
    print(f"{'scene':18s} {'method':13s} " + " ".join(f"{k:>17s}" for k in keys))
    for scene, r in results.items():
        for method, s in r.items():
            print(f"{scene:18s} {method:13s} " + " ".join(
                f"{s[k]:17.3f}" if isinstance(s[k], float) else f"{str(s[k]):>17s}" for k in keys))
    print(json.dumps(results))


if __name__ == "__main__":
    main()
