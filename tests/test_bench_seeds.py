"""Seeds as an axis of the bench: runs at N seeds, distributions in results.json, the tested verdict, --compare."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from rimproc.errors import InputError
from rimproc.executor import Executor
from simbench import bench
from simbench.bench.baseline import compare_distributions, compare_results, make_baseline
from simbench.bench.stats import VERDICT_LEVEL, distribution, worse_test
from simbench.cli import main as simbench_main
from simbench.renderers import register_renderer

from tests.support import wall_renderer as synth

register_renderer("wall", synth.render)
SERIAL = Executor("serial")


def _suite(tmp_path, scenes, **top):
    path = tmp_path / "suite.yaml"
    path.write_text(yaml.safe_dump({"name": "tiny", "renderer": "wall", "frames": 4, "scenes": scenes, **top},
                                   sort_keys=False))
    return path


def test_a_suite_runs_each_scene_at_its_seeds(tmp_path):
    synth.write_scene(tmp_path / "wall.yaml", distance_m=2.0, width=16, height=12, frames=6, noise_dn=25)
    path = _suite(tmp_path, [{"name": "near", "scene": "wall.yaml", "seed": 0, "seeds": 3, "stages": ["decode"]}])
    run = bench.run_bench(path, tmp_path / "o", executor=SERIAL, cache_dir=tmp_path / "c", report=False)
    near = run.results["scenes"]["near"]
    assert near["seeds"] == [0, 1, 2] and set(near["runs"]) == {"0", "1", "2"}
    assert set(near["stages"]) == {"decode", "decode@1", "decode@2"}
    assert near["decode"] == near["runs"]["0"]["decode"]
    d = run.results["distributions"]["near.decode.rms_error_m"]
    vals = [near["runs"][s]["decode"]["rms_error_m"] for s in ("0", "1", "2")]
    assert d["values"] == vals and d["seeds"] == [0, 1, 2] and d["n"] == 3
    assert d["median"] == pytest.approx(np.median(vals)) and d["worst"] == max(vals)
    assert d["ci95_median"][0] <= d["median"] <= d["ci95_median"][1]
    assert len(set(vals)) == 3  # other noise draws
    # the baseline stores the distribution; the same run against it passes (paired, no difference)
    base = make_baseline(run.results)
    assert base["metrics"]["near.decode.rms_error_m"]["values"] == vals
    assert [c.kind for c in compare_distributions(run.results, base)] == ["same"] * len(base["metrics"])


def test_seeds_override_offset_and_pairing_of_walls_and_calibrations(tmp_path):
    for name in ("wall", "tl", "people"):
        synth.write_scene(tmp_path / f"{name}.yaml")
    suite = bench.load_suite(_suite(tmp_path, [
        {"name": "wall", "scene": "wall.yaml", "seed": 2},
        {"name": "tl", "scene": "tl.yaml", "seed": 3, "stages": ["distance"], "wall": "wall"},
        {"name": "people", "scene": "people.yaml", "stages": ["tracking"], "methods": ["threshold"],
         "calibration_from": "tl"}], seeds=2))
    tasks = bench.build_graph(suite, tmp_path / "o", tmp_path / "c", "v")
    assert dict(tasks["stage/tl/distance#1"].args[0].roles) == {"rec": "render/tl/4", "holdout": "render/tl/1004",
                                                                "wall": "render/wall/3"}
    assert tasks["stage/people/tracking/threshold#1"].deps == ("render/people/1", "stage/tl/distance#1")
    tasks = bench.build_graph(suite, tmp_path / "o", tmp_path / "c", "v", seeds=3, seed_offset=10)
    assert {k for k in tasks if k.startswith("render/wall/")} == {"render/wall/12", "render/wall/13", "render/wall/14"}
    assert "stage/tl/distance#2" in tasks and "stage/tl/distance#3" not in tasks


def test_overlapping_seeds_and_held_out_seeds_are_refused(tmp_path):
    synth.write_scene(tmp_path / "wall.yaml")
    with pytest.raises(InputError, match="overlap"):
        bench.load_suite(_suite(tmp_path, [{"scene": "wall.yaml", "seed": 0, "holdout_seed": 3, "seeds": 5}]))
    with pytest.raises(InputError, match="seeds must be >= 1"):
        bench.load_suite(_suite(tmp_path, [{"scene": "wall.yaml"}], seeds=0))


def test_the_one_sided_tests():
    rng = np.random.default_rng(1)
    base = 1.0 + 0.1 * rng.standard_normal(10)
    seeds = list(range(10))
    # unpaired (other seeds): a shift of 0.5 beyond a tolerance of 0.2 is found, one of 0.1 is not
    worse = 1.5 + 0.1 * rng.standard_normal(10)
    t = worse_test(worse, base, 0.2, "lower")
    assert t.test == "Mann-Whitney U" and t.significant and t.p_value < 1e-3
    assert not worse_test(1.1 + 0.1 * rng.standard_normal(10), base, 0.2, "lower").significant
    # paired by seed: the same noise on both sides, a shift of 0.25 beyond 0.2 is found at 10 seeds
    t = worse_test(base + 0.25 + 0.001 * np.arange(10), base, 0.2, "lower", seeds, seeds)
    assert t.test == "Wilcoxon W" and t.p_value == pytest.approx(1 / 1024) and t.significant
    # higher is better: lower values are worse
    assert worse_test(base - 0.5, base, 0.2, "higher").significant
    assert not worse_test(base + 0.5, base, 0.2, "higher").significant
    assert worse_test([1.0], base, 0.2, "lower") is None  # one value: no test
    d = distribution([3.0, 1.0, 2.0, float("nan")], [5, 6, 7, 8], "higher")
    assert d["values"] == [3.0, 1.0, 2.0] and d["seeds"] == [5, 6, 7] and d["worst"] == 1.0 and d["median"] == 2.0


def _results(values: dict[str, list[float]], seeds) -> dict:
    return {"suite": "s", "scenes": {"s": {}},
            "distributions": {k: distribution(v, seeds, "higher" if k.endswith("mota") else "lower")
                              for k, v in values.items()}}


def test_compare_prints_regressions_and_improvements_with_their_statistics(tmp_path, capsys):
    rng = np.random.default_rng(2)
    noise = lambda: 0.002 * rng.standard_normal(8)  # noqa: E731
    a = _results({"s.distance.rms_corrected_m": 0.001 + np.abs(noise()),
                  "s.tracking.threshold.mota": 0.8 + noise(),
                  "s.decode.precision_m": 0.007 + noise()}, range(8))
    b = _results({"s.distance.rms_corrected_m": 0.010 + np.abs(noise()),   # 9 mm worse: beyond 2 mm
                  "s.tracking.threshold.mota": 0.9 + noise(),               # better
                  "s.decode.precision_m": 0.007 + noise()}, range(100, 108))
    kinds = {c.metric: c.kind for c in compare_results(b, a)}
    assert kinds == {"s.distance.rms_corrected_m": "regression", "s.tracking.threshold.mota": "improvement",
                     "s.decode.precision_m": "same"}
    pa, pb = tmp_path / "a.json", tmp_path / "b.json"
    pa.write_text(json.dumps(a))
    pb.write_text(json.dumps(b))
    assert simbench_main(["bench", "--compare", str(pa), str(pb)]) == 1
    out = capsys.readouterr().out
    reg = [ln for ln in out.splitlines() if ln.startswith("REGRESSION")]
    imp = [ln for ln in out.splitlines() if ln.startswith("IMPROVEMENT")]
    assert len(reg) == 1 and "s.distance.rms_corrected_m" in reg[0] and "Mann-Whitney U" in reg[0] and "p = " in reg[0]
    assert len(imp) == 1 and "mota" in imp[0] and f"level {VERDICT_LEVEL:g}" in out
    assert simbench_main(["bench", "--compare", str(pb), str(pa)]) == 1  # the other way round
    out = capsys.readouterr().out
    assert "IMPROVEMENT s.distance.rms_corrected_m" in out and "REGRESSION s.tracking.threshold.mota" in out
    pa.write_text("{")
    assert simbench_main(["bench", "--compare", str(pa), str(pb)]) == 2
