"""The tap-consistency flag over seeds: motion-mixed pixels found on the running scene, false flags on a wall.

Renders ``scenes/run_sr3000_25hz.yaml`` (tap timing on) and ``scenes/wall_sr3000.yaml``
at ``--seeds`` seeds each (the scene's seed + 0, 1, ...), decodes them with the
default flag thresholds (``tap_alpha`` 1e-4, z = 3.89), scores the
``tap_inconsistent`` bit against ``/truth/motion_mixed`` (rule:
:class:`rimproc.score.flags.MotionTruthRule`) and measures the wall's false-flag
rate at nominal levels 1e-4, 1e-3 and 1e-2. Nothing is fitted: the thresholds
come from the noise model. Prints per seed, then the median and worst; the last
line is one JSON object.

Usage: python -m benchmarks.motion_flags [--seeds 5] [--work DIR]
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np

SCENES = Path(__file__).resolve().parents[1] / "scenes"
LEVELS = (1e-4, 1e-3, 1e-2)


def _render(scene: Path, seed: int, work: Path) -> Path:
    from simbench.render import render_scene
    from simbench.scene import load_scene

    out = work / f"{scene.stem}_s{seed}.h5"
    if not out.exists():
        render_scene(load_scene(scene), out, seed=seed, created="1970-01-01T00:00:00+00:00")
    return out


def _decode(rec: Path, alpha: float, work: Path) -> Path:
    from rimproc.flags import FlagParams
    from rimproc.stages.decode import DecodeOptions, decode_recording

    out = work / f"{rec.stem}_a{alpha:g}.h5"
    if not out.exists():
        decode_recording(rec, out, options=DecodeOptions(keep_raw=False, flags=FlagParams(tap_alpha=alpha)))
    return out


def main() -> None:
    import argparse

    from rimproc.flags import TAP_INCONSISTENT
    from rimproc.io import open_recording
    from rimproc.score.flags import score_motion_flags
    from simbench.scene import load_scene

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--work", default=None, help="keep the recordings here (default: a temporary folder)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.work or tmp)
        work.mkdir(parents=True, exist_ok=True)
        run, wall = SCENES / "run_sr3000_25hz.yaml", SCENES / "wall_sr3000.yaml"
        out: dict = {"run": [], "wall": []}
        for k in range(args.seeds):
            seed = load_scene(run).seed + k
            s = score_motion_flags(_decode(_render(run, seed, work), 1e-4, work))
            s["seed"] = seed
            out["run"].append(s)
            print(f"run  seed {seed}: precision {s['precision']:.3f} recall {s['recall']:.3f} "
                  f"({s['positives']} positives, {s['negatives']} negatives, {s['left_out']} left out)", flush=True)
        for k in range(args.seeds):
            seed = load_scene(wall).seed + k
            rec = _render(wall, seed, work)
            rates = {}
            for alpha in LEVELS:
                with open_recording(_decode(rec, alpha, work)) as r:
                    f = r.read("flags")
                rates[f"{alpha:g}"] = float(np.count_nonzero(f & TAP_INCONSISTENT) / f.size)
            out["wall"].append({"seed": seed, "pixels": int(f.size), "rate": rates})
            print(f"wall seed {seed}: " + "  ".join(f"nominal {a} -> {v:.3g}" for a, v in rates.items()), flush=True)
        summary = {"run": {m: {"median": float(np.median([s[m] for s in out["run"]])),
                               "worst": float(np.min([s[m] for s in out["run"]]))} for m in ("precision", "recall")},
                   "wall": {a: {"median": float(np.median([w["rate"][a] for w in out["wall"]])),
                                "worst_abs_dev": float(max(abs(w["rate"][a] - float(a)) for w in out["wall"]))}
                            for a in out["wall"][0]["rate"]},
                   "seeds": args.seeds}
        for m, v in summary["run"].items():
            print(f"run  {m}: median {v['median']:.3f}, worst {v['worst']:.3f} over {args.seeds} seeds")
        for a, v in summary["wall"].items():
            print(f"wall nominal {a}: median rate {v['median']:.3g}, worst |rate - nominal| {v['worst_abs_dev']:.3g}")
        print(json.dumps({"summary": summary, **out}, default=float))


if __name__ == "__main__":
    main()
