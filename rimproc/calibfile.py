"""Calibration files: one human-readable YAML per sensor plus an ``.npz`` sidecar for arrays.

Top-level sections (each owned by one calibration stage, see README):
``sensor``, ``image_size`` [W, H], ``intrinsics`` {fx, fy, cx, cy, skew},
``intrinsics_std``, ``distortion`` {k1, k2, p1, p2, k3}, ``distortion_std``,
``geometry`` (adjustment report), ``distance`` (cyclic-error model, FPN,
amplitude term), ``warmup`` (drift model), ``provenance`` (list of entries).
Arrays live in ``<stem>.npz`` beside the YAML; the YAML names it under
``arrays_file``. Writing merges: sections given replace those in an existing
file, the others are kept. Both files are written atomically.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Mapping

import numpy as np
import yaml

from rimproc.errors import input_error
from rimproc.io import atomic_output
from rimproc.yamlfile import load_yaml_file

__all__ = ["CalibrationFile", "read_calibration", "write_calibration_sections"]


@dataclass
class CalibrationFile:
    """A calibration read from disk: ``data`` is the YAML mapping, ``arrays`` the sidecar's arrays."""

    path: Path
    data: dict
    arrays: dict[str, np.ndarray] = field(default_factory=dict)

    def section(self, name: str) -> dict | None:
        """A top-level section, or None when the file has none of that name."""
        value = self.data.get(name)
        return value if isinstance(value, dict) else None


def read_calibration(path) -> CalibrationFile:
    """Read a calibration YAML (and its sidecar).

    Raises
    ------
    InputError
        Missing file, unreadable YAML, a top level that is not a mapping, or a
        missing/corrupt sidecar.
    """
    path = Path(path)
    data = load_yaml_file(path, "calibration")
    if not isinstance(data, dict):
        raise input_error(path, "a calibration file must hold a mapping at the top level")
    arrays: dict[str, np.ndarray] = {}
    if data.get("arrays_file"):
        side = path.parent / str(data["arrays_file"])
        try:
            with np.load(side) as z:
                arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError) as exc:
            raise input_error(side, f"cannot read calibration arrays ({exc})") from None
    return CalibrationFile(path, data, arrays)


def _plain(obj):
    """Turn numpy scalars/arrays into plain Python for yaml.safe_dump."""
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def write_calibration_sections(path, sections: Mapping[str, object], arrays: Mapping[str, np.ndarray] | None = None,
                               provenance: Mapping | None = None) -> Path:
    """Create or update a calibration file.

    Parameters
    ----------
    path : path-like
        The YAML file.
    sections : mapping
        Top-level sections to write; each replaces the section of that name.
    arrays : mapping of str to ndarray, optional
        Arrays to store in (or update in) the ``.npz`` sidecar.
    provenance : mapping, optional
        One provenance entry (inputs, command, ...); date and software version are added.

    Returns
    -------
    Path
        ``path``.
    """
    from rimproc import __version__

    path = Path(path)
    old = read_calibration(path) if path.exists() else CalibrationFile(path, {}, {})
    data = dict(old.data)
    data.update(_plain(dict(sections)))
    all_arrays = dict(old.arrays)
    all_arrays.update(arrays or {})
    if provenance is not None:
        entry = dict(_plain(dict(provenance)))
        entry.setdefault("date", datetime.now(timezone.utc).isoformat(timespec="seconds"))
        entry.setdefault("software", f"rimproc {__version__}")
        data["provenance"] = list(data.get("provenance") or []) + [entry]
    if all_arrays:
        side = path.with_suffix(".npz")
        data["arrays_file"] = side.name
        buf = io.BytesIO()
        np.savez_compressed(buf, **all_arrays)
        with atomic_output(side) as tmp:
            tmp.write_bytes(buf.getvalue())
    with atomic_output(path) as tmp:
        tmp.write_text(yaml.safe_dump(data, sort_keys=False))
    return path
