"""Batch pipelines: the stage table, PIPE.yaml parsing and validation, and each stage's command line.

A pipeline file lists stages in order, each a name or a one-key mapping of
name to options::

    stages:
      - import: {kind: rosbag, distance_topic: /tof/depth}
      - decode
      - correct: {calibration: cal.yaml}
      - calibrate distance: {wall: wall.h5}
      - track: {method: condensation}
      - score

Every stage runs an existing ``rimproc`` command in-process; the stage table
says which command, what it reads (the current recording, the calibration
and tracks made by earlier stages) and what it writes into the input's
output folder. Options become ``--option value`` arguments of that command
(underscores become dashes, ``true`` a bare flag); a string option naming an
existing file relative to the pipeline file (or else to the current
folder) is made absolute. A stage whose
command this installation lacks, an unknown option, or a stage whose inputs
no earlier stage provides is refused before anything runs.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import io
import json
from dataclasses import dataclass, field
from pathlib import Path

from rimproc.errors import input_error

__all__ = ["StageSpec", "STAGES", "Stage", "Pipeline", "load_pipeline", "stage_argv", "cli_parser",
           "command_exists", "accepts_option", "needs_recording_input", "check_input", "file_digest"]


@dataclass(frozen=True)
class StageSpec:
    """One row of the stage table.

    Attributes
    ----------
    command : tuple of str
        The ``rimproc`` command words (``("calibrate", "distance")``).
    produces : str
        ``recording`` (becomes the current recording), ``calibration``, ``tracks`` or ``scores``.
    output : str
        File or folder name written in the input's output folder.
    reads : tuple of str
        What the stage needs: ``input`` (the batch input itself), ``recording``
        (the input or an earlier stage's), and ``calibration`` / ``tracks``
        (an option of that name or an earlier stage's output; ``"a or b"`` for
        either). The track stage also uses an earlier calibration when there is one.
    """

    command: tuple[str, ...]
    produces: str
    output: str
    reads: tuple[str, ...] = ("recording",)


#: The stages a pipeline may name.
STAGES: dict[str, StageSpec] = {
    "import": StageSpec(("import",), "recording", "recording.h5", ("input",)),
    "decode": StageSpec(("decode",), "recording", "decoded.h5"),
    "correct": StageSpec(("correct",), "recording", "corrected.h5", ("recording", "calibration")),
    "calibrate distance": StageSpec(("calibrate", "distance"), "calibration", "calibration.yaml"),
    "calibrate warmup": StageSpec(("calibrate", "warmup"), "calibration", "calibration.yaml"),
    "calibrate geometry": StageSpec(("calibrate", "geometry"), "calibration", "calibration.yaml"),
    "track": StageSpec(("track",), "tracks", "tracks"),
    "score": StageSpec(("score",), "scores", "scores.json", ("recording", "tracks or calibration")),
}


@dataclass(frozen=True)
class Stage:
    """A validated pipeline stage: its name, table row and command-line options."""

    name: str
    spec: StageSpec
    options: tuple[tuple[str, object], ...] = ()
    output: str = ""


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


@functools.lru_cache(maxsize=1)
def cli_parser():
    """The ``rimproc`` argument parser (built once per process and cached)."""
    from rimproc.cli import build_parser

    return build_parser()


def _subparser(parser, words: tuple[str, ...]):
    """The argparse sub-parser for command words, or None when the command does not exist."""
    import argparse

    p = parser
    for w in words:
        subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs or w not in subs[0].choices:
            return None
        p = subs[0].choices[w]
    return p


def command_exists(words: tuple[str, ...]) -> bool:
    """Whether ``rimproc <words>`` is a command of this installation."""
    return _subparser(cli_parser(), words) is not None


def accepts_option(words: tuple[str, ...], option: str) -> bool:
    """Whether the command ``rimproc <words>`` takes ``option`` (e.g. ``--quiet``)."""
    p = _subparser(cli_parser(), words)
    return p is not None and option in p._option_string_actions


def _option_args(options: tuple[tuple[str, object], ...], skip: tuple[str, ...] = ()) -> list[str]:
    args: list[str] = []
    for key, value in options:
        if key in skip or value is None or value is False:
            continue
        flag = "--" + key.replace("_", "-")
        if value is True:
            args.append(flag)
        elif isinstance(value, (list, tuple)):
            args += [flag] + [str(v) for v in value]
        else:
            args.append(f"{flag}={value}")
    return args


def stage_argv(stage: Stage, ctx: dict, out_dir: Path, quiet: bool = True) -> list[str]:
    """The ``rimproc`` argument list that runs ``stage``.

    Parameters
    ----------
    stage : Stage
    ctx : dict
        What earlier stages made: ``input``, ``recording``, ``calibration``, ``tracks`` (paths or None).
    out_dir : Path
        The folder the stage writes into.
    quiet : bool
        Pass ``--quiet`` when the command takes it.
    """
    spec = stage.spec
    opts = dict(stage.options)
    out = str(out_dir / stage.output)
    words = list(spec.command)
    if spec.command == ("import",):
        argv = ["import", str(opts["kind"]), str(ctx["input"]), "-o", out] + _option_args(stage.options, ("kind",))
    elif spec.command == ("correct",):
        cal = opts.get("calibration") or ctx.get("calibration")
        argv = ["correct", str(ctx["recording"]), "--calibration", str(cal), "-o", out] + \
            _option_args(stage.options, ("calibration",))
    elif spec.command == ("track",):
        cal = opts.get("calibration") or ctx.get("calibration")
        argv = ["track", str(ctx["recording"])] + (["--calibration", str(cal)] if cal else []) + ["-o", out] + \
            _option_args(stage.options, ("calibration",))
    elif spec.command == ("score",):
        # what to score: an option names it; else this pipeline's tracks, else its calibration
        if opts.get("tracks"):
            ref = ["--tracks", str(opts["tracks"])]
        elif opts.get("calibration"):
            ref = ["--calibration", str(opts["calibration"])]
        elif ctx.get("tracks"):
            ref = ["--tracks", str(ctx["tracks"])]
        else:
            ref = ["--calibration", str(ctx.get("calibration"))]
        argv = ["score", str(ctx["recording"])] + ref + ["-o", out] + \
            _option_args(stage.options, ("tracks", "calibration"))
    else:
        argv = words + [str(ctx["recording"]), "-o", out] + _option_args(stage.options)
    words = ("import", str(opts["kind"])) if spec.command == ("import",) else spec.command
    if quiet and accepts_option(words, "--quiet") and "--quiet" not in argv:
        argv.append("--quiet")
    return argv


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


def _check_argv(stage: Stage, ctx: dict, path: Path, index: int) -> None:
    """Parse the stage's command line with stand-in paths; refuse unknown options in one line."""
    argv = stage_argv(stage, ctx, Path("OUT"), quiet=True)
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            cli_parser().parse_args(argv)
        except SystemExit:
            msg = err.getvalue().strip().splitlines()
            detail = msg[-1] if msg else "invalid options"
            detail = detail.split(": error: ", 1)[-1] if ": error: " in detail else detail.split(": ", 1)[-1]
            raise input_error(path, f"stage {index + 1} ({stage.name}): {detail}") from None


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
        unknown stage, a stage whose command does not exist in this
        installation, unknown options, or inputs no earlier stage provides.
    """
    from rimproc.yamlfile import load_yaml_file

    path = Path(path)
    data = load_yaml_file(path, "pipeline")
    if not isinstance(data, dict) or not isinstance(data.get("stages"), list) or not data["stages"]:
        raise input_error(path, "expected a mapping with a non-empty 'stages' list")
    unknown = sorted(set(data) - {"stages", "description"})
    if unknown:
        raise input_error(path, f"unknown top-level key {unknown[0]!r} (expected 'stages', 'description')")
    base = path.parent
    stages: list[Stage] = []
    used_outputs: set[str] = set()
    have = {"input": True, "recording": False, "calibration": False, "tracks": False}
    ctx = {"input": "INPUT", "recording": "REC.h5", "calibration": None, "tracks": None}
    extra_files: list[str] = []
    for i, item in enumerate(data["stages"]):
        name, opts = _parse_stage_item(item, i, path)
        if name not in STAGES:
            raise input_error(path, f"stage {i + 1}: unknown stage {name!r} (known: {', '.join(STAGES)})")
        spec = STAGES[name]
        if not command_exists(spec.command):
            raise input_error(path, f"stage {i + 1}: stage {name!r} needs the command "
                                    f"'rimproc {' '.join(spec.command)}', which this installation does not have")
        opts = {str(k): _resolve(v, base) for k, v in opts.items()}
        for v in opts.values():
            for item_v in (v if isinstance(v, list) else [v]):
                if isinstance(item_v, str) and Path(item_v).is_absolute() and Path(item_v).is_file():
                    extra_files.append(item_v)
        if spec.command == ("import",) and "kind" not in opts:
            raise input_error(path, f"stage {i + 1} (import): needs the option 'kind' (rosbag, k4a, images or npz)")
        if i > 0 and spec.command == ("import",):
            raise input_error(path, f"stage {i + 1} (import): import can only be the first stage")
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
        stage = Stage(name, spec, tuple(opts.items()), output)
        _check_argv(stage, ctx, path, i)
        stages.append(stage)
        have[spec.produces] = True
        if spec.produces in ("recording", "calibration", "tracks"):
            ctx[spec.produces] = f"OUT/{output}"
    canon = json.dumps({"stages": [[s.name, [list(kv) for kv in s.options], s.output] for s in stages],
                        "files": {f: file_digest(Path(f)) for f in sorted(set(extra_files))}},
                       sort_keys=True, default=str)
    digest = hashlib.sha256(canon.encode()).hexdigest()
    return Pipeline(path, tuple(stages), digest, str(data.get("description", "")), tuple(sorted(set(extra_files))))


def needs_recording_input(pipeline: Pipeline) -> bool:
    """Whether the inputs must be recordings (no import stage first)."""
    return pipeline.stages[0].spec.command != ("import",)


def check_input(pipeline: Pipeline, path: Path) -> None:
    """Refuse an input the pipeline cannot start from (raised per input, not for the batch)."""
    if not path.exists():
        raise input_error(path, "no such file or folder")
    if needs_recording_input(pipeline) and not (path.is_file() and path.suffix in (".h5", ".hdf5")):
        raise input_error(path, "is not a recording (.h5); start the pipeline with an import stage")

