"""The LED field through the lens over seeds: centroid error per spot model, object-point precision, sigmas.

Renders a LED-field scene at several seeds, measures every station's LEDs
with each spot model of :func:`rimproc.calib.targets.station.refine_station`
("centroid": the seed's threshold + centroid; "gaussian": windowed,
deblended centroid; "disc": disc-coverage fit) against the true projections,
chooses the model with the least RMS error on the first ``--fit`` seeds and
reports it on the others (held out); then calibrates every recording as
``rimproc calibrate geometry`` does and scores it against the truth:
object-point precision, each intrinsic's error in its sigmas, the RMS of
error / sigma, the significant parameters.

Prints one line per seed and, as its last line, one JSON object.

Usage: python -m benchmarks.ledfield_optics [--scene scenes/ledfield_sr2.yaml] [--seeds 41-45]
       [--fit 2] [--stations N] [--set optics.aberration_sigma_px=0.3 ...]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

MODELS = ("centroid", "gaussian", "disc")
INTRINSICS = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2")


def _seeds(text: str) -> list[int]:
    a, _, b = text.partition("-")
    return list(range(int(a), int(b or a) + 1))


def _scene(path: Path, settings: list[str]):
    """The scene file with ``key.sub=value`` settings applied (YAML values)."""
    import yaml

    from simbench.scene import parse_scene

    doc = yaml.safe_load(path.read_text())
    for item in settings:
        key, _, value = item.partition("=")
        node = doc
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = yaml.safe_load(value)
    return parse_scene(doc, str(path))


def centroid_errors(rec_path: Path) -> dict:
    """Detected minus true centre (N, 2) of the board's LEDs for each spot model (found stations only)."""
    from rimproc.calib.targets import LedBoard, station_of_frames
    from rimproc.calib.targets.recording import _station_images
    from rimproc.calib.targets.station import find_station, refine_station
    from rimproc.io import open_recording

    board = LedBoard.default()
    errs = {m: [] for m in MODELS}
    with open_recording(rec_path) as rec:
        station = station_of_frames(rec)
        center = np.asarray(rec.truth["targets/center_px"])
        ids = [s.decode() for s in rec.truth["targets/ids"][:]]
        col = [ids.index(t) for t in board.ids]
        for s in np.unique(station):
            idx = np.flatnonzero(station == s)
            imgs, _ = _station_images(rec, idx, False)
            mean = np.nanmean(imgs, axis=0)
            spots = find_station(mean, board)
            if spots is None:
                continue
            for m in MODELS:
                found = refine_station(mean, spots, m)
                seen = [k for k, t in enumerate(board.ids) if t in found]
                errs[m].append(np.array([found[board.ids[k]] for k in seen]) - center[idx[0], np.array(col)[seen]])
    return {m: np.concatenate(v) if v else np.zeros((0, 2)) for m, v in errs.items()}


def calibration_scores(rec_path: Path, work: Path) -> dict:
    """Calibrate as the command does, score against the truth."""
    from rimproc import calibrate_geometry
    from rimproc.score.geometry import score_geometry

    res = calibrate_geometry(rec_path)
    sc = score_geometry(rec_path, res.calibration)
    out = {"stations": int(res.observations.num_stations),
           "object_point_std_mm": [1e3 * v for v in sc["object_point_std_m"]],
           "reprojection_rms_px": sc["reprojection_rms_px"], "significant": sc["significant"]}
    for n in INTRINSICS:
        e = sc[n]
        out[n] = {"error": e["est"] - e["true"], "std": e["std"], "z": (e["est"] - e["true"]) / e["std"]}
    return out


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a ** 2))) if a.size else float("nan")


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", type=Path, default=Path(__file__).resolve().parents[1] / "scenes" / "ledfield_sr2.yaml")
    ap.add_argument("--seeds", default="41-45")
    ap.add_argument("--fit", type=int, default=2, help="seeds the spot model is chosen on (the first ones)")
    ap.add_argument("--stations", type=int, default=None)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scene setting, e.g. optics.psf=false")
    ap.add_argument("--no-calibration", action="store_true")
    args = ap.parse_args(argv)
    from simbench.render import render_scene

    scene = _scene(args.scene, args.set)
    seeds = _seeds(args.seeds)
    per_seed = {}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in seeds:
            rec = render_scene(scene, Path(tmp) / f"led_{seed}.h5", frames=args.stations, seed=seed)
            errs = centroid_errors(rec)
            row = {"centroid_rms_px": {m: _rms(e) for m, e in errs.items()}}
            if not args.no_calibration:
                row.update(calibration_scores(rec, Path(tmp)))
            per_seed[seed] = row
            print(seed, json.dumps(row), flush=True)
            rec.unlink()
    fit, held = seeds[:args.fit], seeds[args.fit:]
    chosen = min(MODELS, key=lambda m: np.median([per_seed[s]["centroid_rms_px"][m] for s in fit]))
    out = {"scene": str(args.scene.name), "settings": args.set, "seeds": seeds, "fit_seeds": fit, "held_out_seeds": held,
           "chosen_model": chosen,
           "held_out_centroid_rms_px": {m: {"median": float(np.median([per_seed[s]["centroid_rms_px"][m] for s in held])),
                                            "worst": float(np.max([per_seed[s]["centroid_rms_px"][m] for s in held]))}
                                        for m in MODELS} if held else None,
           "per_seed": per_seed}
    if not args.no_calibration:
        op = np.array([per_seed[s]["object_point_std_mm"] for s in seeds])
        z = np.array([[per_seed[s][n]["z"] for n in INTRINSICS] for s in seeds])
        out["object_point_std_mm"] = {"median": np.median(op, axis=0).tolist(), "worst": op.max(axis=0).tolist()}
        out["max_abs_z"] = {n: float(np.max(np.abs(z[:, i]))) for i, n in enumerate(INTRINSICS)}
        out["rms_z"] = {n: float(np.sqrt(np.mean(z[:, i] ** 2))) for i, n in enumerate(INTRINSICS)}
        out["rms_z_all"] = float(np.sqrt(np.mean(z ** 2)))
        out["significant_count"] = {n: int(sum(n in per_seed[s]["significant"] for s in seeds)) for n in INTRINSICS}
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
