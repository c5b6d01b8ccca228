"""Checks every command makes of its output paths before it runs."""

from __future__ import annotations

from pathlib import Path

from rimproc.errors import input_error

__all__ = ["refuse_overwriting_inputs"]


def refuse_overwriting_inputs(output, *inputs, replaces_folder: bool = False) -> None:
    """InputError when ``output`` is (or resolves to) one of ``inputs`` (None entries are skipped).

    With ``replaces_folder`` (an output folder swapped in whole, such as
    TRACKS_DIR) an input inside that folder is refused as well. A calibration
    sidecar (``CAL.npz`` beside ``CAL.yaml``) counts as part of its input.
    """
    out = Path(output).resolve()
    for item in inputs:
        if item is None:
            continue
        src = Path(item).resolve()
        if src == out or (src.suffix in (".yaml", ".yml") and src.with_suffix(".npz") == out):
            raise input_error(output, f"output would overwrite the input {item}")
        if replaces_folder and out in src.parents:
            raise input_error(output, f"output folder holds the input {item}, which replacing it would delete")
