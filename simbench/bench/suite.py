"""Suite files: the scenes a bench run renders and the stages that process each.

A *suite* (YAML) has a ``name``, optional ``frames`` (default for every
scene), optional ``seeds`` (how many seeds every scene runs at, default 1),
optional ``renderer`` (a name of :mod:`simbench.renderers`, default
``simbench``) and ``scenes``: entries naming a scene file (or an existing
recording), seed, frame count, the *stages* that process it (``decode``,
``distance``, ``warmup``, ``geometry``, ``tracking``) and how stages combine
(``wall``, ``calibration_from``, ``holdout_seed``, tracking ``methods``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rimproc.errors import input_error

__all__ = ["SceneEntry", "Suite", "load_suite", "STAGES", "TRACKING_METHODS", "HOLDOUT_SEED_OFFSET", "SPLITS"]

#: Stage names a scene entry may ask for.
STAGES = ("decode", "distance", "warmup", "geometry", "tracking")
#: Tracking methods (``TrackerParams.method`` of rimproc).
TRACKING_METHODS = ("condensation", "threshold")
#: Offset added to a scene's seed for the held-out recording a calibration is scored on.
HOLDOUT_SEED_OFFSET = 1000

_SUITE_KEYS = {"name", "description", "frames", "seeds", "renderer", "scenes"}
_SCENE_KEYS = {"name", "scene", "recording", "seed", "seeds", "frames", "stages", "methods", "holdout_seed",
               "wall", "calibration_from", "description", "split"}
#: What a dataset entry is for (``simbench generate``): recordings a method may fit on, or is scored on.
SPLITS = ("fit", "heldout")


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
        Render seed.
    frames : int or None
        First N frames or stations only; None for all.
    stages : tuple of str
        Stages to run, from :data:`STAGES`.
    methods : tuple of str
        Tracking methods (``tracking`` stage).
    holdout_seed : int
        Seed of the held-out recording calibrations are scored on.
    wall : str or None
        Name of another entry whose recording is the wall of the distance calibration.
    calibration_from : str or None
        Name of another entry whose calibration tracking uses.
    seeds : int
        Number of seeds the entry runs at: ``seed, seed + 1, ...`` (held-out
        recordings at ``holdout_seed, holdout_seed + 1, ...``); a recording
        entry runs once.
    split : {"fit", "heldout"}
        In a dataset (``simbench generate``): whether calibration methods may fit on the entry's
        recordings or are scored on them (held-out entries render at seed + 1000).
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
    seeds: int = 1
    split: str = "fit"

    def seed_list(self, count: int | None = None, offset: int = 0) -> list[tuple[int, int]]:
        """``(seed, holdout_seed)`` of each run: ``count`` (default :attr:`seeds`) runs, seeds shifted by ``offset``."""
        n = 1 if self.recording is not None else (self.seeds if count is None else count)
        return [(self.seed + offset + k, self.holdout_seed + offset + k) for k in range(n)]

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
    renderer: str = "simbench"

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
        optional ``renderer`` (a registered renderer's name, see
        :mod:`simbench.renderers`; default ``simbench``), and ``scenes``: a list of mappings with ``name``,
        ``scene`` (path relative to the suite file) or ``recording``, and
        optional ``seed``, ``seeds``, ``frames``, ``stages``, ``methods``, ``holdout_seed``,
        ``wall``, ``calibration_from``, ``split``.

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
    from simbench.renderers import DEFAULT_RENDERER, renderer_names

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
    default_seeds = _int(path, "seeds", doc.get("seeds", 1), 1)
    renderer = doc.get("renderer", DEFAULT_RENDERER)
    if not isinstance(renderer, str) or renderer not in renderer_names():
        raise input_error(path, f"renderer {renderer!r} is not a registered renderer; renderers: {renderer_names()}")
    entries: list[SceneEntry] = []
    for i, raw in enumerate(scenes):
        entries.append(_parse_entry(path, i, raw, default_frames, default_seeds))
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


def _parse_entry(path: Path, i: int, raw: Any, default_frames: int | None, default_seeds: int = 1) -> SceneEntry:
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
    seeds = _int(path, f"{where}.seeds", raw.get("seeds", default_seeds), 1)
    if abs(holdout - seed) < seeds:
        raise input_error(path, f"{where}: the seeds {seed}..{seed + seeds - 1} and the held-out seeds "
                                f"{holdout}..{holdout + seeds - 1} overlap")
    for key in ("wall", "calibration_from"):
        if raw.get(key) is not None and not isinstance(raw[key], str):
            raise input_error(path, f"{where}: {key} must be a scene name")
    split = raw.get("split", "fit")
    if split not in SPLITS:
        raise input_error(path, f"{where}: split must be one of {list(SPLITS)}, got {split!r}")
    return SceneEntry(name=name, scene=file_ if scene is not None else None,
                      recording=file_ if recording is not None else None, seed=seed, frames=frames,
                      stages=tuple(dict.fromkeys(stages)), methods=tuple(dict.fromkeys(methods)),
                      holdout_seed=holdout, wall=raw.get("wall"), calibration_from=raw.get("calibration_from"),
                      seeds=seeds, split=split)

