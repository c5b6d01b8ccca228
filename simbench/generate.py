"""Benchmark datasets: every scene of a suite rendered for many seeds, with truth and a manifest.

Layout of ``DATASET_DIR``::

    <scene>/<scene>_seed<NNNNN>.h5     one recording (with /truth) per scene and seed
    .manifest/<scene>/<NNNNN>.json     the item's manifest entry (written atomically, after the file)
    manifest.json                      every entry, sorted (rewritten atomically at the end of a run)

With camera units (``units=[...]``, :mod:`simbench.units`) every scene is rendered for every
unit and seed, and the dataset gets a card and the units' truth::

    <unit>/<scene>/<scene>_seed<NNNNN>.h5   (unit folders ``unit0000``, ...)
    .manifest/<unit>/<scene>/<NNNNN>.json
    truth/<unit>.yaml (+ .npz)              the unit's true camera and distance model as a CAL.yaml
    README.md                               the dataset card (simbench.dataset_card)

A suite entry's ``split`` says what a method may fit on (``fit``, the default) and what it is
scored on (``heldout``: rendered at seed + 1000, so held-out recordings of a scene that is
also a fit scene never share its noise).

An item is done only when its recording has been renamed into place and its
entry written; a rerun verifies each done item (its sha256 and the scene,
seed, frames, renderer and code version it was made from) and renders only
the rest, so an interrupted run resumes where it stopped.
"""

from __future__ import annotations

import json
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from rimproc.errors import input_error
from rimproc.executor import Executor, Task, run_tasks
from rimproc.io import atomic_output
from rimproc.locks import exclusive_folder
from simbench.bench.cache import code_version, sha256_file
from simbench.bench.suite import HOLDOUT_SEED_OFFSET, load_suite
from simbench.renderers import get_renderer
from simbench.units import unit_label

__all__ = ["parse_seeds", "plan_items", "generate_item", "generate_dataset", "verify_dataset", "GenerateRun"]

MANIFEST_FORMAT = "rim-dataset-manifest"


def parse_seeds(text: str, option: str = "--seeds") -> list[int]:
    """Parse ``"0-99"``, ``"7"`` or ``"0-9,20-29"`` into a sorted list of distinct seeds (or units).

    Raises
    ------
    InputError
        On anything else, or an empty or descending range.
    """
    seeds: set[int] = set()
    for part in str(text).split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m:
            raise input_error(None, f"{option}: {text!r} is not A-B, N or a comma list of those")
        a = int(m.group(1))
        b = int(m.group(2)) if m.group(2) is not None else a
        if b < a:
            raise input_error(None, f"{option}: range {a}-{b} is descending")
        seeds.update(range(a, b + 1))
    return sorted(seeds)


@dataclass(frozen=True)
class Item:
    """One recording of the dataset."""

    scene_name: str
    scene: str
    seed: int
    frames: int | None
    renderer: str
    rel_path: str
    entry_rel_path: str
    unit: int | None = None
    split: str = "fit"


def plan_items(suite, seeds: list[int], units: list[int] | None = None) -> list[Item]:
    """Every (unit, scene, seed) item of a suite (scenes given as ``recording`` are not rendered, so skipped).

    Without ``units`` the items are (scene, seed), the preset's one camera. A ``heldout`` entry
    renders at ``seed + HOLDOUT_SEED_OFFSET``.
    """
    items = []
    for u in (units if units is not None else [None]):
        top = "" if u is None else unit_label(u) + "/"
        for e in suite.scenes:
            if e.scene is None:
                continue
            for s0 in seeds:
                s = s0 + HOLDOUT_SEED_OFFSET if e.split == "heldout" else s0
                items.append(Item(e.name, str(e.scene), s, e.frames, suite.renderer,
                                  f"{top}{e.name}/{e.name}_seed{s:05d}.h5", f".manifest/{top}{e.name}/{s:05d}.json",
                                  u, e.split))
    return items


def _expected(item: Item, version: str) -> dict:
    out = {"scene": item.scene_name, "scene_file": Path(item.scene).name, "scene_sha256": sha256_file(item.scene),
           "seed": item.seed, "frames": item.frames, "renderer": item.renderer, "code_version": version,
           "split": item.split}
    if item.unit is not None:
        out["unit"] = unit_label(item.unit)
    return out


def _valid_entry(out_dir: Path, item: Item, expected: dict) -> dict | None:
    """The item's entry when its recording is done and verifies, else None."""
    entry_path, rec = out_dir / item.entry_rel_path, out_dir / item.rel_path
    if not entry_path.is_file() or not rec.is_file():
        return None
    try:
        entry = json.loads(entry_path.read_text())
    except ValueError:
        return None
    if any(entry.get(k) != v for k, v in expected.items()):
        return None
    if entry.get("bytes") != rec.stat().st_size or entry.get("sha256") != sha256_file(rec):
        return None
    return entry


def generate_item(out_dir: str, item: Item, version: str, render: Callable[..., None] | None = None) -> dict:
    """Make one item unless it is done and verifies; runs in a worker.

    ``render`` is the renderer function (default: ``item.renderer`` looked up in this process).

    Returns
    -------
    dict
        ``{"status": "done"|"skipped"|"failed", "entry": {...}, "reason": str}``.
    """
    import simbench
    from rimproc.errors import InputError
    from simbench.bench.stages import StageFailure

    out = Path(out_dir)
    expected = _expected(item, version)
    entry = _valid_entry(out, item, expected)
    if entry is not None:
        return {"status": "skipped", "entry": entry}
    rec = out / item.rel_path
    rec.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    try:
        with atomic_output(rec) as tmp:
            tmp.unlink()  # the renderer creates it (atomically itself); we rename it into place
            kw = {} if item.unit is None else {"unit": item.unit}
            (render or get_renderer(item.renderer))(Path(item.scene), tmp, seed=item.seed, frames=item.frames, **kw)
            if not tmp.is_file():
                raise StageFailure("the renderer wrote no file")
            digest, size = sha256_file(tmp), tmp.stat().st_size
    except (StageFailure, InputError, OSError) as exc:
        return {"status": "failed", "entry": expected, "reason": str(exc)}
    entry = {**expected, "path": item.rel_path, "sha256": digest, "bytes": size,
             "software_version": simbench.__version__, "render_s": round(time.perf_counter() - t0, 3)}
    _write_json(out / item.entry_rel_path, entry)
    return {"status": "done", "entry": entry}


def _write_json(path: Path, obj) -> None:
    with atomic_output(path) as tmp:
        with open(tmp, "w") as fh:
            json.dump(obj, fh, indent=1, sort_keys=True)
            fh.flush()
            os.fsync(fh.fileno())


@dataclass
class GenerateRun:
    """Outcome of :func:`generate_dataset`."""

    manifest_path: Path
    done: int
    skipped: int
    failed: list[str]


def generate_dataset(suite_path, seeds: list[int], out_dir, executor: Executor | None = None,
                     progress: Callable[[str, dict], None] | None = None,
                     units: list[int] | None = None) -> GenerateRun:
    """Render every (scene, seed) of a suite into ``out_dir``, resuming a previous run.

    Parameters
    ----------
    suite_path : path-like
    seeds : list of int
    out_dir : path-like
    units : list of int, optional
        Camera units (:mod:`simbench.units`): every scene is rendered for every unit, the
        units' truth is written to ``truth/<unit>.yaml`` and the card to ``README.md``. All
        scenes of the suite must use one sensor preset.
    executor : rimproc.executor.Executor, optional
        Where the items render (default local processes, one a CPU; or Dask).
    progress : callable, optional
        ``progress(key, result)`` as each item finishes.

    Returns
    -------
    GenerateRun
        ``manifest.json`` lists every item that is done (this run or before).

    Raises
    ------
    InputError
        Bad suite, or another ``generate`` holds the folder's lock.
    """
    suite = load_suite(suite_path)
    render = get_renderer(suite.renderer)
    truths = _unit_truths(suite, units) if units is not None else None
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise input_error(out, "exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    with exclusive_folder(out, "generate"):     # the lock of rimproc batch: one run per dataset folder
        return _generate_locked(suite, seeds, out, render, executor, progress, units, truths)


def _unit_truths(suite, units: list[int]) -> dict:
    """unit -> its true SensorModel (one preset for the whole suite, built from the first scene)."""
    from simbench.frame_plan import build_sensor
    from simbench.scene import load_scene
    from simbench.units import unit_sensor

    scenes = [e for e in suite.scenes if e.scene is not None]
    if not scenes:
        raise input_error(suite.path, "no scene to render (entries given as 'recording' are not rendered)")
    built = [(e, load_scene(e.scene)) for e in scenes]
    presets = sorted({sc.sensor.preset for _, sc in built})
    if len(presets) != 1:
        raise input_error(suite.path, f"--units needs one sensor preset in the suite, its scenes use {presets}")
    sensor, nominal = build_sensor(built[0][1])
    return {u: unit_sensor(sensor, nominal, u) for u in units}


def _generate_locked(suite, seeds: list[int], out: Path, render, executor, progress, units=None,
                     truths=None) -> GenerateRun:
    import simbench

    _remove_temporaries(out)            # left by a killed run: no other run holds the folder
    version = code_version()
    items = plan_items(suite, seeds, units)
    if not items:
        raise input_error(suite.path, "no scene to render (entries given as 'recording' are not rendered)")
    tasks = [Task(_task_key(it), generate_item, (str(out), it, version, render)) for it in items]
    t0 = time.perf_counter()
    try:
        results = run_tasks(tasks, executor, progress, on_error=lambda key, exc: _crashed(tasks, key, exc, version))
    except BaseException:
        _remove_temporaries(out)        # interrupted: the workers are stopped, and one killed in its grace time
        raise                           # (a loaded machine) could not remove its own
    wall_s = time.perf_counter() - t0
    _remove_temporaries(out)            # every item is settled: what is left is from attempts that died (a killed
                                        # worker's item, rendered again elsewhere)
    entries = [r["entry"] for r in results.values() if r["status"] in ("done", "skipped")]
    entries.sort(key=lambda e: (e.get("unit", ""), e["scene"], e["seed"]))
    manifest = {"format": MANIFEST_FORMAT, "suite": suite.name, "software_version": simbench.__version__,
                "code_version": version, "seeds": _span(seeds), "items": entries}
    if units is not None:
        from simbench.dataset_card import write_card, write_unit_truths
        from simbench.units import DEFAULT_DISTRIBUTION

        manifest["units"] = _span(units)
        manifest["unit_distribution"] = DEFAULT_DISTRIBUTION.as_dict()
        manifest["truth"] = write_unit_truths(out, truths)
        made = [r["entry"] for r in results.values() if r["status"] == "done"]
        manifest["last_run"] = _previous_run(out) if not made else {"executor": executor.label if executor is not None else "processes",
                                "workers": getattr(executor, "workers", None), "rendered": len(made),
                                "skipped": sum(r["status"] == "skipped" for r in results.values()),
                                "bytes_rendered": sum(e["bytes"] for e in made), "wall_s": round(wall_s, 1)}
    path = out / "manifest.json"
    _write_json(path, manifest)
    if units is not None:
        write_card(out, suite, manifest)
    failed = [f"{k.split('/', 1)[1]}: {r.get('reason')}" for k, r in sorted(results.items()) if r["status"] == "failed"]
    return GenerateRun(path, sum(r["status"] == "done" for r in results.values()),
                       sum(r["status"] == "skipped" for r in results.values()), failed)


def _previous_run(out: Path) -> dict | None:
    """The ``last_run`` of the manifest already in ``out`` (a rerun that renders nothing keeps it)."""
    try:
        return json.loads((out / "manifest.json").read_text()).get("last_run")
    except (OSError, ValueError, AttributeError):
        return None


def _task_key(it: Item) -> str:
    return f"item/{it.scene_name}/{it.seed}" if it.unit is None else f"item/{unit_label(it.unit)}/{it.scene_name}/{it.seed}"


def _span(values: list[int]):
    """``[first, last]`` for a contiguous range, else the list."""
    return [values[0], values[-1]] if values == list(range(values[0], values[-1] + 1)) else values


def _remove_temporaries(out: Path) -> None:
    """Remove our own temporary files (``.NAME.*.tmp``) from a dataset folder that this run holds."""
    for stale in [*out.glob("*/.*.tmp"), *out.glob(".manifest/*/.*.tmp"), *out.glob(".*.tmp"),
                  *out.glob("unit*/*/.*.tmp"), *out.glob(".manifest/unit*/*/.*.tmp")]:
        stale.unlink(missing_ok=True)


def _crashed(tasks: list[Task], key: str, exc: BaseException, version: str) -> dict:
    """The result of an item whose worker failed outright (not an input problem of its own)."""
    item = next(t.args[1] for t in tasks if t.key == key)
    text = str(exc).strip().splitlines()
    return {"status": "failed", "entry": _expected(item, version),
            "reason": f"worker failed: {type(exc).__name__}: {text[0] if text else ''}"}


def verify_dataset(out_dir) -> list[str]:
    """Problems with a dataset: every manifest item's file must exist with its size and sha256.

    Returns
    -------
    list of str
        One line per problem; empty when every checksum verifies.
    """
    out = Path(out_dir)
    path = out / "manifest.json"
    if not path.is_file():
        return [f"{path}: no manifest"]
    manifest = json.loads(path.read_text())
    problems = []
    for e in manifest["items"]:
        f = out / e["path"]
        if not f.is_file():
            problems.append(f"{f}: missing")
        elif f.stat().st_size != e["bytes"] or sha256_file(f) != e["sha256"]:
            problems.append(f"{f}: checksum does not match the manifest")
    return problems
