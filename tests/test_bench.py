"""The bench on tiny suites: suite validation, cache, results.json keys, baseline verdict, executors."""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from rimproc.errors import InputError
from rimproc.executor import Executor
from rimproc.io import RecordingWriter
from rimproc.model import Intrinsics, SensorInfo
from simbench import bench
from simbench.bench import cache as bench_cache
from simbench.cli import main as simbench_main
from simbench.renderers import get_renderer, register_renderer

from tests.support import wall_renderer as synth

RENDERER = "wall"
register_renderer(RENDERER, synth.render)  # the analytic wall, registered in this process
SERIAL = Executor("serial")
DECODE_KEYS = {"rms_error_m", "mean_error_m", "median_abs_error_m", "valid_fraction", "wrapped_fraction",
               "precision_m", "num_frames"}


def _write_suite(tmp_path: Path, scenes: list[dict], **top) -> Path:
    doc = {"name": "tiny", "renderer": RENDERER, "frames": 4, "scenes": scenes, **top}
    path = tmp_path / "suite.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.fixture
def tiny(tmp_path):
    synth.write_scene(tmp_path / "wall.yaml", distance_m=2.0, width=16, height=12, frames=6, noise_dn=25)
    synth.write_scene(tmp_path / "far.yaml", distance_m=5.5, width=16, height=12, frames=6, amplitude_dn=800)
    return _write_suite(tmp_path, [
        {"name": "near", "scene": "wall.yaml", "seed": 0, "stages": ["decode"]},
        {"name": "far", "scene": "far.yaml", "seed": 3, "stages": ["decode"]},
    ])


@pytest.fixture
def with_failing_stage(tmp_path):
    """``far`` also asks for a distance calibration, which a single wall (no reference distances) cannot give."""
    synth.write_scene(tmp_path / "wall.yaml", distance_m=2.0, width=16, height=12, frames=6, noise_dn=25)
    synth.write_scene(tmp_path / "far.yaml", distance_m=5.5, width=16, height=12, frames=6, amplitude_dn=800)
    return _write_suite(tmp_path, [
        {"name": "near", "scene": "wall.yaml", "seed": 0, "stages": ["decode"]},
        {"name": "far", "scene": "far.yaml", "seed": 3, "stages": ["decode", "distance"]},
    ])


def _without_timing(results: dict) -> dict:
    r = copy.deepcopy(results)
    for e in r["scenes"].values():
        e.pop("timing", None)
        e.pop("timing_steps", None)
    return r


# -- suites ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("scenes, top, needle", [
    ([{"scene": "wall.yaml", "stages": ["decod"]}], {}, "unknown stage 'decod'"),
    ([{"scene": "wall.yaml", "colour": 1}], {}, "unknown key(s) ['colour']"),
    ([{"scene": "nope.yaml"}], {}, "does not exist"),
    ([{"scene": "wall.yaml"}, {"scene": "wall.yaml"}], {}, "duplicate scene name(s) ['wall']"),
    ([{"scene": "wall.yaml", "frames": 0}], {}, "frames must be >= 1"),
    ([{"scene": "wall.yaml", "seed": "one"}], {}, "seed must be an integer"),
    ([{"scene": "wall.yaml", "stages": ["distance"], "wall": "other"}], {}, "wall names unknown scene 'other'"),
    ([{"scene": "wall.yaml", "methods": ["kalman"]}], {}, "methods must be a list"),
    ([{"scene": "wall.yaml", "recording": "wall.yaml"}], {}, "exactly one of 'scene' or 'recording'"),
    ([{"scene": "wall.yaml", "seed": 4, "holdout_seed": 4}], {}, "holdout_seed must differ"),
    ([], {}, "non-empty list"),
    ([{"scene": "wall.yaml"}], {"colour": 2}, "unknown key(s) ['colour']"),
    ([{"scene": "wall.yaml"}], {"renderer": "no_such_renderer"}, "'no_such_renderer' is not a registered renderer"),
])
def test_bad_suites_are_refused_in_one_line(tmp_path, scenes, top, needle):
    synth.write_scene(tmp_path / "wall.yaml")
    path = _write_suite(tmp_path, scenes, **top)
    with pytest.raises(InputError) as exc:
        bench.load_suite(path)
    msg = str(exc.value)
    assert needle in msg and msg.startswith(str(path)) and "\n" not in msg


def test_suite_not_yaml(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("scenes: [a, : b")
    with pytest.raises(InputError, match="not valid YAML"):
        bench.load_suite(path)


def test_suite_defaults(tmp_path):
    synth.write_scene(tmp_path / "wall.yaml")
    synth.write_scene(tmp_path / "far.yaml")
    path = _write_suite(tmp_path, [{"name": "near", "scene": "wall.yaml"},
                                   {"name": "far", "scene": "far.yaml", "seed": 3, "stages": ["decode", "distance"]}])
    suite = bench.load_suite(path)
    near, far = suite.scenes
    assert near.frames == 4 and near.holdout_seed == bench.HOLDOUT_SEED_OFFSET and near.stages == ("decode",)
    assert far.methods == bench.TRACKING_METHODS and far.needs_holdout and not near.needs_holdout
    assert far.scene == (tmp_path / "far.yaml").resolve() and suite.renderer == RENDERER
    path.write_text(path.read_text().replace("renderer: wall\n", ""))
    assert bench.load_suite(path).renderer == "simbench"  # the default renderer


def test_renderer_registry():
    assert get_renderer(RENDERER) is synth.render and get_renderer() is get_renderer("simbench")
    with pytest.raises(KeyError):
        get_renderer("no_such_renderer")
    with pytest.raises(TypeError):
        register_renderer("broken", "tests.support.wall_renderer:render")  # a function, not a name of one


# -- graph and cache -------------------------------------------------------------------------------
def test_graph_renders_what_the_stages_read(tmp_path):
    for name in ("wall", "tl", "people"):
        synth.write_scene(tmp_path / f"{name}.yaml")
    suite = bench.load_suite(_write_suite(tmp_path, [
        {"name": "wall", "scene": "wall.yaml", "seed": 2},
        {"name": "tl", "scene": "tl.yaml", "seed": 3, "stages": ["decode", "distance"], "wall": "wall"},
        {"name": "people", "scene": "people.yaml", "stages": ["tracking"], "calibration_from": "tl"}]))
    tasks = bench.build_graph(suite, tmp_path / "o", tmp_path / "c", "v")
    assert set(tasks) == {"render/wall/2", "render/tl/3", "render/tl/1003", "render/people/0", "stage/wall/decode",
                          "stage/tl/decode", "stage/tl/distance", "stage/people/tracking/condensation",
                          "stage/people/tracking/threshold"}
    assert tasks["stage/tl/distance"].deps == ("render/tl/3", "render/tl/1003", "render/wall/2")
    assert dict(tasks["stage/tl/distance"].args[0].roles) == {"rec": "render/tl/3", "holdout": "render/tl/1003",
                                                              "wall": "render/wall/2"}
    threshold = tasks["stage/people/tracking/threshold"]
    assert threshold.args[0].method == "threshold" and threshold.deps == ("render/people/0", "stage/tl/distance")
    assert tasks["render/tl/3"].args[0].render is synth.render  # the function itself goes to the workers
    # the long poles first: distance before tracking before decode
    assert tasks["stage/tl/distance"].priority < threshold.priority < tasks["stage/tl/decode"].priority


def test_cache_key_depends_on_content_seed_frames_and_code(tmp_path):
    a = synth.write_scene(tmp_path / "a.yaml", distance_m=2.0)
    k = bench.cache_key(a, 0, 4, "v1")
    assert k == bench.cache_key(a, 0, 4, "v1")
    assert len({k, bench.cache_key(a, 1, 4, "v1"), bench.cache_key(a, 0, 5, "v1"),
                bench.cache_key(a, 0, 4, "v2"), bench.cache_key(a, 0, None, "v1")}) == 5
    b = synth.write_scene(tmp_path / "b.yaml", distance_m=2.0)  # same content, other name: same key
    assert bench.cache_key(b, 0, 4, "v1") == k
    synth.write_scene(a, distance_m=2.5)
    assert bench.cache_key(a, 0, 4, "v1") != k


def test_code_version_ignores_the_bench_modules(monkeypatch):
    import simbench

    v = bench.code_version()
    assert v.startswith(simbench.__version__ + "+") and v == bench.code_version()
    monkeypatch.setattr(bench_cache, "_NOT_RENDER_CODE", set())  # hashing the bench's own modules changes it
    assert bench.code_version() != v


def test_second_run_reuses_the_cache_and_gives_the_same_results(tiny, tmp_path):
    first = bench.run_bench(tiny, tmp_path / "o1", executor=SERIAL, cache_dir=tmp_path / "c", report=False)
    assert not any(r["cached"] for r in first.run_info["renders"].values())
    second = bench.run_bench(tiny, tmp_path / "o2", executor=SERIAL, cache_dir=tmp_path / "c", report=False)
    assert all(r["cached"] for r in second.run_info["renders"].values())
    assert _without_timing(first.results) == _without_timing(second.results)


# -- results ---------------------------------------------------------------------------------------
def test_results_have_the_keys_and_a_failed_stage_its_reason(with_failing_stage, tmp_path):
    run = bench.run_bench(with_failing_stage, tmp_path / "out", executor=SERIAL, cache_dir=tmp_path / "c")
    doc = json.loads((tmp_path / "out" / "results.json").read_text())
    assert doc == json.loads(json.dumps(bench.baseline._json_safe(run.results)))
    near, far = doc["scenes"]["near"], doc["scenes"]["far"]
    assert set(near) == {"scene", "seed", "frames", "stages", "timing", "recording", "decode", "timing_steps",
                         "seeds", "runs"}
    assert near["seeds"] == [0] and near["runs"] == {"0": {"decode": near["decode"]}}
    d = doc["distributions"]["near.decode.rms_error_m"]
    assert d["values"] == [near["decode"]["rms_error_m"]] and d["seeds"] == [0] and d["n"] == 1
    assert d["median"] == d["worst"] == d["ci95_median"][0] == d["ci95_median"][1] and d["better"] == "lower"
    assert set(near["decode"]) == DECODE_KEYS and near["decode"]["num_frames"] == 4
    assert {"render_s", "decode_s"} <= set(near["timing"]) and near["recording"] == {"status": "ok"}
    assert near["stages"]["decode"] == {"status": "ok", "artifacts": {"maps": "work/near/decode/decode_maps.npz"}}
    assert set(far["timing"]) == {"render_s", "render_holdout_s", "decode_s"}
    dist = far["stages"]["distance"]
    assert dist["status"] == "failed" and "\n" not in dist["reason"]
    assert "<far seed 3>" in dist["reason"] and str(tmp_path / "c") not in dist["reason"]  # no cache paths
    assert "distance" not in far
    assert run.run_info["failures"] == [f"far/distance: {dist['reason']}"] and run.regressions == []
    html = (tmp_path / "out" / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 5 and "failed" in html and "<script" not in html


def test_decode_scores_match_the_noise_model(tmp_path):
    # precision of a fronto-parallel wall: sigma_D = lambda/(4 pi) * sigma / (sqrt(2) A)
    synth.write_scene(tmp_path / "w.yaml", distance_m=3.0, width=40, height=30, frames=12, amplitude_dn=1200,
                      noise_dn=30)
    suite = _write_suite(tmp_path, [{"scene": "w.yaml", "frames": 12}])
    run = bench.run_bench(suite, tmp_path / "o", executor=SERIAL, cache_dir=tmp_path / "c", report=False)
    sec = run.results["scenes"]["w"]["decode"]
    sigma = 299_792_458.0 / synth.MODULATION_HZ / (4 * np.pi) * 30 / (np.sqrt(2) * 1200)
    n = 40 * 30 * 12
    assert sec["rms_error_m"] == pytest.approx(sigma, rel=6 / np.sqrt(2 * n) + 0.01)
    # median over pixels of a 12-sample std: chi distribution median ~ sigma * (1 - 2/(9*11))^(3/2) ~ 0.97 sigma
    assert sec["precision_m"] == pytest.approx(0.97 * sigma, rel=0.05)
    assert sec["valid_fraction"] == 1.0


def test_a_stage_that_fails_fails_the_bench(tmp_path, capsys):
    sensor = SensorInfo("x", 8, 6, 20e6, 1e-3, 10.0, Intrinsics(10, 10, 3.5, 2.5))
    with RecordingWriter(tmp_path / "notruth.h5", sensor) as w:
        w.append(time_s=[0.0, 0.1], frames={"raw": np.full((2, 4, 6, 8), 1000, np.uint16)})
    suite = _write_suite(tmp_path, [{"name": "real", "recording": "notruth.h5", "stages": ["decode"]}])
    code = simbench_main(["bench", str(suite), "-o", str(tmp_path / "o"), "--jobs", "0", "--quiet",
                          "--cache-dir", str(tmp_path / "c"), "--no-report"])
    out = capsys.readouterr().out
    assert code == 1
    assert "FAILED stage real/decode" in out and "no /truth/range_m" in out


# -- baseline --------------------------------------------------------------------------------------
def _bench_cli(suite, out, *extra):
    return simbench_main(["bench", str(suite), "-o", str(out), "--jobs", "0", "--quiet",
                          "--cache-dir", str(out.parent / "cache"), *extra])


def test_baseline_update_pass_and_regression(tiny, tmp_path, capsys):
    base = tmp_path / "baseline.json"
    assert _bench_cli(tiny, tmp_path / "o1", "--baseline", str(base), "--update-baseline", "--no-report") == 0
    doc = json.loads(base.read_text())
    m = doc["metrics"]["near.decode.rms_error_m"]
    assert m["better"] == "lower" and m["tolerance"] >= 0.002 and doc["suite"] == "tiny"
    assert doc["metrics"]["far.decode.valid_fraction"]["better"] == "higher"
    capsys.readouterr()

    assert _bench_cli(tiny, tmp_path / "o2", "--baseline", str(base), "--no-report") == 0
    assert "verdict: PASS" in capsys.readouterr().out

    worse = copy.deepcopy(doc)  # a baseline better than these results by more than its tolerance
    assert m["values"] == [m["value"]] and m["seeds"] == [0] and doc["format"] == 2  # one seed
    worse["metrics"]["near.decode.rms_error_m"]["values"] = [m["value"] - 1.5 * m["tolerance"]]
    vf = worse["metrics"]["far.decode.valid_fraction"]
    vf["values"], vf["tolerance"] = [1.5], 0.1
    worse["metrics"]["far.distance.rms_corrected_m"] = {"value": 0.001, "tolerance": 0.001, "better": "lower"}
    bad = tmp_path / "worse.json"
    bad.write_text(json.dumps(worse))
    assert _bench_cli(tiny, tmp_path / "o3", "--baseline", str(bad)) == 1
    out = capsys.readouterr().out
    regs = [ln for ln in out.splitlines() if ln.startswith("REGRESSION")]
    assert len(regs) == 3
    assert any("near.decode.rms_error_m" in r and "lower is better" in r for r in regs)
    assert any("far.decode.valid_fraction" in r for r in regs)
    assert any("far.distance.rms_corrected_m: missing" in r for r in regs)
    html = (tmp_path / "o3" / "report.html").read_text()
    assert "FAIL" in html and "near.decode.rms_error_m" in html

    # within tolerance: a baseline slightly better than the results still passes
    ok = copy.deepcopy(doc)
    ok["metrics"]["near.decode.rms_error_m"]["values"] = [m["value"] - 0.5 * m["tolerance"]]
    base.write_text(json.dumps(ok))
    assert _bench_cli(tiny, tmp_path / "o4", "--baseline", str(base), "--no-report") == 0

    # --update-baseline keeps the tolerance of known metrics and takes the new value
    assert _bench_cli(tiny, tmp_path / "o5", "--baseline", str(base), "--update-baseline", "--no-report") == 0
    new = json.loads(base.read_text())
    assert new["metrics"]["near.decode.rms_error_m"]["value"] == pytest.approx(m["value"])


def test_compare_baseline_directions():
    results = {"scenes": {"s": {"tracking": {"threshold": {"mota": 0.70, "id_switches": 3}},
                                "geometry": {"fx": {"est": 150.4, "std": 0.1, "true": 150.0}}}}}
    flat = bench.flatten_metrics(results)
    assert flat == {"s.tracking.threshold.mota": 0.70, "s.tracking.threshold.id_switches": 3.0,
                    "s.geometry.fx_abs_error": pytest.approx(0.4)}
    base = {"metrics": {"s.tracking.threshold.mota": {"value": 0.75, "tolerance": 0.02, "better": "higher"},
                        "s.tracking.threshold.id_switches": {"value": 3, "tolerance": 0, "better": "lower"},
                        "s.geometry.fx_abs_error": {"value": 0.2, "tolerance": 0.3, "better": "lower"}}}
    regs = bench.compare_baseline(results, base)
    assert [r.metric for r in regs] == ["s.tracking.threshold.mota"]
    base["metrics"]["s.tracking.threshold.mota"]["value"] = 0.60  # results better than the baseline: fine
    assert bench.compare_baseline(results, base) == []


@pytest.mark.parametrize("text, needle", [
    ("[1, 2]", "'metrics' mapping"),
    ('{"metrics": {"a.b.c": {"value": 1, "tolerance": -1, "better": "lower"}}}', "tolerance"),
    ('{"metrics": {"a.b.c": {"value": 1, "tolerance": 1, "better": "up"}}}', "better"),
    ("{", "not valid JSON"),
])
def test_bad_baselines_are_refused(tmp_path, text, needle):
    p = tmp_path / "b.json"
    p.write_text(text)
    with pytest.raises(InputError, match=needle):
        bench.load_baseline(p)


# -- executors -------------------------------------------------------------------------------------
def test_local_processes_and_a_dask_cluster_agree(tiny, tmp_path, monkeypatch):
    # worker processes must import the synthetic renderer: put the repository root on their path
    monkeypatch.setenv("PYTHONPATH", str(Path(synth.__file__).parents[2]) + ":" + ":".join(sys.path))
    procs = bench.run_bench(tiny, tmp_path / "p", executor=Executor("processes", 2), cache_dir=tmp_path / "cp",
                            report=False)
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=40) as cluster:  # a running cluster, reached by its address (--scheduler)
        dask = bench.run_bench(tiny, tmp_path / "d", executor=Executor("dask", scheduler=cluster.scheduler_address),
                               cache_dir=tmp_path / "cd", report=False)
    assert not any(r["cached"] for r in procs.run_info["renders"].values())
    assert not any(r["cached"] for r in dask.run_info["renders"].values())
    a = json.loads((tmp_path / "p" / "results.json").read_text())
    b = json.loads((tmp_path / "d" / "results.json").read_text())
    assert _without_timing(a) == _without_timing(b)
    assert a["scenes"]["near"]["decode"]["rms_error_m"] > 0


# -- stages ----------------------------------------------------------------------------------------
def test_decode_error_is_taken_modulo_the_unambiguous_range(tmp_path):
    # a wall at 9 m (beyond c / (2 f_mod) = 7.49 m) decodes to 9 - 7.49 m: wrapped, not 7.49 m wrong
    synth.write_scene(tmp_path / "far.yaml", distance_m=9.0, width=10, height=8, frames=4, noise_dn=20)
    suite = _write_suite(tmp_path, [{"scene": "far.yaml"}])
    sec = bench.run_bench(suite, tmp_path / "o", executor=SERIAL, cache_dir=tmp_path / "c",
                          report=False).results["scenes"]["far"]["decode"]
    sigma = 299_792_458.0 / synth.MODULATION_HZ / (4 * np.pi) * 20 / (np.sqrt(2) * 2000)
    assert sec["wrapped_fraction"] == 1.0
    assert sec["rms_error_m"] < 2 * sigma


def test_code_version_follows_the_rimproc_modules_the_renderer_imports(tmp_path, monkeypatch):
    import shutil

    import rimproc
    import simbench

    # a copy of both packages: edit a rimproc module the renderer uses, then one it does not
    for pkg in (simbench, rimproc):
        shutil.copytree(Path(pkg.__file__).parent, tmp_path / pkg.__name__,
                        ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(simbench, "__file__", str(tmp_path / "simbench" / "__init__.py"))
    monkeypatch.setattr(rimproc, "__file__", str(tmp_path / "rimproc" / "__init__.py"))
    v0 = bench.code_version()
    (tmp_path / "rimproc" / "cli.py").write_text("x = 1\n")  # imported by simbench.cli
    v1 = bench.code_version()
    (tmp_path / "rimproc" / "unrelated_stage.py").write_text("x = 2\n")  # imported by nothing in simbench
    assert v1 != v0 and bench.code_version() == v1


def test_a_recording_entry_with_a_calibration_stage_is_scored_on_itself(tmp_path):
    sensor = SensorInfo("x", 8, 6, 20e6, 1e-3, 10.0, Intrinsics(10, 10, 3.5, 2.5))
    with RecordingWriter(tmp_path / "real.h5", sensor) as w:
        w.append(time_s=[0.0, 0.1], frames={"raw": np.full((2, 4, 6, 8), 1000, np.uint16)})
    suite = bench.load_suite(_write_suite(tmp_path, [{"name": "real", "recording": "real.h5",
                                                      "stages": ["warmup"]}]))
    tasks = bench.build_graph(suite, tmp_path / "o", tmp_path / "c", "v")
    assert set(tasks["stage/real/warmup"].deps) == {"render/real/0"}  # the recording is also the held-out one


def test_a_failed_bench_leaves_no_report_folder_and_keeps_an_old_one(tiny, tmp_path, monkeypatch):
    import simbench.bench.report as report

    out = tmp_path / "out"

    def broken(*args, **kwargs):
        raise RuntimeError("the report failed")

    monkeypatch.setattr(report, "write_report", broken)
    with pytest.raises(RuntimeError):
        bench.run_bench(tiny, out, executor=SERIAL, cache_dir=tmp_path / "c")
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".out.")]
    first = bench.run_bench(tiny, out, executor=SERIAL, cache_dir=tmp_path / "c", report=False)
    assert first.results_path == out / "results.json" and first.results_path.is_file()
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file() and p.name != "run.json"}
    with pytest.raises(RuntimeError):
        bench.run_bench(tiny, out, executor=SERIAL, cache_dir=tmp_path / "c")
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file() and p.name != "run.json"}
    assert after == before                                              # the earlier report, whole
