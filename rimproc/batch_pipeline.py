"""Batch pipelines: PIPE.yaml parsing and validation against the stage table.

A pipeline file lists stages in order, each a name or a one-key mapping of
name to options::

    stages:
      - import: {kind: rosbag, distance_topic: /tof/depth}
      - decode
      - correct: {calibration: cal.yaml}
      - calibrate distance: {wall: wall.h5}
      - track: {method: condensation}
      - score

Every stage is a rimproc library call (:mod:`rimproc.batch_stages`): the
stage table says which function, what it reads (the current recording, the
calibration and tracks made by earlier stages) and what it writes into the
input's output folder, and which options it takes. A string option naming an
existing file relative to the pipeline file (or else to the current folder)
is made absolute. An unknown stage or option, an option of the wrong type, a
missing file, or a stage whose inputs no earlier stage provides is refused
before anything runs, in one line naming the file, the stage and the problem.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rimproc.batch_stages import STAGES, Option, StageSpec
from rimproc.errors import InputError, input_error

__all__ = ["StageSpec", "STAGES", "Stage", "Pipeline", "load_pipeline", "needs_recording_input", "check_input",
           "file_digest", "option_value"]


@dataclass(frozen=True)
class Stage:
    """A validated pipeline stage: its name, table row, options as written (paths resolved) and as typed values."""

    name: str
    spec: StageSpec
    options: tuple[tuple[str, object], ...] = ()
    output: str = ""
    values: tuple[tuple[str, object], ...] = ()

    def kwargs(self) -> dict[str, Any]:
        """The typed option values, as the stage function takes them."""
        return dict(self.values)


@dataclass(frozen=True)
class Pipeline:
    """A validated pipeline: its stages and a digest of everything that shapes its outputs."""

    path: Path
    stages: tuple[Stage, ...]
    digest: str = ""
    description: str = ""
    extra_files: tuple[str, ...] = field(default=())

    def stage_list(self) -> list[dict]:
        """The stages as ``[{name: options}]`` (for the summary)."""
        return [{s.name: dict(s.options)} for s in self.stages]


def _parse_stage_item(item, index: int, path: Path) -> tuple[str, dict]:
    where = f"stage {index + 1}"
    if isinstance(item, str):
        return item.strip(), {}
    if isinstance(item, dict) and len(item) == 1:
        name, opts = next(iter(item.items()))
        if opts is None:
            opts = {}
        if not isinstance(opts, dict):
            raise input_error(path, f"{where} ({name}): options must be a mapping, got {type(opts).__name__}")
        return str(name).strip(), dict(opts)
    raise input_error(path, f"{where}: expected a stage name or a one-key mapping 'name: {{options}}'")


def _resolve(value, base: Path):
    """Make a string option that names an existing file relative to the pipeline file absolute."""
    if isinstance(value, str) and value and not value.startswith("-"):
        p = Path(value)
        for cand in ([p] if p.is_absolute() else [base / p, Path.cwd() / p]):
            if cand.exists():
                return str(cand.resolve())
    if isinstance(value, list):
        return [_resolve(v, base) for v in value]
    return value


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def option_value(name: str, option: Option, value):
    """The typed value of one option, or ValueError saying what it must be."""
    kind = option.kind
    if kind == "bool":
        if not isinstance(value, bool):
            raise ValueError(f"option {name!r} must be true or false, got {value!r}")
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"option {name!r} must be an integer, got {value!r}")
        return value
    if kind == "float":
        if not _is_number(value):
            raise ValueError(f"option {name!r} must be a number, got {value!r}")
        return float(value)
    if kind == "numbers":
        return _numbers(name, value)
    if kind == "scale":
        return _scale(name, value)
    if not isinstance(value, str) or not value:
        raise ValueError(f"option {name!r} must be a non-empty string, got {value!r}")
    if option.choices and value not in option.choices:
        raise ValueError(f"option {name!r} must be one of {', '.join(option.choices)}, got {value!r}")
    if kind == "path" and not Path(value).exists():
        raise ValueError(f"option {name!r}: no such file or folder {value!r}")
    return value


def _numbers(name: str, value) -> tuple[float, ...]:
    items = value.split(",") if isinstance(value, str) else value
    try:
        if not isinstance(items, list) or any(isinstance(v, bool) for v in items):
            raise ValueError
        return tuple(float(v) for v in items if not (isinstance(v, str) and not v.strip()))
    except (TypeError, ValueError):
        raise ValueError(f"option {name!r} must be numbers (a list or a comma-separated string), "
                         f"got {value!r}") from None


def _scale(name: str, value) -> float:
    from rimproc.importers.common import parse_scale

    if _is_number(value) and value > 0:
        return float(value)
    if isinstance(value, str):
        try:
            return parse_scale(value)
        except InputError as exc:
            raise ValueError(f"option {name!r}: {exc}") from None
    raise ValueError(f"option {name!r} must be a positive number, a fraction or 'tum', got {value!r}")


def _check_options(name: str, spec: StageSpec, opts: dict, path: Path, index: int) -> tuple:
    """The typed values of a stage's options; refuses unknown, missing and ill-typed ones in one line."""
    where = f"stage {index + 1} ({name})"
    if spec.variant_of is not None:
        kinds = list(spec.variants)
        if spec.variant_of not in opts:
            raise input_error(path, f"{where}: needs the option {spec.variant_of!r} "
                                    f"({', '.join(kinds[:-1])} or {kinds[-1]})")
        if opts[spec.variant_of] not in kinds:
            raise input_error(path, f"{where}: option {spec.variant_of!r} must be one of {', '.join(kinds)}, "
                                    f"got {opts[spec.variant_of]!r}")
    allowed = spec.options_for(opts)
    for key in opts:
        if key not in allowed:
            raise input_error(path, f"{where}: unknown option {key!r} "
                                    f"(options: {', '.join(sorted(allowed)) or 'none'})")
    for key, option in allowed.items():
        if option.required and key not in opts:
            raise input_error(path, f"{where}: needs the option {key!r}")
    values = []
    for key, value in opts.items():
        if value is None:
            continue
        try:
            values.append((key, option_value(key, allowed[key], value)))
        except ValueError as exc:
            raise input_error(path, f"{where}: {exc}") from None
    return tuple(values)


def file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def load_pipeline(path) -> Pipeline:
    """Read and validate a pipeline file.

    Raises
    ------
    InputError
        One line naming the file, the stage and the problem: unreadable YAML,
        unknown stage, unknown, missing or ill-typed options, files the
        options name that do not exist, or inputs no earlier stage provides.
    """
    from rimproc.yamlfile import load_yaml_file

    path = Path(path)
    data = load_yaml_file(path, "pipeline")
    if not isinstance(data, dict) or not isinstance(data.get("stages"), list) or not data["stages"]:
        raise input_error(path, "expected a mapping with a non-empty 'stages' list")
    unknown = sorted(set(data) - {"stages", "description"})
    if unknown:
        raise input_error(path, f"unknown top-level key {unknown[0]!r} (expected 'stages', 'description')")
    stages: list[Stage] = []
    used_outputs: set[str] = set()
    have = {"input": True, "recording": False, "calibration": False, "tracks": False}
    extra_files: list[str] = []
    for i, item in enumerate(data["stages"]):
        name, opts = _parse_stage_item(item, i, path)
        if name not in STAGES:
            raise input_error(path, f"stage {i + 1}: unknown stage {name!r} (known: {', '.join(STAGES)})")
        spec = STAGES[name]
        if i > 0 and "input" in spec.reads:
            raise input_error(path, f"stage {i + 1} ({name}): {name} can only be the first stage")
        opts = {str(k): _resolve(v, path.parent) for k, v in opts.items()}
        values = _check_options(name, spec, opts, path, i)
        for v in opts.values():
            for item_v in (v if isinstance(v, list) else [v]):
                if isinstance(item_v, str) and Path(item_v).is_absolute() and Path(item_v).is_file():
                    extra_files.append(item_v)
        for need in spec.reads:
            if need in ("input", "recording"):
                continue
            alternatives = need.split(" or ")
            if not any(opts.get(a) or have[a] for a in alternatives):
                raise input_error(path, f"stage {i + 1} ({name}): needs {need} (the option "
                                        f"{' or '.join(repr(a) for a in alternatives)}, or an earlier stage "
                                        "that makes it)")
        output = spec.output
        if spec.produces != "calibration" and output in used_outputs:
            stem, dot, ext = output.partition(".")
            output = f"{stem}_{i + 1}{dot}{ext}"
        used_outputs.add(output)
        stages.append(Stage(name, spec, tuple(opts.items()), output, values))
        have[spec.produces] = True
    canon = json.dumps({"stages": [[s.name, [list(kv) for kv in s.options], s.output] for s in stages],
                        "files": {f: file_digest(Path(f)) for f in sorted(set(extra_files))}},
                       sort_keys=True, default=str)
    digest = hashlib.sha256(canon.encode()).hexdigest()
    return Pipeline(path, tuple(stages), digest, str(data.get("description", "")), tuple(sorted(set(extra_files))))


def needs_recording_input(pipeline: Pipeline) -> bool:
    """Whether the inputs must be recordings (no import stage first)."""
    return "input" not in pipeline.stages[0].spec.reads


def check_input(pipeline: Pipeline, path: Path) -> None:
    """Refuse an input the pipeline cannot start from (raised per input, not for the batch)."""
    if not path.exists():
        raise input_error(path, "no such file or folder")
    if needs_recording_input(pipeline) and not (path.is_file() and path.suffix in (".h5", ".hdf5")):
        raise input_error(path, "is not a recording (.h5); start the pipeline with an import stage")
