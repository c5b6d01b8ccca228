"""How good the bench's verdict is: false alarms on an unchanged build, and the regressions it detects.

Not part of ``make bench`` (it renders a pool of seeds). Three parts, each printing one JSON object:

``python -m benchmarks.verdict_power false-alarms POOL/results.json [--n 5 10] [--reruns 20]``
    POOL is a bench run of an unchanged build at many seeds, e.g.
    ``simbench bench scenes/suite_verdict.yaml -o POOL --seeds 105``. Its first N seeds are
    the baseline, the next N, N, ... seeds (disjoint) the reruns; a rerun is a false alarm when
    the verdict (``compare_distributions``, other seeds: Mann-Whitney) names any regression.

``python -m benchmarks.verdict_power particles POOL/results.json --fractions 0.1 0.5 0.9``
    Condensation with that fraction fewer particles, rerun on the baseline's seeds of
    ``walk_one`` (paired by seed), judged against the pool's first N seeds for N = 5 and 10.

``python -m benchmarks.verdict_power distance --pairs 101-110 --calibrations DIR``
    The SR-3000 track line fitted at seed S with the wall at S + 100, scored on the track line
    at S + 1000 (the calibrations are fitted into DIR when missing), then scored again with
    the FPN correction scaled by (1 - a) and with the cyclic correction scaled by (1 + e):
    judged (paired by seed) against the unchanged scores for N = 5 and 10.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _restrict(results: dict, seeds: list[int]) -> dict:
    """The results' distributions at ``seeds`` only (per metric, in the metric's own seeds)."""
    from simbench.bench.stats import distribution

    out = {"suite": results.get("suite"), "scenes": {}, "distributions": {}}
    for name, d in results["distributions"].items():
        pos = {s: i for i, s in enumerate(d["seeds"])}
        scene_seeds = sorted(d["seeds"])
        pick = [scene_seeds[i] for i in seeds if i < len(scene_seeds)]  # seeds given as indices
        vals = [d["values"][pos[s]] for s in pick]
        out["distributions"][name] = distribution(vals, pick, d["better"])
    return out


def false_alarms(pool: dict, n: int, reruns: int) -> dict:
    from simbench.bench.baseline import compare_distributions, make_baseline

    n_seeds = min(d["n"] for d in pool["distributions"].values())
    base = make_baseline(_restrict(pool, list(range(n))))
    chunks = [list(range(n * (k + 1), n * (k + 2))) for k in range(reruns) if n * (k + 2) <= n_seeds]
    alarms, flagged = 0, {}
    for idx in chunks:
        regs = [c.metric for c in compare_distributions(_restrict(pool, idx), base) if c.kind == "regression"]
        alarms += bool(regs)
        for m in regs:
            flagged[m] = flagged.get(m, 0) + 1
    return {"n": n, "reruns": len(chunks), "false_alarms": alarms,
            "false_alarm_rate": alarms / max(len(chunks), 1), "metrics_flagged": flagged,
            "metrics_judged": len(base["metrics"])}


def particles(pool_path: Path, pool: dict, fractions: list[float], out_dir: Path) -> dict:
    """Condensation with fewer particles on walk_one's first 10 pool seeds, judged for N = 5 and 10."""
    import yaml

    import rimproc
    from rimproc.executor import Executor
    from simbench.bench import run_bench
    from simbench.bench.baseline import compare_distributions, make_baseline
    from simbench.bench.suite import load_suite

    entry = load_suite(pool_path.parent / "suite.yaml" if (pool_path.parent / "suite.yaml").is_file()
                       else ROOT / "scenes" / "suite_verdict.yaml").entry("walk_one")
    suite = out_dir / "suite.yaml"
    out_dir.mkdir(parents=True, exist_ok=True)
    suite.write_text(yaml.safe_dump({"name": "particles", "scenes": [
        {"name": "walk_one", "scene": str(entry.scene), "seed": entry.seed, "frames": entry.frames,
         "seeds": 10, "stages": ["tracking"], "methods": ["condensation"]}]}))
    original = rimproc.TrackParams
    rows = {}
    try:
        for frac in fractions:
            count = int(round(original().particles * (1.0 - frac)))
            rimproc.TrackParams = lambda *a, _n=count, **k: original(*a, **{"particles": _n, **k})
            run = run_bench(suite, out_dir / f"f{frac:g}", executor=Executor("serial"), report=False)
            rows[f"{frac:g}"] = {"particles": count}
            for n in (5, 10):
                base = make_baseline(_restrict(pool, list(range(n))))
                base["metrics"] = {k: v for k, v in base["metrics"].items() if ".condensation." in k}
                comps = compare_distributions(_restrict(run.results, list(range(n))), base)
                rows[f"{frac:g}"][f"N={n}"] = {c.metric.split(".")[-1]: [c.kind, None if c.test is None else
                                                                         round(c.test.p_value, 4), c.value,
                                                                         c.baseline]
                                               for c in comps}
    finally:
        rimproc.TrackParams = original
    return {"particles": rows}


def _scaled(cal, fpn_scale: float = 1.0, cyclic_scale: float = 1.0):
    """The calibration with its FPN map and cyclic correction scaled (both enter the correction linearly)."""
    from rimproc import Calibration

    d = cal.distance
    p = copy.deepcopy(d.cyclic.params)
    keys = {"lut": ("values_m",), "bspline": ("coefficients_m",),
            "harmonic": ("offset_m", "slope", "cos_m", "sin_m")}[d.cyclic.kind]
    for k in keys:
        p[k] = [cyclic_scale * float(v) for v in p[k]] if isinstance(p[k], (list, tuple)) or \
            hasattr(p[k], "shape") else cyclic_scale * float(p[k])
    model = dataclasses.replace(d, fpn_m=d.fpn_m * fpn_scale, cyclic=dataclasses.replace(d.cyclic, params=p))
    section, arrays = model.to_section()
    secs = dict(cal.sections, distance={**cal.sections["distance"], **section})
    return Calibration.from_sections(secs, arrays)


def distance(seeds: list[int], cal_dir: Path, fpn: list[float], cyclic: list[float]) -> dict:
    from rimproc import Calibration, calibrate_distance, score_distance
    from simbench.bench.cache import code_version, default_cache_dir, render_cached
    from simbench.bench.stages import true_camera
    from simbench.bench.baseline import compare_distributions, make_baseline
    from simbench.bench.stats import distribution

    version = code_version()

    def rec(name: str, seed: int) -> str:
        return render_cached(ROOT / "scenes" / f"{name}_sr3000.yaml", seed, None, default_cache_dir(),
                             version=version)["path"]

    cal_dir.mkdir(parents=True, exist_ok=True)
    cals, holdouts = {}, {}
    for s in seeds:
        path = cal_dir / f"cal_{s}_{s + 100}.yaml"
        if not path.is_file():
            tl = rec("trackline", s)
            calibrate_distance(tl, wall=rec("wall", s + 100), camera=true_camera(tl)).calibration.write(path)
        cals[s], holdouts[s] = Calibration.read(path), rec("trackline", s + 1000)
    metrics = ("rms_corrected_m", "max_abs_corrected_m", "fpn_residual_rms_m")
    variants = {"unchanged": (1.0, 1.0), **{f"fpn x{1 - a:g}": (1 - a, 1.0) for a in fpn},
                **{f"cyclic x{1 + e:g}": (1.0, 1 + e) for e in cyclic}}
    scores = {}
    for name, (fs, cs) in variants.items():
        scores[name] = {s: score_distance(holdouts[s], _scaled(cals[s], fs, cs)) for s in seeds}

    def doc(name: str, sub: list[int]) -> dict:
        return {"suite": "distance", "scenes": {}, "distributions": {
            f"trackline_sr3000.distance.{m}": distribution([scores[name][s][m] for s in sub], sub, "lower")
            for m in metrics}}

    out = {"seeds": seeds, "medians_mm": {name: {m: 1e3 * sorted(scores[name][s][m] for s in seeds)[len(seeds) // 2]
                                                 for m in metrics} for name in variants}, "verdicts": {}}
    for n in (5, 10):
        sub = seeds[:n]
        if len(sub) < n:
            continue
        base = make_baseline(doc("unchanged", sub))
        for name in variants:
            comps = compare_distributions(doc(name, sub), base)
            out["verdicts"].setdefault(name, {})[f"N={n}"] = {
                c.metric.split(".")[-1]: [c.kind, None if c.test is None else round(c.test.p_value, 4)]
                for c in comps}
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="part", required=True)
    fa = sub.add_parser("false-alarms")
    fa.add_argument("pool", type=Path)
    fa.add_argument("--n", type=int, nargs="+", default=[5, 10])
    fa.add_argument("--reruns", type=int, default=20)
    pa = sub.add_parser("particles")
    pa.add_argument("pool", type=Path)
    pa.add_argument("--fractions", type=float, nargs="+", default=[0.1, 0.5, 0.9])
    pa.add_argument("-o", "--output", type=Path, default=Path("out/verdict_particles"))
    da = sub.add_parser("distance")
    da.add_argument("--pairs", default="101-110")
    da.add_argument("--calibrations", type=Path, default=Path("out/verdict_calibrations"))
    da.add_argument("--fpn", type=float, nargs="+", default=[0.05, 0.1, 0.2, 1.0])
    da.add_argument("--cyclic", type=float, nargs="+", default=[0.01, 0.02, 0.05])
    args = p.parse_args(argv)
    if args.part == "false-alarms":
        pool = json.loads(args.pool.read_text())
        res = {"false_alarms": [false_alarms(pool, n, args.reruns) for n in args.n]}
    elif args.part == "particles":
        res = particles(args.pool, json.loads(args.pool.read_text()), args.fractions, args.output)
    else:
        a, _, b = args.pairs.partition("-")
        res = distance(list(range(int(a), int(b or a) + 1)), args.calibrations, args.fpn, args.cyclic)
    json.dump(res, sys.stdout, indent=1, default=float)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
