"""Score anyone's calibrations of a unit dataset (``simbench generate --units``) against the units' truth.

One calibration a unit, ``CALS_DIR/<unit>.yaml`` (or ``.yml``, ``.json``, ``.xml``), in rim's
CAL.yaml, OpenCV FileStorage or ROS camera_info form
(:func:`rimproc.calib.camera_files.read_camera_file`). Every file is scored on its camera model
against ``DIR/truth/<unit>.yaml``; a rim file with a distance model also on the unit's held-out
track lines and walls (``split: heldout`` in the manifest) with :func:`rimproc.score_distance`.

Per-unit keys (absent when the file does not allow them):

=================================  ==========================================================
``fx_error_rel``, ``fy_error_rel``  (estimate - true) / true, signed
``cx_error_px``, ``cy_error_px``    estimate - true [px], signed
``principal_point_error_px``        distance of the principal point from the true one [px]
``k1_error`` .. ``p2_error``        estimate - true (distortion coefficients)
``reprojection_truth_grid_rms_px``  RMS over a grid of pixels (every 4 px) of the distance
                                    between the pixel and the projection, through the estimated
                                    model, of its true ray [px]; ``..._max_px`` the largest
``<p>_error_sigma``                 error / the file's standard deviation, for fx, fy, cx, cy,
                                    k1, k2, p1, p2 (sigma honesty; rim files only)
``distance_rms_corrected_mm``       held-out track line, systematic error after correction:
                                    RMS over steps [mm] (``..._raw_mm`` before correction)
``distance_max_abs_corrected_mm``   the largest step's [mm]
``fpn_residual_mm``                 held-out track line's per-pixel residual RMS [mm]
``wall_error_corrected_mm``         held-out wall: mean corrected distance - true range [mm]
``wall_fpn_residual_mm``            the held-out wall's per-pixel residual RMS [mm]
=================================  ==========================================================

``aggregate`` holds, per key, ``median``, ``worst`` (the value of largest magnitude), ``n``; for
the ``_error_sigma`` keys also ``rms`` (1 when the sigmas are honest) and ``within_3_sigma``
(the share of units with ``|error| <= 3 sigma``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Callable

import numpy as np

from rimproc.errors import InputError, input_error

__all__ = ["score_dataset", "camera_errors", "find_calibration", "CALIBRATION_SUFFIXES", "GRID_STEP_PX",
           "SIGMA_PARAMETERS"]

#: File name endings tried for a unit's calibration, in order.
CALIBRATION_SUFFIXES = (".yaml", ".yml", ".json", ".xml")
#: Pixel spacing of the grid the reprojection error is taken on [px].
GRID_STEP_PX = 4
#: Parameters whose error is divided by the file's standard deviation.
SIGMA_PARAMETERS = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2")


def find_calibration(folder: Path, label: str) -> Path | None:
    """``folder/<label><suffix>`` for the first suffix of :data:`CALIBRATION_SUFFIXES` that exists."""
    for suffix in CALIBRATION_SUFFIXES:
        p = folder / f"{label}{suffix}"
        if p.is_file():
            return p
    return None


def _grid(width: int, height: int) -> np.ndarray:
    u = np.unique(np.r_[np.arange(0, width, GRID_STEP_PX), width - 1]).astype(float)
    v = np.unique(np.r_[np.arange(0, height, GRID_STEP_PX), height - 1]).astype(float)
    uu, vv = np.meshgrid(u, v)
    return np.stack([uu.ravel(), vv.ravel()], axis=-1)


def camera_errors(estimate, truth, std: dict | None = None) -> dict:
    """Errors of an estimated camera model against the true one.

    Parameters
    ----------
    estimate, truth : rimproc.calibration.CameraModel
        ``truth`` must know its image size.
    std : dict, optional
        Standard deviations of the estimate by parameter name.

    Returns
    -------
    dict
        The camera keys of the module's table.
    """
    from rimproc.camera import pixel_to_normalized, project

    ei, ti = estimate.intrinsics, truth.intrinsics
    ed, td = estimate.distortion, truth.distortion
    out = {"fx_error_rel": (ei.fx - ti.fx) / ti.fx, "fy_error_rel": (ei.fy - ti.fy) / ti.fy,
           "cx_error_px": ei.cx - ti.cx, "cy_error_px": ei.cy - ti.cy,
           "principal_point_error_px": math.hypot(ei.cx - ti.cx, ei.cy - ti.cy)}
    for k in ("k1", "k2", "p1", "p2"):
        out[f"{k}_error"] = getattr(ed, k) - getattr(td, k)
    uv = _grid(*truth.image_size)
    xy = pixel_to_normalized(uv, ti, td)
    uv_est = project(np.concatenate([xy, np.ones((len(xy), 1))], axis=1), ei, ed)
    d = np.hypot(*(uv_est - uv).T)
    out["reprojection_truth_grid_rms_px"] = float(np.sqrt(np.mean(d ** 2)))
    out["reprojection_truth_grid_max_px"] = float(d.max())
    abs_err = {"fx": ei.fx - ti.fx, "fy": ei.fy - ti.fy, "cx": out["cx_error_px"], "cy": out["cy_error_px"],
               **{k: out[f"{k}_error"] for k in ("k1", "k2", "p1", "p2")}}
    for k in SIGMA_PARAMETERS:
        s = (std or {}).get(k)
        if s is not None and s > 0:
            out[f"{k}_error_sigma"] = abs_err[k] / s
    return {k: float(v) for k, v in out.items()}


def _heldout(dataset: Path, manifest: dict, label: str) -> list[tuple[str, Path]]:
    """(scene_kind, path) of the unit's held-out recordings with reference distances (track lines, walls)."""
    from rimproc.io import open_recording

    out = []
    for e in manifest["items"]:
        if e.get("unit") != label or e.get("split") != "heldout":
            continue
        path = dataset / e["path"]
        with open_recording(path) as rec:
            kind = str(rec.attrs.get("scene_kind", ""))
        if kind in ("trackline", "wall"):
            out.append((kind, path))
    return out


def _distance_errors(cal, recordings: list[tuple[str, Path]]) -> dict:
    from rimproc.score.distance import score_distance

    lines, walls = [], []
    for kind, path in recordings:
        s = score_distance(path, cal)
        if s is not None:
            (lines if kind == "trackline" else walls).append(s)
    out = {}
    if lines:
        out["distance_rms_raw_mm"] = 1e3 * float(np.median([s["rms_raw_m"] for s in lines]))
        out["distance_rms_corrected_mm"] = 1e3 * float(np.median([s["rms_corrected_m"] for s in lines]))
        out["distance_max_abs_corrected_mm"] = 1e3 * float(np.median([s["max_abs_corrected_m"] for s in lines]))
        out["fpn_residual_mm"] = 1e3 * float(np.median([s["fpn_residual_rms_m"] for s in lines]))
    if walls:
        out["wall_error_corrected_mm"] = 1e3 * float(np.median([s["per_distance"][0][1] for s in walls]))
        out["wall_fpn_residual_mm"] = 1e3 * float(np.median([s["fpn_residual_rms_m"] for s in walls]))
    return out


def _score_unit(dataset: Path, manifest: dict, label: str, cal_path: Path) -> dict:
    from rimproc.calib.camera_files import read_camera_file

    truth = read_camera_file(dataset / manifest["truth"][label]).camera
    est = read_camera_file(cal_path)
    if est.camera.image_size is not None and tuple(est.camera.image_size) != tuple(truth.image_size):
        w, h = est.camera.image_size
        raise input_error(cal_path, f"is for {w}x{h} pixels, the unit's images are "
                                    f"{truth.image_size[0]}x{truth.image_size[1]}")
    out = {"calibration": cal_path.name, "format": est.format, **camera_errors(est.camera, truth, est.std)}
    if est.calibration is not None and est.calibration.distance is not None:
        out.update(_distance_errors(est.calibration, _heldout(dataset, manifest, label)))
    return out


def _aggregate(units: dict) -> dict:
    scored = [u for u in units.values() if "fx_error_rel" in u]
    keys = sorted({k for u in scored for k, v in u.items() if isinstance(v, float)})
    agg: dict = {"units": len(units), "scored": len(scored),
                 "missing": sorted(k for k, u in units.items() if u.get("missing")),
                 "failed": sorted(k for k, u in units.items() if "error" in u)}
    for k in keys:
        vals = np.array([u[k] for u in scored if k in u], dtype=float)
        entry = {"median": float(np.median(vals)), "worst": float(vals[np.argmax(np.abs(vals))]), "n": int(vals.size)}
        if k.endswith("_error_sigma"):
            entry["rms"] = float(np.sqrt(np.mean(vals ** 2)))
            entry["within_3_sigma"] = float(np.mean(np.abs(vals) <= 3.0))
        agg[k] = entry
    return agg


def score_dataset(dataset_dir, calibrations_dir, progress: Callable[[str, dict], None] | None = None) -> dict:
    """Score one calibration a unit against the dataset's truth.

    Parameters
    ----------
    dataset_dir : path-like
        Written by ``simbench generate --units`` (``manifest.json`` with ``truth``).
    calibrations_dir : path-like
        ``<unit>.yaml`` (``.yml``, ``.json``, ``.xml``) a unit; a unit without one is reported missing.
    progress : callable, optional
        ``progress(unit_label, unit_scores)`` after each unit.

    Returns
    -------
    dict
        ``{"units": {label: {...}}, "aggregate": {...}}`` (keys in the module documentation); a unit
        whose file cannot be read or does not fit has ``{"calibration": name, "error": line}`` and the
        others are still scored.

    Raises
    ------
    InputError
        No manifest, or one without units' truth; a calibrations folder that does not exist.
    """
    dataset, cals = Path(dataset_dir), Path(calibrations_dir)
    mpath = dataset / "manifest.json"
    if not mpath.is_file():
        raise input_error(dataset, "has no manifest.json (not a dataset of simbench generate)")
    try:
        manifest = json.loads(mpath.read_text())
    except ValueError:
        raise input_error(mpath, "is not JSON") from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("truth"), dict):
        raise input_error(mpath, "has no units' truth (generate the dataset with --units)")
    if not cals.is_dir():
        raise input_error(cals, "is not a folder of calibrations")
    units: dict = {}
    for label in sorted(manifest["truth"]):
        path = find_calibration(cals, label)
        if path is None:
            units[label] = {"missing": True}
        else:
            try:
                units[label] = _score_unit(dataset, manifest, label, path)
            except InputError as exc:
                units[label] = {"calibration": path.name, "error": str(exc)}
        if progress is not None:
            progress(label, units[label])
    return {"dataset": str(manifest.get("suite")), "units": units, "aggregate": _aggregate(units)}
