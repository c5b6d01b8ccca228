"""Tracking scores of both methods on rendered people scenes at several seeds: median and worst.

Renders each scene at ``--seeds`` seeds (the scene's own seed + 0, 1, ...;
recordings are kept in ``--work`` and reused), tracks each with both methods
and the given calibration, scores them against the truth and prints, per scene
and method, the median and the worst over the seeds of MOTA, IDF1, identity
switches, 3D RMSE and the standing IoU (the smallest IoU of the best track
box with a true box while that person stands still; "-" when nobody stands).
The last line is one JSON object ``{scene: {method: [per-seed scores]}}``.
With ``--flags`` each recording is decoded first (``rimproc decode``: per-pixel
``/flags``) and each method runs three times: ``METHOD+flags`` leaves out the
pixels ``rimproc track`` leaves out by default (saturated, low amplitude,
invalid), ``METHOD+tap`` the tap-inconsistent ones too, ``METHOD-keep`` keeps
every pixel (``--keep-flags``). ``--noise-from-recording`` decodes with the flags' noise
model scaled per pixel by the recording's own tap residuals. ``--pixel-scale S`` renders with a
camera of S times the preset's resolution over the same view and the same light a pixel
(:func:`simbench.frame_plan.with_pixel_scale`).

Usage: python -m benchmarks.track_scenes SCENE.yaml ... [--seeds 5] [--calibration CAL.yaml]
       [--work DIR] [--render-only] [--flags [--noise-from-recording]] [--pixel-scale S]
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np

KEYS = ("mota", "idf1", "id_switches", "trajectory_rmse_m", "stand_iou_min")
WORST = {"mota": min, "idf1": min, "id_switches": max, "trajectory_rmse_m": max, "stand_iou_min": min}


def render(scene: Path, seed: int, work: Path, pixel_scale: float | None = None) -> Path:
    """The recording of ``scene`` at ``seed`` in ``work`` (rendered when missing), with
    ``pixel_scale`` seen by a camera of that many times the resolution (:func:`with_pixel_scale`)."""
    from simbench.frame_plan import with_pixel_scale
    from simbench.render import render_scene
    from simbench.scene import load_scene

    tag = "" if pixel_scale is None else f"_x{pixel_scale:g}"
    out = work / f"{scene.stem}{tag}_s{seed}.h5"
    if not out.exists():
        tmp = out.with_suffix(".part.h5")
        sc = load_scene(scene)
        render_scene(sc if pixel_scale is None else with_pixel_scale(sc, pixel_scale), tmp, seed=seed)
        tmp.rename(out)
    return out


def stand_iou_min(rec_path: Path, rows) -> float | None:
    """Smallest IoU, over the frames where a true person stands still (< 0.05 m/s for 1 s), of the best track box."""
    from rimproc.io import open_recording
    from rimproc.track.boxes import iou

    with open_recording(rec_path) as rec:
        pos = np.asarray(rec.read("truth/people/position_m"), float)
        box = np.asarray(rec.read("truth/people/box_px"), float)
        t = np.asarray(rec.time_s, float)
    rate = 1.0 / float(np.median(np.diff(t)))
    win = max(int(round(rate)), 1)
    by_frame: dict[int, list] = {}
    for r in rows:
        by_frame.setdefault(r.frame, []).append(np.asarray(r.box_px, float))
    worst = None
    for k in range(pos.shape[1]):
        speed = np.full(len(t), np.inf)
        speed[1:] = np.linalg.norm(np.diff(pos[:, k, :2], axis=0), axis=1) / np.diff(t)
        still = np.array([np.all(speed[max(i - win // 2, 1):i + win // 2 + 1] < 0.05) for i in range(len(t))])
        for i in np.flatnonzero(still & np.all(np.isfinite(box[:, k]), axis=1)):
            best = max((iou(box[i, k], b) for b in by_frame.get(i, [])), default=0.0)
            worst = best if worst is None else min(worst, best)
    return worst


def decoded(rec_path: Path, noise_from_recording: bool = False) -> Path:
    """``rec_path`` decoded with per-pixel flags beside it (decoded when missing)."""
    from rimproc.stages.decode import DecodeOptions, decode_recording

    out = rec_path.with_name(rec_path.stem + ("_decoded_rn.h5" if noise_from_recording else "_decoded.h5"))
    if not out.exists():
        decode_recording(rec_path, out, options=DecodeOptions(keep_raw=False,
                                                              noise_from_recording=noise_from_recording))
    return out


def evaluate(rec_path: Path, calibration=None, flags: bool = False, noise_from_recording: bool = False) -> dict:
    """``{method: scores}`` of one recording (with ``flags``: ``{method+flags, method-keep: scores}``)."""
    from rimproc import TrackParams, score_tracking, track_recording
    from rimproc.flags import DEFAULT_SKIP, TRACK_DEFAULT_SKIP

    variants = [("", TRACK_DEFAULT_SKIP)] if not flags else [("+flags", TRACK_DEFAULT_SKIP), ("+tap", DEFAULT_SKIP),
                                                             ("-keep", 0)]
    if flags:
        rec_path = decoded(rec_path, noise_from_recording)
    out = {}
    for method in ("condensation", "threshold"):
        for suffix, skip in variants:
            tracks = track_recording(rec_path, calibration, TrackParams(method=method, skip_flags=skip))
            s = score_tracking(rec_path, tracks)
            s["stand_iou_min"] = stand_iou_min(rec_path, tracks.rows)
            out[method + suffix] = s
    return out


def _fmt(x) -> str:
    if x is None:
        return "-"
    return f"{x:d}" if isinstance(x, (int, np.integer)) else f"{x:.3f}"


def main() -> None:
    import argparse

    from simbench.scene import load_scene

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="+", metavar="SCENE.yaml")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--seed-offset", type=int, default=0,
                    help="start at the scene's seed plus this (e.g. 5: seeds the rules were not built on)")
    ap.add_argument("--calibration", metavar="CAL.yaml", default=None)
    ap.add_argument("--work", metavar="DIR", default=None, help="keep the recordings here (default: a temporary folder)")
    ap.add_argument("--render-only", action="store_true")
    ap.add_argument("--pixel-scale", type=float, default=None, metavar="S",
                    help="render with a camera of S times the preset's resolution over the same view and the "
                         "same light a pixel (give no --calibration: the shipped one is the preset's)")
    ap.add_argument("--flags", action="store_true", help="decode first; track with flagged pixels left out and kept")
    ap.add_argument("--noise-from-recording", action="store_true",
                    help="with --flags: scale the flags' noise model by the recording's own residuals")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.work or tmp)
        work.mkdir(parents=True, exist_ok=True)
        results: dict = {}
        print(f"{'scene':20s} {'method':13s} " + " ".join(f"{k + ' med/worst':>26s}" for k in KEYS), flush=True)
        for scene in map(Path, args.scenes):
            base = load_scene(scene).seed
            recs = [render(scene, base + args.seed_offset + k, work, args.pixel_scale) for k in range(args.seeds)]
            if args.render_only:
                continue
            per = [evaluate(r, args.calibration, args.flags, args.noise_from_recording) for r in recs]
            results[scene.stem] = {m: [p[m] for p in per] for m in per[0]}
            for m, runs in results[scene.stem].items():
                cells = []
                for k in KEYS:
                    vals = [r[k] for r in runs if r.get(k) is not None]
                    cells.append("-" if not vals else f"{_fmt(type(vals[0])(np.median(vals)))}/{_fmt(WORST[k](vals))}")
                print(f"{scene.stem:20s} {m:13s} " + " ".join(f"{c:>26s}" for c in cells), flush=True)
        print(json.dumps(results, default=float))


if __name__ == "__main__":
    main()
