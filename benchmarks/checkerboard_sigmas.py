"""Are the rendered checkerboard's sigmas honest? RMS of (estimate - truth) / sigma over seeds, per image weighting.

Renders ``scenes/checkerboard_sr3000.yaml`` at each seed (and the SR-3000 wall once, for
``--wall``), calibrates every recording as ``rimproc calibrate geometry REC.h5 --wall WALL.h5``
does with equal weights (OpenCV's estimator) and with each station's estimated variance
(``--weights components``), and scores fx, fy, cx, cy against the recording's truth. An honest
sigma gives an RMS of error / sigma near 1 (0.7..1.3 over 10 seeds is the band 10 draws of
a standard normal allow).

Prints one line per seed and weighting and, as its last line, one JSON object:
``{weights: {equal|components: {rms_z: [fx, fy, cx, cy], max_abs_z, max_focal_error_pct}}, seeds}``.

Usage: python -m benchmarks.checkerboard_sigmas [--seeds 110-119] [--work DIR]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
INTRINSICS = ("fx", "fy", "cx", "cy")
MODEL = INTRINSICS + ("k1", "k2", "p1", "p2", "k3")


def _seeds(text: str) -> list[int]:
    a, _, b = text.partition("-")
    return list(range(int(a), int(b or a) + 1))


def _render(scene: Path, out: Path, seed: int | None = None) -> Path:
    from simbench.cli import main as simbench_main

    if not out.exists():
        extra = [] if seed is None else ["--seed", str(seed)]
        if simbench_main(["render", str(scene), "-o", str(out), "--quiet", *extra]) != 0:
            raise SystemExit(f"could not render {scene}")
    return out


def main() -> None:
    from rimproc.io import open_recording
    from rimproc.stages.geometry import GeometryOptions, calibrate_geometry

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="110-119", help="A-B (default 110-119; the slow test uses 100-109)")
    ap.add_argument("--work", type=Path, default=None, help="keep the renders here")
    args = ap.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="checker_sigmas_"))
    work.mkdir(parents=True, exist_ok=True)
    wall = _render(ROOT / "scenes" / "wall_sr3000.yaml", work / "wall.h5")
    z = {"equal": [], "components": []}
    focal = {"equal": [], "components": []}
    worst = {"equal": 0.0, "components": 0.0}
    seeds = _seeds(args.seeds)
    for seed in seeds:
        path = _render(ROOT / "scenes" / "checkerboard_sr3000.yaml", work / f"checker{seed}.h5", seed)
        with open_recording(path) as rec:
            a = rec.truth["sensor"].attrs
            true = {n: float(a.get(n, 0.0)) for n in MODEL}
        for weights in z:
            sol = calibrate_geometry(path, options=GeometryOptions(
                wall=wall, weights=None if weights == "equal" else weights)).solution
            zi = [(sol.params[n] - true[n]) / sol.std[n] for n in INTRINSICS]
            z[weights].append(zi)
            focal[weights].append(max(abs(sol.params[n] / true[n] - 1.0) for n in ("fx", "fy")) * 100)
            worst[weights] = max(worst[weights], max(abs(sol.params[n] - true[n]) / sol.std[n]
                                                     for n in MODEL if sol.std[n] > 0))
            print(f"seed {seed} {weights:10s} error / sigma (fx, fy, cx, cy) {np.round(zi, 2).tolist()}", flush=True)
    out = {"seeds": [seeds[0], seeds[-1]], "weights": {
        w: {"rms_z": [round(float(v), 3) for v in np.sqrt(np.mean(np.square(z[w]), axis=0))],
            "max_abs_z": round(float(worst[w]), 3), "max_focal_error_pct": round(float(max(focal[w])), 3)}
        for w in z}}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
