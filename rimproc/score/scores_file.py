"""SCORES.json: sections merged into an existing file's others, written atomically, strict JSON."""

from __future__ import annotations

import json
import math
from pathlib import Path

from rimproc.errors import input_error
from rimproc.io import atomic_output

__all__ = ["write_scores"]


def _strict(obj):
    """Non-finite floats as null (strict JSON parsers reject NaN)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {str(k): _strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_strict(v) for v in obj]
    return obj


def write_scores(path, sections: dict) -> Path:
    """Merge ``sections`` into SCORES.json at ``path`` (its other sections kept) and write it atomically.

    Raises
    ------
    InputError
        When ``path`` exists and is not a JSON object.
    """
    out = Path(path)
    scores = {}
    if out.exists():
        try:
            scores = json.loads(out.read_text())
        except (OSError, ValueError):
            raise input_error(out, "exists but is not a JSON scores file") from None
        if not isinstance(scores, dict):
            raise input_error(out, "exists but is not a JSON object")
    scores.update(sections)
    with atomic_output(out) as tmp:
        Path(tmp).write_text(json.dumps(_strict(scores), indent=2, allow_nan=False) + "\n")
    return out
