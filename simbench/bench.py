"""The bench: scene suites rendered (cached), processed by rimproc, scored, compared with a baseline.

A *suite* (YAML) lists scene entries; each names its scene file, seed, frame
count and the *stages* that process it (``decode``, ``distance``, ``warmup``,
``geometry``, ``tracking``). :func:`build_graph` turns a suite into a task
graph (render tasks, then stage tasks depending on them), :func:`run_graph`
runs it on local processes, in-process, or on a ``dask.distributed`` cluster,
and :func:`assemble_results` collects ``results.json`` (the DESIGN result keys
per scene, plus ``timing``). :func:`compare_baseline` gives the regression
verdict against a baseline of per-metric values, tolerances and directions.

Every stage is a small adapter that calls the rimproc command line in process
(``rimproc calibrate ...``, ``rimproc track ...``, ``rimproc score ...``). A
stage whose command is not part of this build is reported as "not available"
with the reason and does not fail the bench; a stage that runs and fails does.

``results.json``::

    {"suite": NAME, "scenes": {SCENE: {
        "scene": FILE, "seed": S, "frames": N|null,
        "recording": {"status"},
        "stages": {"decode"|"distance"|"warmup"|"geometry"|"tracking/<method>": {"status", "reason"?, "artifacts"?}},
        "decode": {...}, "distance": {...}, "warmup": {...}, "geometry": {...},   (DESIGN keys)
        "tracking": {"condensation": {...}, "threshold": {...}},                  (DESIGN keys per method)
        "timing": {"render_s", "render_holdout_s", "<stage>_s", ...},
        "timing_steps": {STAGE: {"calibrate_distance_s", "score_s", ...}}}}}

Everything but ``timing`` and ``timing_steps`` is the same for every executor
and cache state. A baseline (``scenes/baseline.json``) holds judged metrics as
``"<scene>.<section>[.<method>].<metric>": {"value", "tolerance", "better"}``
(see :data:`METRICS`); derived metrics are ``<param>_abs_error`` (geometry,
``|est - true|``) and ``stable_after_abs_error_s`` (warm-up).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import io
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from rimproc.errors import InputError, input_error
from rimproc.io import atomic_output

__all__ = ["Suite", "SceneEntry", "load_suite", "code_version", "cache_key", "build_graph", "run_graph",
           "run_bench", "assemble_results", "compare_baseline", "make_baseline", "write_json", "STAGES",
           "TRACKING_METHODS", "MetricSpec", "flatten_metrics", "Regression"]

#: Stage names a scene entry may ask for, and what each needs from rimproc.
STAGES = ("decode", "distance", "warmup", "geometry", "tracking")
#: Tracking methods of ``rimproc track --method``.
TRACKING_METHODS = ("condensation", "threshold")
#: Offset added to a scene's seed for the held-out recording a calibration is scored on.
HOLDOUT_SEED_OFFSET = 1000

_SUITE_KEYS = {"name", "description", "frames", "renderer", "scenes"}
_SCENE_KEYS = {"name", "scene", "recording", "seed", "frames", "stages", "methods", "holdout_seed",
               "wall", "calibration_from", "description"}


# ---------------------------------------------------------------------------------------------
# suites
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SceneEntry:
    """One scene of a suite.

    Attributes
    ----------
    name : str
        Unique name in the suite (the key in ``results.json``).
    scene : Path or None
        Scene YAML to render (absolute); None when ``recording`` is given.
    recording : Path or None
        An existing recording to process instead of rendering one (e.g. a real one).
    seed : int
        Render seed (``simbench render --seed``).
    frames : int or None
        First N frames or stations only (``--frames``); None for all.
    stages : tuple of str
        Stages to run, from :data:`STAGES`.
    methods : tuple of str
        Tracking methods (``tracking`` stage).
    holdout_seed : int
        Seed of the held-out recording calibrations are scored on.
    wall : str or None
        Name of another entry whose recording is the wall (``--wall``) of the distance calibration.
    calibration_from : str or None
        Name of another entry whose calibration file tracking uses (``--calibration``).
    """

    name: str
    scene: Path | None
    recording: Path | None
    seed: int
    frames: int | None
    stages: tuple[str, ...]
    methods: tuple[str, ...] = TRACKING_METHODS
    holdout_seed: int = 0
    wall: str | None = None
    calibration_from: str | None = None

    @property
    def needs_holdout(self) -> bool:
        """Whether a held-out recording (another seed) is rendered for scoring."""
        return self.scene is not None and any(s in ("distance", "warmup") for s in self.stages)


@dataclass(frozen=True)
class Suite:
    """A parsed, validated suite file."""

    path: Path
    name: str
    scenes: tuple[SceneEntry, ...]
    renderer: str | None = None

    def entry(self, name: str) -> SceneEntry:
        """The scene entry called ``name``."""
        for e in self.scenes:
            if e.name == name:
                return e
        raise KeyError(name)


def _int(path, where, value, minimum=None):
    if isinstance(value, bool) or not isinstance(value, int):
        raise input_error(path, f"{where} must be an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise input_error(path, f"{where} must be >= {minimum}, got {value}")
    return value


def load_suite(path: str | os.PathLike) -> Suite:
    """Read and validate a suite file.

    Parameters
    ----------
    path : path-like
        Suite YAML: ``name``, optional ``frames`` (default for every scene),
        optional ``renderer`` (``"module:function"``, default the ``simbench
        render`` command), and ``scenes``: a list of mappings with ``name``,
        ``scene`` (path relative to the suite file) or ``recording``, and
        optional ``seed``, ``frames``, ``stages``, ``methods``, ``holdout_seed``,
        ``wall``, ``calibration_from``.

    Returns
    -------
    Suite

    Raises
    ------
    InputError
        One line naming the file and the problem (missing file, bad YAML,
        unknown keys or stages, duplicate names, missing scene files, ...).
    """
    from rimproc.yamlfile import load_yaml_file

    path = Path(path)
    doc = load_yaml_file(path, "suite")
    if not isinstance(doc, dict):
        raise input_error(path, "a suite is a mapping with a 'scenes' list")
    unknown = set(doc) - _SUITE_KEYS
    if unknown:
        raise input_error(path, f"unknown key(s) {sorted(unknown)}; allowed: {sorted(_SUITE_KEYS)}")
    scenes = doc.get("scenes")
    if not isinstance(scenes, list) or not scenes:
        raise input_error(path, "'scenes' must be a non-empty list")
    default_frames = doc.get("frames")
    if default_frames is not None:
        _int(path, "frames", default_frames, 1)
    renderer = doc.get("renderer")
    if renderer is not None and (not isinstance(renderer, str) or ":" not in renderer):
        raise input_error(path, f"renderer must be 'module:function', got {renderer!r}")
    entries: list[SceneEntry] = []
    for i, raw in enumerate(scenes):
        entries.append(_parse_entry(path, i, raw, default_frames))
    names = [e.name for e in entries]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise input_error(path, f"duplicate scene name(s) {dup}")
    for e in entries:
        for key, ref in (("wall", e.wall), ("calibration_from", e.calibration_from)):
            if ref is not None and ref not in names:
                raise input_error(path, f"scene {e.name!r}: {key} names unknown scene {ref!r}")
            if ref == e.name:
                raise input_error(path, f"scene {e.name!r}: {key} names the scene itself")
        if e.calibration_from is not None:
            src = entries[names.index(e.calibration_from)]
            if not {"distance", "warmup", "geometry"} & set(src.stages):
                raise input_error(path, f"scene {e.name!r}: calibration_from {src.name!r} runs no calibration stage")
    return Suite(path.resolve(), str(doc.get("name", path.stem)), tuple(entries), renderer)


def _parse_entry(path: Path, i: int, raw: Any, default_frames: int | None) -> SceneEntry:
    where = f"scenes[{i}]"
    if not isinstance(raw, dict):
        raise input_error(path, f"{where} must be a mapping")
    unknown = set(raw) - _SCENE_KEYS
    if unknown:
        raise input_error(path, f"{where}: unknown key(s) {sorted(unknown)}; allowed: {sorted(_SCENE_KEYS)}")
    scene = raw.get("scene")
    recording = raw.get("recording")
    if (scene is None) == (recording is None):
        raise input_error(path, f"{where}: give exactly one of 'scene' or 'recording'")
    file_ = Path(scene if scene is not None else recording)
    if not file_.is_absolute():
        file_ = (path.parent / file_).resolve()
    if not file_.is_file():
        raise input_error(path, f"{where}: {'scene' if scene is not None else 'recording'} file {file_} does not exist")
    name = raw.get("name", file_.stem)
    if not isinstance(name, str) or not name or any(c in name for c in "/\\ ."):
        raise input_error(path, f"{where}: name must be a non-empty word without '/', '.' or spaces, got {name!r}")
    seed = _int(path, f"{where}.seed", raw.get("seed", 0), 0)
    frames = raw.get("frames", default_frames)
    if frames is not None:
        _int(path, f"{where}.frames", frames, 1)
    stages = raw.get("stages", ["decode"])
    if isinstance(stages, str):
        stages = [stages]
    if not isinstance(stages, list) or not stages:
        raise input_error(path, f"{where}: stages must be a non-empty list")
    for s in stages:
        if s not in STAGES:
            raise input_error(path, f"{where}: unknown stage {s!r}; stages are {list(STAGES)}")
    methods = raw.get("methods", list(TRACKING_METHODS))
    if isinstance(methods, str):
        methods = [methods]
    if not isinstance(methods, list) or not methods or any(m not in TRACKING_METHODS for m in methods):
        raise input_error(path, f"{where}: methods must be a list from {list(TRACKING_METHODS)}, got {methods!r}")
    holdout = _int(path, f"{where}.holdout_seed", raw.get("holdout_seed", seed + HOLDOUT_SEED_OFFSET), 0)
    if holdout == seed:
        raise input_error(path, f"{where}: holdout_seed must differ from seed")
    for key in ("wall", "calibration_from"):
        if raw.get(key) is not None and not isinstance(raw[key], str):
            raise input_error(path, f"{where}: {key} must be a scene name")
    return SceneEntry(name=name, scene=file_ if scene is not None else None,
                      recording=file_ if recording is not None else None, seed=seed, frames=frames,
                      stages=tuple(dict.fromkeys(stages)), methods=tuple(dict.fromkeys(methods)),
                      holdout_seed=holdout, wall=raw.get("wall"), calibration_from=raw.get("calibration_from"))


# ---------------------------------------------------------------------------------------------
# cache keys and code version
# ---------------------------------------------------------------------------------------------
#: Modules of the bench itself: they do not change what a render produces, so they are not hashed.
_NOT_RENDER_CODE = {"simbench/bench.py", "simbench/report.py", "simbench/generate.py",
                    "simbench/commands/bench.py", "simbench/commands/generate.py"}


def code_version() -> str:
    """Version of the code that produces recordings: package version + hash of its sources.

    Returns
    -------
    str
        ``"<simbench version>+<first 12 hex digits of sha256>"`` over the
        relative paths and contents of every ``.py`` file of ``simbench``
        except the bench's own modules, and of every ``rimproc`` module those
        import (directly or through each other, found by parsing their import
        statements). Any change to the renderer, the sensor model or the I/O
        invalidates cached renders; editing the bench or a rimproc stage the
        renderer does not use does not.
    """
    import rimproc
    import simbench

    sim_root = Path(simbench.__file__).resolve().parent
    rim_root = Path(rimproc.__file__).resolve().parent
    files = {f for f in sim_root.rglob("*.py") if f"simbench/{f.relative_to(sim_root).as_posix()}" not in _NOT_RENDER_CODE}
    todo = sorted(files)
    while todo:
        for mod in _rimproc_imports(todo.pop()):
            parts = mod.split(".")[1:]
            for cand in (rim_root.joinpath(*parts).with_suffix(".py"), rim_root.joinpath(*parts, "__init__.py")):
                if cand.is_file() and cand not in files:
                    files.add(cand)
                    todo.append(cand)
            for i in range(len(parts)):  # the packages on the way are imported too
                init = rim_root.joinpath(*parts[:i], "__init__.py")
                if init.is_file() and init not in files:
                    files.add(init)
                    todo.append(init)
    h = hashlib.sha256()
    for f in sorted(files):
        root = sim_root if f.is_relative_to(sim_root) else rim_root
        h.update(f"{root.name}/{f.relative_to(root).as_posix()}".encode() + b"\0" + f.read_bytes() + b"\0")
    return f"{simbench.__version__}+{h.hexdigest()[:12]}"


def _rimproc_imports(path: Path) -> set[str]:
    """Dotted names of the rimproc modules a source file imports (anywhere in it)."""
    import ast

    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_bytes())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names if a.name.split(".")[0] == "rimproc")
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                and node.module.split(".")[0] == "rimproc":
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)  # `from rimproc import cli`
    return names


def sha256_file(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(chunk), b""):
            h.update(block)
    return h.hexdigest()


def cache_key(scene_file: str | os.PathLike, seed: int, frames: int | None, version: str,
              renderer: str | None = None) -> str:
    """Cache key of a render: sha256 of the scene file's content, seed, frames, code version, renderer."""
    h = hashlib.sha256()
    h.update(Path(scene_file).read_bytes())
    h.update(json.dumps({"seed": seed, "frames": frames, "code": version, "renderer": renderer or "simbench"},
                        sort_keys=True).encode())
    return h.hexdigest()


#: ``created`` attribute of the recordings the bench and ``generate`` render (when the renderer takes
#: ``--created``): fixed, so one scene, seed and code version give byte-identical files everywhere.
FIXED_CREATED = "1970-01-01T00:00:00+00:00"


# ---------------------------------------------------------------------------------------------
# rendering
# ---------------------------------------------------------------------------------------------
def renderer_available(renderer: str | None) -> str | None:
    """None when the renderer can run, else the reason it cannot."""
    if renderer is not None:
        mod, _, fn = renderer.partition(":")
        try:
            return None if callable(getattr(importlib.import_module(mod), fn, None)) else f"{renderer} is not a function"
        except ImportError as exc:
            return f"renderer module {mod} cannot be imported ({exc})"
    from simbench import cli as simbench_cli
    if "render" not in simbench_cli.COMMANDS:
        return "`simbench render` is not part of this build"
    return None


def render_scene(scene: Path, out: Path, seed: int, frames: int | None, renderer: str | None = None) -> None:
    """Render ``scene`` to the recording ``out`` (written atomically by the renderer).

    The default renderer is the ``simbench render`` command run in process; a
    suite may name another (``"module:function"`` called as
    ``function(scene_path, out_path, seed=, frames=)``).
    """
    if renderer is not None:
        mod, _, fn = renderer.partition(":")
        getattr(importlib.import_module(mod), fn)(scene, out, seed=seed, frames=frames)
        return
    from simbench import cli as simbench_cli
    argv = ["render", str(scene), "-o", str(out), "--seed", str(seed)]
    if frames is not None:
        argv += ["--frames", str(frames)]
    code, err = _run_command(simbench_cli.COMMANDS, "simbench", argv, {"--created": FIXED_CREATED})
    if code != 0:
        raise StageFailure(f"simbench {' '.join(argv)} exited {code}: {err}")


def render_cached(scene: Path, seed: int, frames: int | None, cache_dir: Path, renderer: str | None = None,
                  version: str | None = None) -> dict:
    """Render through the cache: reuse ``cache_dir/<key>.h5`` when present.

    Returns
    -------
    dict
        ``{"path": str, "cached": bool, "render_s": float, "key": str}``.
    """
    version = version or code_version()
    key = cache_key(scene, seed, frames, version, renderer)
    out = cache_dir / f"{key[:32]}.h5"
    if out.is_file():
        return {"path": str(out), "cached": True, "render_s": 0.0, "key": key}
    cache_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    render_scene(scene, out, seed, frames, renderer)
    if not out.is_file():
        raise StageFailure(f"the renderer wrote no file for {scene} (seed {seed})")
    return {"path": str(out), "cached": False, "render_s": time.perf_counter() - t0, "key": key}


# ---------------------------------------------------------------------------------------------
# running rimproc commands in process
# ---------------------------------------------------------------------------------------------
class StageFailure(RuntimeError):
    """A stage ran and failed (its command exited non-zero or wrote nothing usable)."""


def _run_command(commands: Mapping[str, tuple[str, str]], prog: str, argv: list[str],
                 optional: Mapping[str, str] | None = None) -> tuple[int, str]:
    """Run one registered command in process; returns (exit code, last stderr line).

    ``--quiet`` and the ``optional`` options (flag -> value) are added when the command has them.
    """
    from rimproc.cli import build_parser, run_cli

    err = io.StringIO()
    out = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            parser = build_parser({argv[0]: commands[argv[0]]}, prog=prog, description=prog)
            argv = list(argv)
            if _accepts(parser, argv, "--quiet"):
                argv.append("--quiet")
            for flag, value in (optional or {}).items():
                if _accepts(parser, argv, flag):
                    argv += [flag, value]
            code = run_cli(argv, parser)
        except SystemExit as exc:  # argparse usage error
            code = int(exc.code or 0) if not isinstance(exc.code, str) else 2
    lines = [ln for ln in err.getvalue().splitlines() if ln.strip()]
    return code, (lines[-1] if lines else "")


def _accepts(parser, argv: list[str], flag: str) -> bool:
    """Whether the (sub)command parser for ``argv`` has the option ``flag``."""
    import argparse

    p = parser
    for word in argv:
        sub = next((a for a in p._actions if isinstance(a, argparse._SubParsersAction)), None)
        if sub is None or word not in sub.choices:
            break
        p = sub.choices[word]
    return any(flag in a.option_strings for a in p._actions)


def rimproc_command(words: tuple[str, ...]) -> str | None:
    """None when ``rimproc <words...>`` is part of this build, else why not.

    ``words`` is e.g. ``("track",)`` or ``("calibrate", "distance")``; a
    nested command is found in the sub-registry dict of its module.
    """
    from rimproc import cli as rimproc_cli

    name = words[0]
    if name not in rimproc_cli.COMMANDS:
        return f"`rimproc {' '.join(words)}` is not part of this build"
    module_name = rimproc_cli.COMMANDS[name][0]
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        return f"`rimproc {name}` is registered but its module cannot be imported ({exc})"
    for sub in words[1:]:
        registries = [v for v in vars(module).values()
                      if isinstance(v, dict) and v and all(isinstance(x, tuple) for x in v.values())]
        if not any(sub in r for r in registries):
            return f"`rimproc {' '.join(words)}` is not part of this build"
        reg = next(r for r in registries if sub in r)
        try:
            importlib.import_module(reg[sub][0])
        except ImportError as exc:
            return f"`rimproc {' '.join(words)}` is registered but its module cannot be imported ({exc})"
    return None


def run_rimproc(argv: list[str], optional: Mapping[str, str] | None = None) -> None:
    """Run ``rimproc ARGV`` in process; :class:`StageFailure` on a non-zero exit.

    ``optional`` options (flag -> value) are added when the command has them.
    """
    from rimproc import cli as rimproc_cli

    code, err = _run_command(rimproc_cli.COMMANDS, "rimproc", argv, optional)
    if code != 0:
        raise StageFailure(f"rimproc {' '.join(argv[:2])} exited {code}: {err}")


# ---------------------------------------------------------------------------------------------
# stages
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StageSpec:
    """What a stage needs: rimproc commands (each a tuple of words), a scorer function, and its runner."""

    commands: tuple[tuple[str, ...], ...]
    scorer: str | None
    runner: Callable[..., dict]


def _scorer(name: str) -> Callable:
    mod, _, fn = name.partition(":")
    return getattr(importlib.import_module(mod), fn)


def _score(scorer: str, rec: str, other: str, section: str, timing: dict) -> dict:
    """Call the rimproc scorer ``module:function`` as ``f(recording, other)``; its section must be a dict."""
    t0 = time.perf_counter()
    result = _scorer(scorer)(rec, other)
    timing["score_s"] = timing.get("score_s", 0.0) + time.perf_counter() - t0
    if not isinstance(result, dict):
        raise StageFailure(f"{scorer.replace(':', '.')} gave no {section!r} scores for {Path(rec).name} "
                           f"(the recording lacks the truth or the calibration the section)")
    return result


def stage_decode(rec: str, workdir: Path, **_) -> dict:
    """Decode the raw taps (rimproc.decode) and score the distance against truth ``range_m``.

    Returns
    -------
    dict
        ``{"sections": {"decode": {rms_error_m, mean_error_m, median_abs_error_m, valid_fraction,
        wrapped_fraction, precision_m, num_frames}}, "timing": {"decode_s"}, "artifacts": {"maps": npz}}``.

    Notes
    -----
    The error of a pixel is the decoded distance minus the true range, taken
    modulo the unambiguous range ``U = c / (2 f_mod)`` into ``[-U/2, U/2)``
    (a target beyond U decodes to its wrapped distance: that is the sensor's
    ambiguity, counted in ``wrapped_fraction``, not a distance error), over
    pixels where both are finite. ``precision_m`` is the median over pixels
    of the standard deviation over frames of that error (for a static scene,
    the single-frame precision); ``median_abs_error_m`` the median over
    pixels of the absolute mean error (the systematic part).
    """
    import numpy as np

    from rimproc.decode import DecodeParams, decode
    from rimproc.io import open_recording

    t0 = time.perf_counter()
    with open_recording(rec) as r:
        if r.raw is None:
            raise StageFailure(f"{rec}: no /raw taps to decode")
        if not r.has_truth or "range_m" not in r.truth:
            raise StageFailure(f"{rec}: no /truth/range_m to score against")
        params = DecodeParams(modulation_hz=r.sensor.modulation_hz)
        u_m = r.sensor.unambiguous_range_m
        n = r.num_frames
        sum_e = np.zeros((r.height, r.width))
        sum_e2 = np.zeros_like(sum_e)
        cnt = np.zeros_like(sum_e)
        valid_px = truth_px = wrapped_px = 0
        for start, taps in r.iter_frames("raw", 32):
            dec = decode(taps, params)
            truth = r.read("truth/range_m", slice(start, start + taps.shape[0])).astype(np.float64)
            raw_e = dec.distance_m.astype(np.float64) - truth
            ok = np.isfinite(raw_e)
            e = np.where(ok, np.mod(raw_e + u_m / 2, u_m) - u_m / 2, 0.0)  # shape (n, H, W)
            sum_e += e.sum(0)
            sum_e2 += (e * e).sum(0)
            cnt += ok.sum(0)
            valid_px += int(ok.sum())
            wrapped_px += int((ok & (np.abs(np.where(ok, raw_e, 0.0)) >= u_m / 2)).sum())
            truth_px += int(np.isfinite(truth).sum())
    decode_s = time.perf_counter() - t0
    if valid_px == 0:
        raise StageFailure(f"{rec}: no pixel has both a valid decoded distance and a true range")
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_err_map = np.where(cnt > 0, sum_e / cnt, np.nan)
        var = np.where(cnt > 1, (sum_e2 - sum_e * sum_e / np.maximum(cnt, 1)) / np.maximum(cnt - 1, 1), np.nan)
    std_map = np.sqrt(np.clip(var, 0, None))
    section = {
        "rms_error_m": float(np.sqrt(sum_e2.sum() / valid_px)),
        "mean_error_m": float(sum_e.sum() / valid_px),
        "median_abs_error_m": float(np.nanmedian(np.abs(mean_err_map))),
        "valid_fraction": float(valid_px / max(truth_px, 1)),
        "wrapped_fraction": float(wrapped_px / valid_px),
        "precision_m": float(np.nanmedian(std_map)) if np.isfinite(std_map).any() else float("nan"),
        "num_frames": int(n),
    }
    maps = workdir / "decode_maps.npz"
    with atomic_output(maps) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, mean_error_m=mean_err_map.astype(np.float32), std_m=std_map.astype(np.float32))
    return {"sections": {"decode": section}, "timing": {"decode_s": decode_s}, "artifacts": {"maps": str(maps)}}


def _calibrate(kind: str, rec: str, workdir: Path, timing: dict, extra: list[str] = ()) -> Path:
    cal = workdir / "calibration.yaml"
    t0 = time.perf_counter()
    run_rimproc(["calibrate", kind, rec, *extra, "-o", str(cal)], {"--plots": str(workdir / "plots")})
    timing[f"calibrate_{kind}_s"] = time.perf_counter() - t0
    if not cal.is_file():
        raise StageFailure(f"rimproc calibrate {kind} wrote no calibration file")
    return cal


def stage_distance(rec: str, workdir: Path, holdout: str, wall: str | None = None, **_) -> dict:
    """``rimproc calibrate distance`` on the track line (and wall), scored on a held-out recording."""
    timing: dict = {}
    cal = _calibrate("distance", rec, workdir, timing, ["--wall", wall] if wall else [])
    section = _score(STAGE_SPECS["distance"].scorer, holdout, str(cal), "distance", timing)
    return {"sections": {"distance": section}, "timing": timing,
            "artifacts": {"calibration": str(cal), "plots": str(workdir / "plots")}}


def stage_warmup(rec: str, workdir: Path, holdout: str, **_) -> dict:
    """``rimproc calibrate warmup`` on the warm-up recording, scored on a held-out one."""
    timing: dict = {}
    cal = _calibrate("warmup", rec, workdir, timing)
    section = _score(STAGE_SPECS["warmup"].scorer, holdout, str(cal), "warmup", timing)
    return {"sections": {"warmup": section}, "timing": timing,
            "artifacts": {"calibration": str(cal), "plots": str(workdir / "plots")}}


def stage_geometry(rec: str, workdir: Path, **_) -> dict:
    """``rimproc calibrate geometry`` on the LED-field recording, scored against its true intrinsics."""
    timing: dict = {}
    cal = _calibrate("geometry", rec, workdir, timing)
    section = _score(STAGE_SPECS["geometry"].scorer, rec, str(cal), "geometry", timing)
    return {"sections": {"geometry": section}, "timing": timing,
            "artifacts": {"calibration": str(cal), "plots": str(workdir / "plots")}}


def stage_tracking(rec: str, workdir: Path, method: str, calibration: str | None = None, **_) -> dict:
    """``rimproc track --method METHOD`` then the tracking scorer on its ``TRACKS_DIR``."""
    tracks = workdir / "tracks"
    argv = ["track", rec, "--method", method, "-o", str(tracks)]
    if calibration:
        argv[2:2] = ["--calibration", calibration]
    timing: dict = {}
    t0 = time.perf_counter()
    run_rimproc(argv)
    timing[f"track_{method}_s"] = time.perf_counter() - t0
    from rimproc.io import open_recording

    with open_recording(rec) as r:
        section = _score(STAGE_SPECS["tracking"].scorer, r, str(tracks), "tracking", timing)
    return {"sections": {"tracking": {method: section}}, "timing": timing,
            "artifacts": {"tracks": str(tracks)}}


#: stage name -> what it needs and how it runs.
STAGE_SPECS: dict[str, StageSpec] = {
    "decode": StageSpec((), None, stage_decode),
    "distance": StageSpec((("calibrate", "distance"),), "rimproc.score.distance:score_distance", stage_distance),
    "warmup": StageSpec((("calibrate", "warmup"),), "rimproc.score.warmup:score_warmup", stage_warmup),
    "geometry": StageSpec((("calibrate", "geometry"),), "rimproc.score.geometry:score_geometry", stage_geometry),
    "tracking": StageSpec((("track",),), "rimproc.score.tracking:score_tracking", stage_tracking),
}


def stage_unavailable(stage: str) -> str | None:
    """None when every command ``stage`` needs is in this build, else the first reason it is not."""
    spec = STAGE_SPECS[stage]
    for words in spec.commands:
        why = rimproc_command(words)
        if why:
            return why
    if spec.scorer:
        mod, _, fn = spec.scorer.partition(":")
        try:
            ok = callable(getattr(importlib.import_module(mod), fn, None))
        except ImportError:
            ok = False
        if not ok:
            return f"the scorer {mod}.{fn} is not part of this build"
    return None


# ---------------------------------------------------------------------------------------------
# task graph
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Task:
    """One node of the graph: ``kind`` is "render" or "stage"; ``deps`` name other tasks."""

    key: str
    kind: str
    params: dict
    deps: tuple[str, ...] = ()


def build_graph(suite: Suite, out_dir: Path, cache_dir: Path, version: str,
                unavailable: Callable[[str], str | None] | None = None) -> dict[str, Task]:
    """The suite's task graph: renders first, each stage after the recordings it reads.

    Keys: ``render/<scene>/<seed>``, ``stage/<scene>/<stage>`` (``.../tracking/<method>``).
    A stage that needs a calibration of another scene (``calibration_from``)
    depends on that scene's calibration stage. A stage that is not available
    (``unavailable(stage)`` gives the reason, default :func:`stage_unavailable`)
    becomes an "absent" task without dependencies, and nothing is rendered for it.
    """
    unavailable = unavailable or stage_unavailable
    missing = {s: unavailable(s) for s in STAGES}
    tasks: dict[str, Task] = {}

    def render_key(e: SceneEntry, seed: int) -> str:
        key = f"render/{e.name}/{seed}"
        if key not in tasks:
            tasks[key] = Task(key, "render", {"scene": str(e.scene) if e.scene else None,
                                              "recording": str(e.recording) if e.recording else None,
                                              "seed": seed, "frames": e.frames, "cache_dir": str(cache_dir),
                                              "renderer": suite.renderer, "version": version})
        return key

    for e in suite.scenes:
        for stage in e.stages:
            variants = [(f"stage/{e.name}/tracking/{m}", {"method": m}) for m in e.methods] \
                if stage == "tracking" else [(f"stage/{e.name}/{stage}", {})]
            for key, extra in variants:
                if missing[stage]:
                    tasks[key] = Task(key, "absent", {"scene": e.name, "stage": stage, "reason": missing[stage]})
                    continue
                deps = {"rec": render_key(e, e.seed)}
                if stage in ("distance", "warmup"):
                    # an existing recording has no other seed: it is scored on itself
                    deps["holdout"] = render_key(e, e.holdout_seed) if e.scene else deps["rec"]
                if stage == "distance" and e.wall:
                    deps["wall"] = render_key(suite.entry(e.wall), suite.entry(e.wall).seed)
                if stage == "tracking" and e.calibration_from:
                    src = suite.entry(e.calibration_from)
                    cal_stage = next(s for s in ("distance", "warmup", "geometry") if s in src.stages)
                    if not missing[cal_stage]:  # without it, tracking runs uncalibrated
                        deps["calibration"] = f"stage/{src.name}/{cal_stage}"
                workdir = out_dir / "work" / e.name / key.split("/", 2)[2].replace("/", "_")
                tasks[key] = Task(key, "stage", {"scene": e.name, "stage": stage, "workdir": str(workdir),
                                                 "dep_roles": deps, **extra}, tuple(deps.values()))
    return tasks


def execute_task(task: Task, dep_results: Mapping[str, dict]) -> dict:
    """Run one task in the current process (this is what workers call).

    Returns
    -------
    dict
        For a render: ``{"status": "ok", "path", "cached", "render_s"}``; for
        a stage: ``{"status": "ok"|"not available"|"failed", "reason",
        "sections", "timing", "artifacts"}``. Never raises for a stage problem:
        the status says what happened.
    """
    p = task.params
    if task.kind == "absent":
        return {"status": "not available", "reason": p["reason"]}
    if task.kind == "call":  # a plain function call ("module:function", keyword arguments)
        mod, _, fn = p["fn"].partition(":")
        return getattr(importlib.import_module(mod), fn)(**p["kwargs"])
    if task.kind == "render":
        if p["recording"]:
            return {"status": "ok", "path": p["recording"], "cached": True, "render_s": 0.0}
        why = renderer_available(p["renderer"])
        if why:
            return {"status": "not available", "reason": why}
        try:
            res = render_cached(Path(p["scene"]), p["seed"], p["frames"], Path(p["cache_dir"]), p["renderer"],
                                p["version"])
        except (StageFailure, InputError) as exc:
            return {"status": "failed", "reason": str(exc)}
        return {"status": "ok", **res}
    stage = p["stage"]
    for role, dep in p["dep_roles"].items():
        r = dep_results[dep]
        if r["status"] != "ok":
            what = "recording" if dep.startswith("render/") else "calibration"
            return {"status": r["status"] if r["status"] == "not available" else "failed",
                    "reason": f"{what} {dep.split('/', 1)[1]}: {r.get('reason', r['status'])}"}
    why = stage_unavailable(stage)
    if why:
        return {"status": "not available", "reason": why}
    kwargs: dict = {}
    for role, dep in p["dep_roles"].items():
        r = dep_results[dep]
        kwargs[role] = r["path"] if dep.startswith("render/") else r["artifacts"]["calibration"]
    if "method" in p:
        kwargs["method"] = p["method"]
    workdir = Path(p["workdir"])
    workdir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    try:
        res = STAGE_SPECS[stage].runner(workdir=workdir, **kwargs)
    except (StageFailure, InputError) as exc:
        reason = str(exc)
        for role, dep in p["dep_roles"].items():  # name recordings by scene and seed, not by cache file
            if dep.startswith("render/") and kwargs.get(role):
                reason = reason.replace(str(kwargs[role]), f"<{dep.split('/', 1)[1].replace('/', ' seed ')}>")
        return {"status": "failed", "reason": reason.replace(str(workdir.parent.parent.parent) + os.sep, "")}
    res["timing"]["stage_s"] = time.perf_counter() - t0
    return {"status": "ok", **res}


#: Thread counts of the worker processes: one each, so N processes use N cores and every
#: executor computes with the same thread count (same floating-point reductions).
_WORKER_ENV = {**{v: "1" for v in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")},
               "NUMBA_THREADING_LAYER": "workqueue"}  # one thread: no need to probe TBB or OpenMP


@contextlib.contextmanager
def _worker_environment():
    """Set :data:`_WORKER_ENV` while worker processes are spawned (they inherit it), then restore."""
    saved = {k: os.environ.get(k) for k in _WORKER_ENV}
    os.environ.update(_WORKER_ENV)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


#: Scheduling order of stages, longest first, so the long poles start early (renders inherit it).
_STAGE_PRIORITY = {"distance": 0, "geometry": 1, "tracking": 2, "warmup": 3, "decode": 4}


def _priorities(tasks: Mapping[str, Task]) -> dict[str, int]:
    """Lower runs first: a stage by its kind, a render by the most urgent stage that reads it."""
    prio = {k: _STAGE_PRIORITY.get(t.params.get("stage"), 5) for k, t in tasks.items()}
    for k, t in tasks.items():
        for d in t.deps:
            prio[d] = min(prio[d], prio[k])
    return prio


def _ready(tasks, done, submitted):
    ready = [k for k, t in tasks.items() if k not in submitted and all(d in done for d in t.deps)]
    prio = _priorities(tasks)
    return sorted(ready, key=lambda k: prio[k])


def run_graph(tasks: Mapping[str, Task], executor: str = "processes", workers: int | None = None,
              scheduler: str | None = None, progress: Callable[[str, dict], None] | None = None) -> dict[str, dict]:
    """Run the graph; returns ``{task key: result}``.

    Parameters
    ----------
    tasks : mapping of key to Task
    executor : {"processes", "serial", "dask"}
        ``processes``: a local process pool (``workers`` processes, default
        the CPU count); ``serial``: in this process, in dependency order;
        ``dask``: a ``dask.distributed`` client on ``scheduler`` (an address),
        or on a new ``LocalCluster`` of ``workers`` single-threaded processes.
    progress : callable, optional
        Called as ``progress(key, result)`` when each task finishes.
    """
    done: dict[str, dict] = {}
    note = progress or (lambda k, r: None)
    if executor == "serial":
        while len(done) < len(tasks):
            for k in _ready(tasks, done, done):
                done[k] = execute_task(tasks[k], {d: done[d] for d in tasks[k].deps})
                note(k, done[k])
        return done
    if executor == "processes":
        import concurrent.futures as cf
        import multiprocessing

        n = workers or os.cpu_count() or 1
        submitted: dict = {}
        with _worker_environment(), cf.ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures: dict = {}
            while len(done) < len(tasks):
                for k in _ready(tasks, done, submitted):
                    submitted[k] = True
                    futures[pool.submit(execute_task, tasks[k], {d: done[d] for d in tasks[k].deps})] = k
                finished, _ = cf.wait(list(futures), return_when=cf.FIRST_COMPLETED)
                for f in finished:
                    k = futures.pop(f)
                    done[k] = f.result()
                    note(k, done[k])
        return done
    if executor == "dask":
        return _run_dask(tasks, workers, scheduler, note)
    raise ValueError(f"unknown executor {executor!r}")


def _dask_execute(task: Task, *deps: dict) -> dict:
    return execute_task(task, dict(zip(task.deps, deps)))


@contextlib.contextmanager
def dask_client(workers: int | None, scheduler: str | None):
    """A ``dask.distributed`` client: on ``scheduler`` when given, else on a new LocalCluster."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise input_error(None, f"cannot connect to the Dask scheduler {scheduler}: {exc}") from None
        with client:
            yield client
        return
    with _worker_environment(), LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                                             processes=True, dashboard_address=None, env=dict(_WORKER_ENV),
                                             silence_logs=40) as cluster, Client(cluster) as client:
        yield client


def _run_dask(tasks, workers, scheduler, note) -> dict[str, dict]:
    from distributed import as_completed

    import uuid

    run_id = uuid.uuid4().hex[:12]
    done: dict[str, dict] = {}
    with dask_client(workers, scheduler) as client:
        futures: dict[str, Any] = {}
        order = _topological(tasks)
        prio = _priorities(tasks)
        for k in order:
            t = tasks[k]
            futures[k] = client.submit(_dask_execute, t, *[futures[d] for d in t.deps], key=f"{k}-{run_id}",
                                       pure=False, priority=-prio[k])
        keys = {f.key: k for k, f in futures.items()}
        for fut in as_completed(list(futures.values())):
            k = keys[fut.key]
            done[k] = fut.result()
            note(k, done[k])
    return done


def _topological(tasks: Mapping[str, Task]) -> list[str]:
    order: list[str] = []
    seen: set[str] = set()
    while len(order) < len(tasks):
        ready = [k for k in _ready(tasks, seen, seen)]
        if not ready:
            raise ValueError("task graph has a cycle")
        for k in ready:
            seen.add(k)
            order.append(k)
    return order


# ---------------------------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------------------------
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
        main = done.get(f"render/{e.name}/{e.seed}",
                        {"status": "not rendered", "reason": "no stage of this scene is available"})
        entry["recording"] = {"status": main["status"], **({"reason": main["reason"]} if "reason" in main else {})}
        if main["status"] == "ok":
            entry["timing"]["render_s"] = main["render_s"]
        hold = done.get(f"render/{e.name}/{e.holdout_seed}")
        if hold is not None and hold["status"] == "ok" and e.needs_holdout:
            entry["timing"]["render_holdout_s"] = hold["render_s"]
        for key, t in tasks.items():
            if t.kind not in ("stage", "absent") or t.params["scene"] != e.name:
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


def _json_safe(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if hasattr(obj, "item") and hasattr(obj, "dtype"):
        return _json_safe(obj.item()) if getattr(obj, "ndim", 0) == 0 else _json_safe(obj.tolist())
    return obj


def write_json(path: str | os.PathLike, obj) -> None:
    """Write JSON atomically (non-finite floats as null)."""
    with atomic_output(path) as tmp:
        Path(tmp).write_text(json.dumps(_json_safe(obj), indent=2, sort_keys=False) + "\n")


# ---------------------------------------------------------------------------------------------
# baseline and verdict
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MetricSpec:
    """How a metric is judged: which direction is better and the default tolerance.

    The tolerance of a new baseline entry is ``max(abs_tol, rel_tol * |value|)``.
    """

    better: str  # "lower" or "higher"
    abs_tol: float
    rel_tol: float = 0.1


#: section -> metric -> how it is judged. Only these enter a baseline.
METRICS: dict[str, dict[str, MetricSpec]] = {
    "decode": {"rms_error_m": MetricSpec("lower", 0.002), "valid_fraction": MetricSpec("higher", 0.01, 0.0),
               "precision_m": MetricSpec("lower", 0.001)},
    "distance": {"rms_corrected_m": MetricSpec("lower", 0.002), "max_abs_corrected_m": MetricSpec("lower", 0.005),
                 "fpn_residual_rms_m": MetricSpec("lower", 0.002)},
    "warmup": {"drift_residual_rms_m": MetricSpec("lower", 0.001),
               "stable_after_abs_error_s": MetricSpec("lower", 60.0)},
    "geometry": {"reprojection_rms_px": MetricSpec("lower", 0.02),
                 **{f"{p}_abs_error": MetricSpec("lower", tol) for p, tol in
                    (("fx", 0.5), ("fy", 0.5), ("cx", 0.5), ("cy", 0.5),
                     ("k1", 0.01), ("k2", 0.01), ("p1", 0.001), ("p2", 0.001))}},
    "tracking": {"mota": MetricSpec("higher", 0.02, 0.0), "idf1": MetricSpec("higher", 0.02, 0.0),
                 "hota": MetricSpec("higher", 0.02, 0.0), "id_switches": MetricSpec("lower", 1.0, 0.2),
                 "trajectory_rmse_m": MetricSpec("lower", 0.02)},
}


def _num(v) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v)


def _section_metrics(section: str, data: dict) -> dict[str, float]:
    """The judged metrics of one result section, with derived errors (geometry, warm-up)."""
    out: dict[str, float] = {}
    for name in METRICS[section]:
        v = _num(data.get(name))
        if v is not None:
            out[name] = v
    if section == "geometry":
        for p in ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"):
            d = data.get(p)
            if isinstance(d, dict) and _num(d.get("est")) is not None and _num(d.get("true")) is not None:
                out[f"{p}_abs_error"] = abs(float(d["est"]) - float(d["true"]))
    if section == "warmup":
        a, b = _num(data.get("stable_after_s_est")), _num(data.get("stable_after_s_true"))
        if a is not None and b is not None:
            out["stable_after_abs_error_s"] = abs(a - b)
    return out


def flatten_metrics(results: dict) -> dict[str, float]:
    """Judged metrics of a results document as ``{"<scene>.<section>[.<method>].<metric>": value}``."""
    flat: dict[str, float] = {}
    for scene, entry in results.get("scenes", {}).items():
        for section in METRICS:
            data = entry.get(section)
            if not isinstance(data, dict):
                continue
            if section == "tracking":
                for method, sub in data.items():
                    if isinstance(sub, dict):
                        for m, v in _section_metrics(section, sub).items():
                            flat[f"{scene}.tracking.{method}.{m}"] = v
            else:
                for m, v in _section_metrics(section, data).items():
                    flat[f"{scene}.{section}.{m}"] = v
    return flat


def _spec_of(metric_path: str) -> MetricSpec:
    parts = metric_path.split(".")
    return METRICS[parts[1]][parts[-1]]


@dataclass(frozen=True)
class Regression:
    """One metric worse than its baseline by more than its tolerance (or gone)."""

    metric: str
    baseline: float
    value: float | None
    tolerance: float
    better: str

    def __str__(self) -> str:
        if self.value is None or not math.isfinite(self.value):
            return f"{self.metric}: missing (baseline {self.baseline:.6g})"
        return (f"{self.metric}: {self.value:.6g} vs baseline {self.baseline:.6g} "
                f"({self.better} is better, tolerance {self.tolerance:.3g})")


def load_baseline(path: str | os.PathLike) -> dict:
    """Read a baseline file: ``{"metrics": {path: {"value", "tolerance", "better"}}}``."""
    path = Path(path)
    if not path.is_file():
        raise input_error(path, "no such baseline file")
    try:
        doc = json.loads(path.read_text())
    except ValueError as exc:
        raise input_error(path, f"not valid JSON ({exc})") from None
    metrics = doc.get("metrics") if isinstance(doc, dict) else None
    if not isinstance(metrics, dict):
        raise input_error(path, "a baseline is a JSON object with a 'metrics' mapping")
    for name, m in metrics.items():
        if not isinstance(m, dict) or _num(m.get("value")) is None or _num(m.get("tolerance")) is None \
                or m.get("better") not in ("lower", "higher") or float(m["tolerance"]) < 0:
            raise input_error(path, f"metric {name!r} needs numeric 'value', 'tolerance' >= 0 and "
                                    f"'better': 'lower'|'higher'")
    return doc


def compare_baseline(results: dict, baseline: dict) -> list[Regression]:
    """Every baseline metric the results are worse on by more than its tolerance, or lack.

    A metric that a stage no longer produces (failed or not available) is a
    regression too: the baseline only holds metrics that were measured.
    """
    flat = flatten_metrics(results)
    regressions = []
    for name, m in sorted(baseline["metrics"].items()):
        base, tol, better = float(m["value"]), float(m["tolerance"]), m["better"]
        v = flat.get(name)
        if v is None or not math.isfinite(v):
            regressions.append(Regression(name, base, v, tol, better))
            continue
        worse = v > base + tol if better == "lower" else v < base - tol
        if worse:
            regressions.append(Regression(name, base, v, tol, better))
    return regressions


def make_baseline(results: dict, previous: dict | None = None) -> dict:
    """A baseline from results: every judged metric with its direction and tolerance.

    Tolerances and directions of metrics already in ``previous`` are kept;
    new ones get ``max(abs_tol, rel_tol * |value|)`` from :data:`METRICS`.
    """
    prev = (previous or {}).get("metrics", {})
    metrics = {}
    for name, v in sorted(flatten_metrics(results).items()):
        if not math.isfinite(v):
            continue
        spec = _spec_of(name)
        old = prev.get(name)
        if old:
            metrics[name] = {"value": v, "tolerance": float(old["tolerance"]), "better": old["better"]}
        else:
            metrics[name] = {"value": v, "tolerance": max(spec.abs_tol, spec.rel_tol * abs(v)),
                             "better": spec.better}
    return {"suite": results.get("suite"), "metrics": metrics}


# ---------------------------------------------------------------------------------------------
# the whole bench
# ---------------------------------------------------------------------------------------------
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


def default_cache_dir() -> Path:
    """Render cache: ``$SIMBENCH_CACHE`` or ``$XDG_CACHE_HOME/simbench`` (``~/.cache/simbench``)."""
    if os.environ.get("SIMBENCH_CACHE"):
        return Path(os.environ["SIMBENCH_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "simbench"


def run_bench(suite_path, out_dir, baseline_path=None, update_baseline: bool = False, executor: str = "processes",
              workers: int | None = None, scheduler: str | None = None, cache_dir=None, report: bool = True,
              progress: Callable[[str, dict], None] | None = None,
              unavailable: Callable[[str], str | None] | None = None) -> BenchRun:
    """Render, process, score, write ``results.json`` (+ ``report.html``), compare with the baseline.

    Parameters
    ----------
    suite_path, out_dir : path-like
    baseline_path : path-like, optional
        Baseline to compare with (and to replace with ``update_baseline``).
    update_baseline : bool
        Write a new baseline from these results (atomically) instead of judging.
    executor, workers, scheduler
        See :func:`run_graph`.
    cache_dir : path-like, optional
        Render cache (default :func:`default_cache_dir`).
    report : bool
        Also write ``report.html``.
    unavailable : callable, optional
        ``unavailable(stage)`` -> reason or None (default :func:`stage_unavailable`).
    """
    t0 = time.perf_counter()
    suite = load_suite(suite_path)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    baseline = None
    if baseline_path is not None and (not update_baseline or Path(baseline_path).is_file()):
        baseline = load_baseline(baseline_path)
    version = code_version()
    tasks = build_graph(suite, out_dir, Path(cache_dir) if cache_dir else default_cache_dir(), version, unavailable)
    done = run_graph(tasks, executor, workers, scheduler, progress)
    results = assemble_results(suite, tasks, done, out_dir)
    results_path = out_dir / "results.json"
    write_json(results_path, results)
    regressions: list[Regression] = []
    written_baseline = None
    if update_baseline:
        if baseline_path is None:
            raise input_error(None, "--update-baseline needs a baseline file (--baseline FILE)")
        write_json(baseline_path, make_baseline(results, baseline))
        written_baseline = Path(baseline_path)
    elif baseline is not None:
        regressions = compare_baseline(results, baseline)
    failures = [f"{s}/{k}: {v['reason']}" for s, e in results["scenes"].items()
                for k, v in e["stages"].items() if v["status"] == "failed"]
    run_info = {"executor": executor if not scheduler else f"dask {scheduler}",
                "workers": workers, "code_version": version, "wall_s": time.perf_counter() - t0,
                "baseline": str(baseline_path) if baseline_path else None, "failures": failures,
                "regressions": [str(r) for r in regressions], "updated_baseline": bool(written_baseline),
                "renders": {k: {"cached": r.get("cached"), "render_s": r.get("render_s")}
                            for k, r in done.items() if k.startswith("render/")}}
    write_json(out_dir / "run.json", run_info)
    report_path = None
    if report:
        from simbench.report import write_report
        recordings = {e.name: done.get(f"render/{e.name}/{e.seed}", {}).get("path") for e in suite.scenes}
        report_path = write_report(out_dir, results, run_info, baseline, recordings)
    run_info["wall_s"] = time.perf_counter() - t0
    return BenchRun(results, regressions, results_path, report_path, written_baseline, run_info["wall_s"], run_info)
