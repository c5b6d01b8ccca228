"""Checks every command makes of its output paths before it runs."""

from __future__ import annotations

from pathlib import Path

from rimproc.errors import input_error

__all__ = ["refuse_overwriting_inputs"]


def refuse_overwriting_inputs(output, *inputs) -> None:
    """InputError when ``output`` is (or resolves to) one of ``inputs`` (None entries are skipped)."""
    out = Path(output).resolve()
    for item in inputs:
        if item is not None and Path(item).resolve() == out:
            raise input_error(output, f"output would overwrite the input {item}")
