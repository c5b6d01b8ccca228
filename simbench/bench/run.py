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

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from rimproc.errors import InputError, input_error
from rimproc.executor import Executor, Task, run_tasks
from simbench.bench.baseline import Regression, compare_baseline, load_baseline, make_baseline, write_json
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


def build_graph(suite: Suite, out_dir: Path, cache_dir: Path, version: str) -> dict[str, Task]:
    """The suite's task graph: renders first, each stage after the recordings (and calibration) it reads.

    Keys: ``render/<scene>/<seed>``, ``stage/<scene>/<stage>`` (``.../tracking/<method>``).
    A stage that needs a calibration of another scene (``calibration_from``)
    depends on that scene's calibration stage. Each task's ``args[0]`` is its
    :class:`RenderJob` or :class:`StageJob`.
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

    for e in suite.scenes:
        for stage in e.stages:
            variants = [(f"stage/{e.name}/tracking/{m}", m) for m in e.methods] \
                if stage == "tracking" else [(f"stage/{e.name}/{stage}", None)]
            for key, method in variants:
                roles = {"rec": render_key(e, e.seed)}
                if stage in ("distance", "warmup"):
                    # an existing recording has no other seed: it is scored on itself
                    roles["holdout"] = render_key(e, e.holdout_seed) if e.scene else roles["rec"]
                if stage == "distance" and e.wall:
                    roles["wall"] = render_key(suite.entry(e.wall), suite.entry(e.wall).seed)
                if stage == "tracking" and e.calibration_from:
                    src = suite.entry(e.calibration_from)
                    cal_stage = next(s for s in ("distance", "warmup", "geometry") if s in src.stages)
                    roles["calibration"] = f"stage/{src.name}/{cal_stage}"
                workdir = out_dir / "work" / e.name / key.split("/", 2)[2].replace("/", "_")
                job = StageJob(e.name, stage, str(workdir), tuple(roles.items()), method)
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


def assemble_results(suite: Suite, tasks: Mapping[str, Task], done: Mapping[str, dict], out_dir: Path) -> dict:
    """``results.json`` content: per scene the DESIGN result sections, stage statuses and ``timing``.

    Paths are relative to ``out_dir`` (cache paths are not recorded), so two
    runs of the same suite differ only in ``timing``.
    """
    scenes: dict[str, dict] = {}
    for e in suite.scenes:
        entry: dict = {"scene": _rel(e.scene or e.recording, suite.path.parent), "seed": e.seed, "frames": e.frames,
                       "stages": {}, "timing": {}}
        main = done[f"render/{e.name}/{e.seed}"]
        entry["recording"] = {"status": main["status"], **({"reason": main["reason"]} if "reason" in main else {})}
        if main["status"] == "ok":
            entry["timing"]["render_s"] = main["render_s"]
        hold = done.get(f"render/{e.name}/{e.holdout_seed}")
        if hold is not None and hold["status"] == "ok" and e.needs_holdout:
            entry["timing"]["render_holdout_s"] = hold["render_s"]
        for key, t in tasks.items():
            job = t.args[0]
            if not isinstance(job, StageJob) or job.scene != e.name:
                continue
            r = done[key]
            label = key.split("/", 2)[2]
            entry["stages"][label] = {"status": r["status"]}
            if r["status"] != "ok":
                entry["stages"][label]["reason"] = r["reason"]
                continue
            _merge(entry, r["sections"])
            steps = dict(r["timing"])
            entry["timing"][f"{label.replace('/', '_')}_s"] = steps.pop("stage_s")
            entry.setdefault("timing_steps", {})[label] = steps
            entry["stages"][label]["artifacts"] = {k: _rel(v, out_dir) for k, v in r["artifacts"].items()}
        scenes[e.name] = entry
    return {"suite": suite.name, "scenes": scenes}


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
              progress: Callable[[str, dict], None] | None = None) -> BenchRun:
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
    """
    t0 = time.perf_counter()
    executor = executor or Executor()
    suite = load_suite(suite_path)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    baseline = None
    if baseline_path is not None and (not update_baseline or Path(baseline_path).is_file()):
        baseline = load_baseline(baseline_path)
    if update_baseline and baseline_path is None:
        raise input_error(None, "--update-baseline needs a baseline file (--baseline FILE)")
    version = code_version()
    tasks = build_graph(suite, out_dir, Path(cache_dir) if cache_dir else default_cache_dir(), version)
    done = run_graph(tasks, executor, progress)
    results = assemble_results(suite, tasks, done, out_dir)
    results_path = out_dir / "results.json"
    write_json(results_path, results)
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

        recordings = {e.name: done[f"render/{e.name}/{e.seed}"].get("path") for e in suite.scenes}
        report_path = write_report(out_dir, results, run_info, baseline, recordings)
    run_info["wall_s"] = time.perf_counter() - t0
    return BenchRun(results, regressions, results_path, report_path,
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
