"""Geometry scores: an estimated calibration against the recording's true camera (SCORES.json ``geometry``)."""

from __future__ import annotations


from rimproc.errors import input_error

__all__ = ["score_geometry", "GEOMETRY_PARAMETERS"]

#: Parameters scored (DESIGN.md "Result files").
GEOMETRY_PARAMETERS = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2")


def _entries(report: dict, truth: dict, path) -> dict:
    out = {}
    for name in GEOMETRY_PARAMETERS:
        entry = report.get(name)
        if not isinstance(entry, dict) or "est" not in entry:
            raise input_error(path, f"geometry section lacks {name} {{est, std}}")
        out[name] = {"est": float(entry["est"]), "std": None if entry.get("std") is None else float(entry["std"]),
                     "true": truth.get(name)}
    out["reprojection_rms_px"] = report.get("reprojection_rms_px")
    out["object_point_std_m"] = report.get("object_point_std_m")
    out["significant"] = report.get("significant")
    return out


def score_geometry(recording, calibration_file) -> dict | None:
    """Compare a geometric calibration with the truth of a simulated LED-field recording.

    Parameters
    ----------
    recording : path or rimproc.io.Recording
        Recording with ``/truth/targets`` and the true camera in ``/truth/sensor`` attributes.
    calibration_file : path-like or Calibration
        Output of ``rimproc calibrate geometry`` (its ``geometry`` section).

    Returns
    -------
    dict or None
        ``{fx, fy, cx, cy, k1, k2, p1, p2: {est, std, true}, reprojection_rms_px,
        object_point_std_m: [sx, sy, sz], significant: [names], opencv: {same keys}}``
        (plus ``range_augmented`` when the calibration has one); None when the
        recording has no ``/truth/targets``.
    """
    from rimproc.calibration import Calibration
    from rimproc.io import Recording, open_recording

    cal = Calibration.coerce(calibration_file)
    own = not isinstance(recording, Recording)
    rec = open_recording(recording) if own else recording
    try:
        if rec.truth is None or "targets" not in rec.truth:
            return None
        attrs = rec.truth["sensor"].attrs if "sensor" in rec.truth else {}
        truth = {k: float(attrs[k]) for k in GEOMETRY_PARAMETERS if k in attrs}
        if not {"fx", "fy", "cx", "cy"} <= set(truth):
            raise input_error(rec.path, "truth/sensor lacks the true intrinsics fx, fy, cx, cy")
        for k in ("k1", "k2", "p1", "p2"):
            truth.setdefault(k, 0.0)
    finally:
        if own:
            rec.close()
    geo = cal.section("geometry")
    if geo is None:
        raise input_error(cal.path, "has no geometry section (run rimproc calibrate geometry)")
    out = _entries(geo, truth, cal.path)
    if isinstance(geo.get("opencv"), dict):
        out["opencv"] = _entries(geo["opencv"], truth, cal.path)
    if isinstance(geo.get("range_augmented"), dict):
        out["range_augmented"] = _entries(geo["range_augmented"], truth, cal.path)
    return out
