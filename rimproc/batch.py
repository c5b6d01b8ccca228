"""Batch processing: run a pipeline over many inputs, resumable and fault-isolated, locally or on Dask.

Each input gets its own output folder ``OUT_DIR/<name>``, built in a hidden
temporary folder beside it and renamed into place only when every stage has
succeeded, with ``stamp.json`` (the input's and the pipeline's SHA-256)
written last. A rerun skips inputs whose folder holds a matching stamp, and
removes the temporary folders an interrupted run left behind, so a batch
killed at any moment leaves no partial output. A failing input is recorded
in ``summary.json`` with its one-line reason and never stops the others.
Each stage is a rimproc library call (:mod:`rimproc.batch_stages`). Inputs
run on the shared executor (:mod:`rimproc.executor`): local worker processes
(an input whose process dies is retried once in a fresh pool, then recorded
as failed), or tasks on a Dask cluster (the output folder must then be on a
file system the workers share).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
import uuid
from dataclasses import dataclass, replace
from datetime import datetime, timezone
from pathlib import Path

from rimproc.batch_pipeline import Pipeline, Stage, check_input, file_digest, load_pipeline
from rimproc.batch_stages import StageIO
from rimproc.errors import InputError, input_error
from rimproc.executor import Executor, Task, run_tasks
from rimproc.locks import exclusive_folder
from rimproc.progress import progress_bar

__all__ = ["Job", "check_job", "run_job", "run_batch", "input_digest", "output_names", "STAMP", "SUMMARY"]

STAMP = "stamp.json"
SUMMARY = "summary.json"
_PARTIAL = ".partial-"
_OLD = ".old-"


@dataclass(frozen=True)
class Job:
    """One input of a batch (plain data, so it pickles to worker processes and Dask workers)."""

    input: str
    name: str
    out_dir: str
    pipeline: Pipeline
    input_sha256: str | None = None     # set once known, so a worker does not hash the input again


def input_digest(path: Path) -> str:
    """SHA-256 of an input's content: a file's bytes, or a folder's relative names and file contents."""
    path = Path(path)
    if path.is_file():
        return file_digest(path)
    h = hashlib.sha256()
    for f in sorted(p for p in path.rglob("*") if p.is_file()):
        h.update(str(f.relative_to(path)).encode() + b"\0")
        h.update(file_digest(f).encode())
    return h.hexdigest()


def output_names(inputs: list[str]) -> list[str]:
    """Output folder names: the input's name without its suffix, disambiguated by a path hash if repeated."""
    stems = [Path(p).name.rsplit(".", 1)[0] if Path(p).suffix else Path(p).name for p in inputs]
    names = []
    for p, s in zip(inputs, stems):
        s = s or "input"
        if stems.count(s) > 1:
            s = f"{s}-{hashlib.sha1(str(Path(p).resolve()).encode()).hexdigest()[:8]}"
        names.append(s)
    return names


def _run_stage(stage: Stage, io: StageIO) -> list:
    """Run one stage's library function; :class:`_StageFailed` with one line (and a traceback if internal)."""
    import traceback

    try:
        return stage.spec.run(io, stage.kwargs())
    except InputError as exc:
        raise _StageFailed(f"stage {stage.name}: {exc}", 2) from None
    except Exception as exc:          # internal failure of the stage
        text = str(exc).strip().splitlines()
        raise _StageFailed(f"internal error in stage {stage.name}: {type(exc).__name__}: {text[0] if text else ''}",
                           1, traceback.format_exc(limit=8)) from None


def _has_truth_or_fail(recording: str, stage: str) -> bool:
    from rimproc.score.truth import has_ground_truth

    try:
        return has_ground_truth(recording)
    except InputError as exc:
        raise _StageFailed(f"stage {stage}: {exc}", 2) from None


def _read_stamp(folder: Path) -> dict | None:
    try:
        return json.loads((folder / STAMP).read_text())
    except (OSError, ValueError):
        return None


def check_job(job: Job) -> tuple[dict | None, str | None]:
    """Cheap first look at a job: ``(result, digest)``.

    ``result`` is the final result when the input is bad (status ``error``)
    or already done (a stamp matching the input's SHA-256 and the pipeline's:
    ``resumed``), else None; ``digest`` is the input's SHA-256 (None on error).
    """
    t0 = time.monotonic()
    src = Path(job.input)
    final = Path(job.out_dir) / job.name
    result = {"input": job.input, "output": str(final), "status": "ok"}
    try:
        check_input(job.pipeline, src)
        digest = job.input_sha256 or input_digest(src)
    except InputError as exc:
        return {**result, "status": "error", "error": str(exc), "seconds": time.monotonic() - t0}, None
    except OSError as exc:
        return {**result, "status": "error", "error": f"{src}: cannot read ({exc.strerror or exc})",
                "seconds": time.monotonic() - t0}, None
    stamp = _read_stamp(final)
    if stamp and stamp.get("input_sha256") == digest and stamp.get("pipeline_sha256") == job.pipeline.digest \
            and all((final / o).exists() for o in stamp.get("outputs", [])):
        return {**result, "resumed": True, "stages": stamp.get("stages", {}), "outputs": stamp.get("outputs", []),
                "seconds": time.monotonic() - t0}, digest
    return None, digest


def run_job(job: Job) -> dict:
    """Process one input through the pipeline (in whatever process or Dask worker runs it).

    Returns
    -------
    dict
        ``input``, ``output`` (its folder), ``status`` (``ok`` or ``error``),
        ``error`` (one line) and ``exit_code``, or ``resumed`` (True when a
        matching stamp made the run a no-op) and ``outputs`` (names in the
        folder); ``stages`` (name -> seconds or a note) and ``seconds``.
    """
    t0 = time.monotonic()
    early, digest = check_job(job)
    if early is not None:
        return early
    src = Path(job.input)
    out_dir = Path(job.out_dir)
    final = out_dir / job.name
    result = {"input": job.input, "output": str(final), "status": "ok"}
    tmp = out_dir / f".{job.name}{_PARTIAL}{uuid.uuid4().hex[:12]}"
    tmp.mkdir(parents=True)
    ctx = {"input": str(src.resolve()), "recording": str(src.resolve()), "calibration": None, "tracks": None}
    stages: dict[str, object] = {}
    outputs: list[str] = []
    try:
        for stage in job.pipeline.stages:
            if stage.spec.produces == "scores" and not _has_truth_or_fail(ctx["recording"], stage.name):
                stages[stage.name] = "skipped: no ground truth"
                continue
            ts = time.monotonic()
            extra = _run_stage(stage, StageIO(ctx["input"], ctx["recording"], ctx["calibration"], ctx["tracks"],
                                              tmp / stage.output))
            stages[stage.name] = round(time.monotonic() - ts, 3)
            for name in [stage.output, *extra]:
                if name not in outputs:
                    outputs.append(name)
            if stage.spec.produces in ("recording", "calibration", "tracks"):
                ctx[stage.spec.produces] = str(tmp / stage.output)
        info = {"input": job.input, "input_sha256": digest, "pipeline": str(job.pipeline.path),
                "pipeline_sha256": job.pipeline.digest, "outputs": outputs, "stages": stages,
                "finished": datetime.now(timezone.utc).isoformat(timespec="seconds")}
        _write_atomic(tmp / STAMP, json.dumps(info, indent=2))    # the stamp is written last
        _place(tmp, final)
    except _StageFailed as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        res = {**result, "status": "error", "error": str(exc), "exit_code": exc.code, "stages": stages,
               "seconds": time.monotonic() - t0}
        if exc.trace:
            res["traceback"] = exc.trace
        return res
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return {**result, "resumed": False, "stages": stages, "outputs": outputs, "seconds": time.monotonic() - t0}


class _StageFailed(Exception):
    def __init__(self, message: str, code: int, trace: str = ""):
        super().__init__(message)
        self.code = code
        self.trace = trace


def _write_atomic(path: Path, text: str) -> None:
    from rimproc.io import atomic_output

    with atomic_output(path) as tmp:
        with open(tmp, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())


def _place(tmp: Path, final: Path) -> None:
    """Rename the finished temporary folder onto ``final`` (moving an older one aside first)."""
    old = None
    if final.exists():
        old = final.parent / f".{final.name}{_OLD}{uuid.uuid4().hex[:12]}"
        os.rename(final, old)
    os.rename(tmp, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _clean_leftovers(out_dir: Path, names: list[str]) -> int:
    """Remove temporary folders an interrupted run left for these inputs; returns how many."""
    n = 0
    for p in out_dir.glob(f".{SUMMARY}.*.tmp"):       # a summary write cut short
        p.unlink(missing_ok=True)
        n += 1
    for name in names:
        for marker in (_PARTIAL, _OLD):
            for p in out_dir.glob(f".{name}{marker}*"):
                shutil.rmtree(p, ignore_errors=True)
                n += 1
    return n


def _summary(pipeline: Pipeline, out_dir: Path, results: dict[int, dict], n: int, started: str,
             scheduler: str | None, workers: int | None) -> dict:
    rows = [results[i] for i in sorted(results)]
    ok = [r for r in rows if r["status"] == "ok"]
    return {
        "pipeline": str(pipeline.path), "pipeline_sha256": pipeline.digest,
        "stages": pipeline.stage_list(), "output_dir": str(out_dir),
        "started": started, "updated": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "executor": f"dask {scheduler}" if scheduler else f"processes x{workers}",
        "counts": {"inputs": n, "done": len(rows), "ok": len(ok), "resumed": sum(bool(r.get("resumed")) for r in ok),
                   "error": len(rows) - len(ok)},
        "inputs": rows,
    }


def run_batch(inputs: list[str], pipeline_path, out_dir, workers: int | None = None, scheduler: str | None = None,
              quiet: bool = False) -> dict:
    """Run a pipeline over inputs; returns the summary (also written to ``OUT_DIR/summary.json``).

    Parameters
    ----------
    inputs : list of str
        Files or folders.
    pipeline_path : path-like
        PIPE.yaml (validated before anything runs).
    out_dir : path-like
    workers : int or None
        Local worker processes (default: one a CPU, at most one an input).
    scheduler : str or None
        Dask scheduler address (``tcp://host:8786``): run on that cluster instead.
    quiet : bool
        No progress bar.

    Raises
    ------
    InputError
        Invalid pipeline, no inputs, bad worker count, unreachable scheduler.
    """
    pipeline = load_pipeline(pipeline_path)
    if not inputs:
        raise InputError("no inputs given")
    if workers is not None and workers < 1:
        raise InputError(f"--workers must be at least 1, got {workers}")
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise input_error(out_dir, "exists and is not a folder")
    out_dir.mkdir(parents=True, exist_ok=True)
    with exclusive_folder(out_dir, "batch"):
        return _run_batch_locked(inputs, pipeline, out_dir, workers, scheduler, quiet)


def _run_batch_locked(inputs, pipeline: Pipeline, out_dir: Path, workers, scheduler, quiet) -> dict:
    names = output_names(inputs)
    _clean_leftovers(out_dir, names)
    # absolute paths, so that workers with another current folder (Dask) find everything
    jobs = [Job(str(Path(p).absolute()), n, str(out_dir.resolve()), pipeline) for p, n in zip(inputs, names)]
    started = datetime.now(timezone.utc).isoformat(timespec="seconds")
    nworkers = workers or max(1, min(len(jobs), os.cpu_count() or 1))
    results: dict[int, dict] = {}
    bar = progress_bar(total=len(jobs), desc="batch", unit="input", quiet=quiet)

    def record(i: int, res: dict) -> None:
        results[i] = res
        _write_atomic(out_dir / SUMMARY, json.dumps(_summary(pipeline, out_dir, results, len(jobs), started,
                                                             scheduler, nworkers), indent=2))
        bar.update(1)

    def crashed(key: str, exc: BaseException) -> dict:
        job = jobs[int(key)]
        return {"input": job.input, "output": str(out_dir / job.name), "status": "error", "exit_code": 1,
                "error": f"worker failed: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"}

    # inputs that are bad or already done are settled here, without starting any worker
    tasks: list[Task] = []
    for i, job in enumerate(jobs):
        early, digest = check_job(job)
        if early is None:
            jobs[i] = replace(job, input_sha256=digest)
            tasks.append(Task(str(i), run_job, (jobs[i],)))
        else:
            record(i, early)
    executor = Executor("dask", scheduler=scheduler) if scheduler else \
        Executor("processes", min(nworkers, len(tasks) or 1))
    try:
        if tasks:
            run_tasks(tasks, executor, progress=lambda key, res: record(int(key), res), on_error=crashed)
    finally:
        bar.close()
    # every input is settled: what is left beside the outputs was written by attempts that died (a killed
    # worker's task, rerun elsewhere), never to be finished
    _clean_leftovers(out_dir, names)
    summary = _summary(pipeline, out_dir, results, len(jobs), started, scheduler, nworkers)
    _write_atomic(out_dir / SUMMARY, json.dumps(summary, indent=2))
    return summary
