"""The renderers the bench and ``simbench generate`` can use, by name.

A suite names its renderer with ``renderer: NAME`` (default ``simbench``, the
ray-casting renderer of :mod:`simbench.render`). A renderer is a function
``fn(scene_path, out_path, *, seed, frames)`` that writes one recording with
ground truth (atomically); the same scene, seed and frames must give the same
bytes. Another renderer (a test's analytic one, say) is added in-process with
:func:`register_renderer` before the suite is run; the bench hands the
function itself to its workers, so it must be a module-level function of an
importable module.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

__all__ = ["Renderer", "register_renderer", "get_renderer", "renderer_names", "render_simbench",
           "DEFAULT_RENDERER", "FIXED_CREATED"]

Renderer = Callable[..., None]

#: Name of the default renderer.
DEFAULT_RENDERER = "simbench"

#: ``created`` attribute of the recordings the bench and ``generate`` render: fixed, so one
#: scene, seed and code version give byte-identical files everywhere.
FIXED_CREATED = "1970-01-01T00:00:00+00:00"


def render_simbench(scene_path, out_path, *, seed: int | None = None, frames: int | None = None,
                    unit: int | None = None) -> None:
    """The simbench renderer: :func:`simbench.render.render_scene` of the scene file, ``created`` fixed.

    ``unit`` renders camera unit N of the scene's preset (:mod:`simbench.units`); renderers that do
    not take it cannot make unit datasets.
    """
    from simbench.render import render_scene
    from simbench.scene import load_scene

    render_scene(load_scene(scene_path), Path(out_path), frames=frames, seed=seed, created=FIXED_CREATED,
                 progress=False, unit=unit)


_RENDERERS: dict[str, Renderer] = {DEFAULT_RENDERER: render_simbench}


def register_renderer(name: str, fn: Renderer) -> None:
    """Make ``fn`` the renderer a suite names with ``renderer: <name>`` (replacing one of that name).

    Parameters
    ----------
    name : str
        A non-empty word.
    fn : callable
        ``fn(scene_path, out_path, *, seed, frames)``; a module-level function
        (it is pickled by reference to worker processes).
    """
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"a renderer name is a non-empty string, got {name!r}")
    if not callable(fn):
        raise TypeError(f"renderer {name!r} is not callable: {fn!r}")
    _RENDERERS[name] = fn


def renderer_names() -> list[str]:
    """Names of the registered renderers, sorted."""
    return sorted(_RENDERERS)


def get_renderer(name: str | None = None) -> Renderer:
    """The renderer registered as ``name`` (default :data:`DEFAULT_RENDERER`); KeyError when unknown."""
    return _RENDERERS[name or DEFAULT_RENDERER]
