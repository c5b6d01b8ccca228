"""The render cache: renders keyed by scene content, seed, frames, renderer and the version of the render code.

:func:`code_version` hashes the code that produces recordings (simbench
without the bench's own modules, and the rimproc modules it imports), so
editing the renderer, the sensor model or the I/O invalidates cached renders
and editing the bench or a processing stage does not.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path
from typing import Callable

from simbench.renderers import DEFAULT_RENDERER, FIXED_CREATED, get_renderer

__all__ = ["code_version", "cache_key", "render_cached", "sha256_file", "default_cache_dir", "FIXED_CREATED"]

#: Modules of the bench itself (a trailing "/" names a whole package): they do not change what a
#: render produces, so they are not hashed.
_NOT_RENDER_CODE = {"simbench/bench/", "simbench/generate.py", "simbench/commands/bench.py",
                    "simbench/commands/generate.py", "simbench/dataset_card.py", "simbench/dataset_score.py",
                    "simbench/unit_truth.py", "simbench/commands/score_dataset.py",
                    "simbench/dataset_baselines.py", "simbench/commands/dataset_baselines.py"}


def _is_render_code(rel: str) -> bool:
    return not any(rel == x or (x.endswith("/") and rel.startswith(x)) for x in _NOT_RENDER_CODE)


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
    files = {f for f in sim_root.rglob("*.py") if _is_render_code(f"simbench/{f.relative_to(sim_root).as_posix()}")}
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
              renderer: str = DEFAULT_RENDERER) -> str:
    """Cache key of a render: sha256 of the scene file's content, seed, frames, code version, renderer."""
    h = hashlib.sha256()
    h.update(Path(scene_file).read_bytes())
    h.update(json.dumps({"seed": seed, "frames": frames, "code": version, "renderer": renderer or DEFAULT_RENDERER},
                        sort_keys=True).encode())
    return h.hexdigest()


def default_cache_dir() -> Path:
    """Render cache: ``$SIMBENCH_CACHE`` or ``$XDG_CACHE_HOME/simbench`` (``~/.cache/simbench``)."""
    if os.environ.get("SIMBENCH_CACHE"):
        return Path(os.environ["SIMBENCH_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "simbench"


def render_cached(scene: Path, seed: int, frames: int | None, cache_dir: Path, renderer: str = DEFAULT_RENDERER,
                  version: str | None = None, fn: Callable[..., None] | None = None) -> dict:
    """Render through the cache: reuse ``cache_dir/<key>.h5`` when present.

    Parameters
    ----------
    renderer : str
        The renderer's registered name (part of the key).
    fn : callable, optional
        The renderer function itself (default: looked up by name in this process).

    Returns
    -------
    dict
        ``{"path": str, "cached": bool, "render_s": float, "key": str}``.
    """
    from simbench.bench.stages import StageFailure

    version = version or code_version()
    key = cache_key(scene, seed, frames, version, renderer)
    out = Path(cache_dir) / f"{key[:32]}.h5"
    if out.is_file():
        return {"path": str(out), "cached": True, "render_s": 0.0, "key": key}
    out.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    (fn or get_renderer(renderer))(scene, out, seed=seed, frames=frames)
    if not out.is_file():
        raise StageFailure(f"the renderer wrote no file for {scene} (seed {seed})")
    return {"path": str(out), "cached": False, "render_s": time.perf_counter() - t0, "key": key}
