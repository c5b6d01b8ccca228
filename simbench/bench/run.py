"""A bench run: the suite's task graph, run on the shared executor, collected into ``results.json``.

:func:`build_graph` turns a suite into tasks of :mod:`rimproc.executor`
(``render/<scene>/<seed>``, then ``stage/<scene>/<stage>`` and
``stage/<scene>/tracking/<method>`` depending on the recordings and the
calibration they read); :func:`run_bench` runs them, writes
``results.json``, ``run.json`` and ``report.html`` and judges the results
against a baseline. ``results.json``::

    {"suite": NAME, "scenes": {SCENE: {
        "scene": FILE, "seed": S, "frames": N|null,
        "recording": {"status"},
        "stages": {"decode"|"distance"|"warmup"|"geometry"|"tracking/<method>": {"status", "reason"?, "artifacts"?}},
        "decode": {...}, "distance": {...}, "warmup": {...}, "geometry": {...},   (DESIGN keys)
        "tracking": {"condensation": {...}, "threshold": {...}},                  (DESIGN keys per method)
        "timing": {"render_s", "render_holdout_s", "<stage>_s", ...},
        "timing_steps": {STAGE: {"calibrate_distance_s", "score_s", ...}}}}}

Everything but ``timing`` and ``timing_steps`` is the same for every executor
and cache state.
"""

from __future__ import annotations

import copy
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from rimproc.errors import InputError, input_error
from rimproc.executor import Executor, Task, run_tasks
from simbench.bench.baseline import (Regression, compare_baseline, flatten_metrics, load_baseline, make_baseline,
                                     write_json)
from simbench.bench.cache import code_version, default_cache_dir, render_cached
from simbench.bench.stages import STAGE_FUNCTIONS, StageFailure
from simbench.bench.suite import SceneEntry, Suite, load_suite

__all__ = ["RenderJob", "StageJob", "build_graph", "run_graph", "run_render", "run_stage", "assemble_results",
           "run_bench", "BenchRun"]

#: Scheduling order of stages, longest first, so the long poles start early (renders inherit it).
STAGE_PRIORITY = {"distance": 0, "geometry": 1, "tracking": 2, "warmup": 3, "decode": 4}


@dataclass(frozen=True)
class RenderJob:
    """A recording a stage reads: rendered through the cache, or an existing file (``recording``)."""

    scene: str | None
    recording: str | None
    seed: int
    frames: int | None
    cache_dir: str
    renderer: str
    render: Callable[..., None] | None
    version: str


@dataclass(frozen=True)
class StageJob:
    """One stage of one scene; ``roles`` name the stage's inputs as ``(argument, task key)`` pairs."""

    scene: str
    stage: str
    workdir: str
    roles: tuple[tuple[str, str], ...]
    method: str | None = None
    seed: int | None = None


def run_render(job: RenderJob) -> dict:
    """Render (or reuse) one recording: ``{"status": "ok", "path", "cached", "render_s"}`` or ``failed``."""
    if job.recording:
        return {"status": "ok", "path": job.recording, "cached": True, "render_s": 0.0}
    try:
        res = render_cached(Path(job.scene), job.seed, job.frames, Path(job.cache_dir), job.renderer, job.version,
                            job.render)
    except (StageFailure, InputError) as exc:
        return {"status": "failed", "reason": str(exc)}
    return {"status": "ok", **res}


def run_stage(job: StageJob, *inputs: dict) -> dict:
    """Run one stage on the results of the tasks it reads (in the order of ``job.roles``).

    Returns
    -------
    dict
        ``{"status": "ok", "sections", "timing", "artifacts"}`` or
        ``{"status": "failed", "reason"}``; never raises for a stage problem.
    """
    deps = dict(zip((key for _, key in job.roles), inputs))
    for _, key in job.roles:
        r = deps[key]
        if r["status"] != "ok":
            what = "recording" if key.startswith("render/") else "calibration"
            return {"status": "failed", "reason": f"{what} {key.split('/', 1)[1]}: {r.get('reason', r['status'])}"}
    kwargs: dict[str, Any] = {role: deps[key]["path"] if key.startswith("render/") else
                              deps[key]["artifacts"]["calibration"] for role, key in job.roles}
    if job.method is not None:
        kwargs["method"] = job.method
    workdir = Path(job.workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    try:
        res = STAGE_FUNCTIONS[job.stage](workdir=workdir, **kwargs)
    except (StageFailure, InputError) as exc:
        return {"status": "failed", "reason": _readable(str(exc), job, kwargs)}
    except Exception as exc:  # an internal failure of the stage fails it, not the whole bench
        text = str(exc).strip().splitlines()
        return {"status": "failed",
                "reason": _readable(f"internal error: {type(exc).__name__}: {text[0] if text else ''}", job, kwargs)}
    res["timing"]["stage_s"] = time.perf_counter() - t0
    return {"status": "ok", **res}


def _readable(reason: str, job: StageJob, kwargs: Mapping[str, Any]) -> str:
    """Name recordings by scene and seed, not by cache file, and work files relative to the bench output."""
    for role, key in job.roles:
        if key.startswith("render/") and kwargs.get(role):
            reason = reason.replace(str(kwargs[role]), f"<{key.split('/', 1)[1].replace('/', ' seed ')}>")
    return reason.replace(str(Path(job.workdir).parent.parent.parent) + os.sep, "")


def stage_key(scene: str, label: str, run: int = 0) -> str:
    """Task key of a stage: ``stage/<scene>/<label>`` for the first seed, ``...#<run>`` for the others."""
    return f"stage/{scene}/{label}" + (f"#{run}" if run else "")


def build_graph(suite: Suite, out_dir: Path, cache_dir: Path, version: str, seeds: int | None = None,
                seed_offset: int = 0) -> dict[str, Task]:
    """The suite's task graph: renders first, each stage after the recordings (and calibration) it reads.

    Keys: ``render/<scene>/<seed>``, ``stage/<scene>/<stage>`` (``.../tracking/<method>``), with
    ``#<k>`` appended for the k-th further seed of a scene. ``seeds`` overrides every entry's
    number of seeds, ``seed_offset`` shifts every seed. Run k of a stage reads run k of the wall
    and of the calibration it names (modulo their number of seeds). A stage that needs a
    calibration of another scene (``calibration_from``) depends on that scene's calibration
    stage. Each task's ``args[0]`` is its :class:`RenderJob` or :class:`StageJob`.
    """
    from simbench.renderers import get_renderer

    render_fn = get_renderer(suite.renderer)
    tasks: dict[str, Task] = {}

    def render_key(e: SceneEntry, seed: int) -> str:
        key = f"render/{e.name}/{seed}"
        if key not in tasks:
            job = RenderJob(str(e.scene) if e.scene else None, str(e.recording) if e.recording else None, seed,
                            e.frames, str(cache_dir), suite.renderer, render_fn, version)
            tasks[key] = Task(key, run_render, (job,), priority=len(STAGE_PRIORITY))
        return key

    def runs(e: SceneEntry) -> list[tuple[int, int]]:
        return e.seed_list(seeds, seed_offset)

    for e in suite.scenes:
        for run, (seed, holdout) in enumerate(runs(e)):
            for stage in e.stages:
                labels = [(f"tracking/{m}", m) for m in e.methods] if stage == "tracking" else [(stage, None)]
                for label, method in labels:
                    key = stage_key(e.name, label, run)
                    roles = {"rec": render_key(e, seed)}
                    if stage in ("distance", "warmup"):
                        # an existing recording has no other seed: it is scored on itself
                        roles["holdout"] = render_key(e, holdout) if e.scene else roles["rec"]
                    if stage == "distance" and e.wall:
                        w = suite.entry(e.wall)
                        wall_runs = runs(w)
                        roles["wall"] = render_key(w, wall_runs[run % len(wall_runs)][0])
                    if stage == "tracking" and e.calibration_from:
                        src = suite.entry(e.calibration_from)
                        cal_stage = next(s for s in ("distance", "warmup", "geometry") if s in src.stages)
                        roles["calibration"] = stage_key(src.name, cal_stage, run % len(runs(src)))
                    workdir = out_dir / "work" / e.name / (label.replace("/", "_") + (f"_seed{seed}" if run else ""))
                    job = StageJob(e.name, stage, str(workdir), tuple(roles.items()), method, seed)
                    tasks[key] = Task(key, run_stage, (job,), tuple(dict.fromkeys(roles.values())),
                                      STAGE_PRIORITY[stage])
    return tasks


def run_graph(tasks: Mapping[str, Task], executor: Executor | None = None,
              progress: Callable[[str, dict], None] | None = None) -> dict[str, dict]:
    """Run the graph on ``executor`` (default local processes); returns ``{task key: result}``."""
    def crashed(key: str, exc: BaseException) -> dict:
        text = str(exc).strip().splitlines()
        return {"status": "failed", "reason": f"worker failed: {type(exc).__name__}: {text[0] if text else ''}"}

    return run_tasks(tasks.values(), executor, progress, on_error=crashed)


def _merge(dst: dict, src: dict) -> None:
    for k, v in src.items():
        if isinstance(v, dict) and isinstance(dst.get(k), dict):
            _merge(dst[k], v)
        else:
            dst[k] = v


def _run_of(key: str) -> int:
    return int(key.rsplit("#", 1)[1]) if "#" in key else 0


def assemble_results(suite: Suite, tasks: Mapping[str, Task], done: Mapping[str, dict], out_dir: Path) -> dict:
    """``results.json`` content: per scene the DESIGN result sections, stage statuses and ``timing``.

    The sections at the scene's top level are those of its first seed;
    ``seeds`` lists every seed it ran at, ``runs`` holds the sections of each
    (``{str(seed): {SECTION: ...}}``), and the top-level ``distributions``
    each judged metric over the seeds (:func:`simbench.bench.stats.distribution`).
    Stage statuses of further seeds are listed as ``<stage>@<seed>``.
    Paths are relative to ``out_dir`` (cache paths are not recorded), so two
    runs of the same suite differ only in ``timing``.
    """
    scenes: dict[str, dict] = {}
    for e in suite.scenes:
        jobs = sorted(((_run_of(k), k, t.args[0]) for k, t in tasks.items()
                       if isinstance(t.args[0], StageJob) and t.args[0].scene == e.name), key=lambda r: r[0])
        first_seed = next((job.seed for _, _, job in jobs if job.seed is not None), e.seed)
        entry: dict = {"scene": _rel(e.scene or e.recording, suite.path.parent), "seed": first_seed,
                       "frames": e.frames, "stages": {}, "timing": {}}
        main = done.get(f"render/{e.name}/{first_seed}", {"status": "failed", "reason": "not rendered"})
        entry["recording"] = {"status": main["status"], **({"reason": main["reason"]} if "reason" in main else {})}
        if main["status"] == "ok":
            entry["timing"]["render_s"] = main["render_s"]
        hold = done.get(f"render/{e.name}/{e.holdout_seed + first_seed - e.seed}")
        if hold is not None and hold["status"] == "ok" and e.needs_holdout:
            entry["timing"]["render_holdout_s"] = hold["render_s"]
        runs: dict[str, dict] = {}
        for run, key, job in jobs:
            r = done[key]
            label = key.split("/", 2)[2].split("#")[0]
            shown = label if run == 0 else f"{label}@{job.seed}"
            entry["stages"][shown] = {"status": r["status"]}
            runs.setdefault(str(job.seed), {})
            if r["status"] != "ok":
                entry["stages"][shown]["reason"] = r["reason"]
                continue
            _merge(runs[str(job.seed)], copy.deepcopy(r["sections"]))
            steps = dict(r["timing"])
            entry["timing"][f"{shown.replace('/', '_').replace('@', '_seed')}_s"] = steps.pop("stage_s")
            entry.setdefault("timing_steps", {})[shown] = steps
            entry["stages"][shown]["artifacts"] = {k: _rel(v, out_dir) for k, v in r["artifacts"].items()}
            if run == 0:
                _merge(entry, r["sections"])
        entry["seeds"] = [int(s) for s in runs] or [first_seed]
        entry["runs"] = runs
        geo = geometry_over_seeds(runs)
        if geo:
            entry["geometry_over_seeds"] = geo
        scenes[e.name] = entry
    results = {"suite": suite.name, "scenes": scenes}
    results["distributions"] = distributions(results)
    return results


def distributions(results: dict) -> dict[str, dict]:
    """Each judged metric over the seeds of its scene: ``{"<scene>.<section>[.<method>].<metric>": distribution}``."""
    from simbench.bench.baseline import metric_spec
    from simbench.bench.stats import distribution

    values: dict[str, list[tuple[int, float]]] = {}
    for scene, entry in results.get("scenes", {}).items():
        runs = entry.get("runs") or {str(entry.get("seed", 0)): entry}
        for seed, sections in runs.items():
            for name, v in flatten_metrics({"scenes": {scene: sections}}).items():
                values.setdefault(name, []).append((int(seed), v))
    return {name: distribution([v for _, v in pts], [s for s, _ in pts], metric_spec(name).better)
            for name, pts in sorted(values.items())}


#: Intrinsics whose error over sigma is summarised over seeds.
GEOMETRY_PARAMS = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2")


def geometry_over_seeds(runs: Mapping[str, dict]) -> dict:
    """Per intrinsic, the RMS over seeds of ``(est - true) / std`` (1 when the reported sigmas are honest).

    ``{param: {"rms_error_over_sigma", "n", "errors_over_sigma": [...]}}``; empty without geometry sections.
    """
    import math

    out = {}
    for p in GEOMETRY_PARAMS:
        z = []
        for sections in runs.values():
            d = (sections.get("geometry") or {}).get(p)
            if isinstance(d, dict) and all(isinstance(d.get(k), (int, float)) for k in ("est", "std", "true")) \
                    and d["std"] > 0:
                z.append((float(d["est"]) - float(d["true"])) / float(d["std"]))
        if z:
            out[p] = {"rms_error_over_sigma": math.sqrt(sum(v * v for v in z) / len(z)), "n": len(z),
                      "errors_over_sigma": z}
    return out


def _rel(path, base: Path) -> str:
    p = Path(path)
    try:
        return p.resolve().relative_to(base.resolve()).as_posix()
    except ValueError:
        return str(p)


@dataclass
class BenchRun:
    """What :func:`run_bench` produced."""

    results: dict
    regressions: list[Regression]
    results_path: Path
    report_path: Path | None
    baseline_path: Path | None
    wall_s: float
    run_info: dict = field(default_factory=dict)


def run_bench(suite_path, out_dir, baseline_path=None, update_baseline: bool = False,
              executor: Executor | None = None, cache_dir=None, report: bool = True,
              progress: Callable[[str, dict], None] | None = None, seeds: int | None = None,
              seed_offset: int = 0) -> BenchRun:
    """Render, process, score, write ``results.json`` (+ ``report.html``), compare with the baseline.

    Parameters
    ----------
    suite_path, out_dir : path-like
    baseline_path : path-like, optional
        Baseline to compare with (and to replace with ``update_baseline``).
    update_baseline : bool
        Write a new baseline from these results (atomically) instead of judging.
    executor : rimproc.executor.Executor, optional
        Where the tasks run (default: local processes, one a CPU).
    cache_dir : path-like, optional
        Render cache (default :func:`~simbench.bench.cache.default_cache_dir`).
    report : bool
        Also write ``report.html``.
    progress : callable, optional
        ``progress(task key, result)`` as each task finishes.
    seeds : int, optional
        Run every scene at this many seeds (default: each entry's ``seeds``).
    seed_offset : int
        Added to every seed (a rerun with other seeds).
    """
    from rimproc.io import atomic_directory

    t0 = time.perf_counter()
    executor = executor or Executor()
    suite = load_suite(suite_path)
    final = Path(out_dir)
    baseline = None
    if baseline_path is not None and (not update_baseline or Path(baseline_path).is_file()):
        baseline = load_baseline(baseline_path)
    if update_baseline and baseline_path is None:
        raise input_error(None, "--update-baseline needs a baseline file (--baseline FILE)")
    version = code_version()
    # the report folder is one unit: built beside its name and swapped in whole when complete, so a failed
    # or killed bench leaves no folder (and an earlier report stays whole) under the output name
    with atomic_directory(final) as out_dir:
        tasks = build_graph(suite, out_dir, Path(cache_dir) if cache_dir else default_cache_dir(), version, seeds,
                            seed_offset)
        done = run_graph(tasks, executor, progress)
        results = assemble_results(suite, tasks, done, out_dir)
        write_json(out_dir / "results.json", results)
        regressions: list[Regression] = []
        if update_baseline:
            write_json(baseline_path, make_baseline(results, baseline))
        elif baseline is not None:
            regressions = compare_baseline(results, baseline)
        run_info = _run_info(results, done, executor, version, baseline_path, regressions, update_baseline, t0)
        write_json(out_dir / "run.json", run_info)
        report_path = None
        if report:
            from simbench.bench.report import write_report

            recordings = {e.name: done.get(f"render/{e.name}/{results['scenes'][e.name]['seed']}", {}).get("path")
                          for e in suite.scenes}
            report_path = final / write_report(out_dir, results, run_info, baseline, recordings).name
    run_info["wall_s"] = time.perf_counter() - t0
    return BenchRun(results, regressions, final / "results.json", report_path,
                    Path(baseline_path) if update_baseline else None, run_info["wall_s"], run_info)


def _run_info(results: dict, done: Mapping[str, dict], executor: Executor, version: str, baseline_path,
              regressions: list[Regression], updated: bool, t0: float) -> dict:
    failures = [f"{s}/{k}: {v['reason']}" for s, e in results["scenes"].items()
                for k, v in e["stages"].items() if v["status"] == "failed"]
    return {"executor": executor.label, "workers": executor.workers, "code_version": version,
            "wall_s": time.perf_counter() - t0, "baseline": str(baseline_path) if baseline_path else None,
            "failures": failures, "regressions": [str(r) for r in regressions], "updated_baseline": updated,
            "renders": {k: {"cached": r.get("cached"), "render_s": r.get("render_s")}
                        for k, r in done.items() if k.startswith("render/")}}
