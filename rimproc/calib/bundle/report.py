"""Plain-number reports of adjustment results (calibration-file ``geometry`` section)."""

from __future__ import annotations

import numpy as np

from rimproc.calib.bundle.solution import ADDITIONAL_PARAMETERS, BundleSolution
from rimproc.calib.bundle.opencv_peer import OpenCVSolution

__all__ = ["solution_report", "opencv_report", "calibration_sections", "REPORT_NAMES"]

#: Parameters reported under ``geometry`` (DESIGN.md result keys) plus skew and k3.
REPORT_NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "skew")
#: What the two RMS figures are (written next to them).
RMS_NOTE = ("reprojection_rms_point_px: RMS over the image points of the residual's length (OpenCV's "
            "calibrateCamera figure); reprojection_rms_px: RMS over the 2N coordinates (sqrt 2 smaller)")


def solution_report(sol: BundleSolution, significance_level: float = 0.05) -> dict:
    """The adjustment as plain numbers: each parameter {est, std[, t, significant]}, precision, network.

    Parameters
    ----------
    sol : BundleSolution
    significance_level : float
        Level used for the t-tests (for the record).

    Returns
    -------
    dict
        Keys: every name of REPORT_NAMES -> {est, std} (tested parameters
        also t and significant, fixed ones ``fixed: true``),
        ``reprojection_rms_point_px`` (per point, as OpenCV), ``reprojection_rms_px`` (per coordinate),
        ``targets`` ("known", "known with priors" or "free network"), ``station_rms_px`` (per station), ``sigma0``, ``sigma0_px``, ``redundancy``,
        ``t_critical``, ``significance_level``, ``significant``, ``fixed``,
        ``object_point_std_m`` [sx, sy, sz] (z = board normal, the depth
        direction of the network), ``relative_accuracy`` [Nx, Ny, Nz] (1:N =
        board extent / std), ``correlation`` {names, matrix}, ``iterations``,
        ``seconds``, ``image_weights`` ("equal", "given sigmas" or "variance
        components": how the image observations were weighted), with
        ``variance_components`` (:mod:`rimproc.calib.bundle.vce`) when they were
        estimated; range-augmented solutions add ``range_offset_m`` and
        ``range_scale`` {est, std}, ``range_rms_m`` and ``range_sigma_m`` (a-posteriori
        precision of one range, from the variance components).
    """
    out: dict = {}
    for name in REPORT_NAMES:
        entry = {"est": sol.params.get(name, 0.0), "std": sol.std.get(name, 0.0)}
        if name in ADDITIONAL_PARAMETERS or name in sol.tested or name not in sol.names:
            if name in sol.fixed or name not in sol.names:
                entry["fixed"] = True
            else:
                entry["t"] = sol.t_statistic[name]
                entry["significant"] = name in sol.significant
        out[name] = entry
    out.update({
        "reprojection_rms_point_px": sol.reprojection_rms_point_px,
        "reprojection_rms_px": sol.reprojection_rms_px,
        "rms_note": RMS_NOTE,
        "targets": ("free network" if not sol.known_targets else "known" if sol.target_sigma_m is None
                    else "known with priors"),
        "station_rms_px": [float(v) for v in sol.station_rms_px],
        "sigma0": sol.sigma0,
        "sigma0_px": sol.sigma0_px,
        "redundancy": sol.redundancy,
        "t_critical": sol.t_critical,
        "significance_level": significance_level,
        "significant": list(sol.significant),
        "fixed": sorted(set(sol.fixed) | {n for n in REPORT_NAMES if n not in sol.names}),
        "object_point_std_m": [float(v) for v in sol.object_point_std_m],
        "object_point_axes": "x, y in the board plane; z = board normal (depth)",
        "relative_accuracy": (None if not np.all(np.isfinite(sol.relative_accuracy))
                              else [float(v) for v in sol.relative_accuracy]),
        "correlation": {"names": list(sol.names), "matrix": np.round(sol.correlation, 6).tolist()},
        "iterations": sol.iterations,
        "seconds": sol.seconds,
        "image_weights": ("variance components" if sol.variance_components is not None
                          else "given sigmas" if sol.image_sigma_px is not None else "equal"),
    })
    if sol.target_sigma_m is not None:
        out["target_sigma_m"] = float(sol.target_sigma_m)
    if sol.variance_components is not None:
        out["variance_components"] = dict(sol.variance_components)
    if sol.range_offset_scale is not None:
        out["range_offset_m"] = {"est": float(sol.range_offset_scale[0]), "std": float(sol.range_offset_scale_std[0])}
        out["range_scale"] = {"est": float(sol.range_offset_scale[1]), "std": float(sol.range_offset_scale_std[1])}
        out["range_rms_m"] = float(np.sqrt(np.nanmean(sol.range_residuals_m ** 2)))
        out["range_sigma_m"] = float(sol.range_sigma_m) * sol.sigma0
    return out


def opencv_report(cv: OpenCVSolution) -> dict:
    """OpenCV's solution with the same keys (object points are held fixed by OpenCV: no std)."""
    out = {name: {"est": cv.params.get(name, 0.0), "std": cv.std.get(name, 0.0)}
           for name in ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")}
    for name in cv.fixed:
        out[name] = {"est": 0.0, "std": 0.0, "fixed": True}
    out.update({"reprojection_rms_point_px": cv.reprojection_rms_point_px,
                "reprojection_rms_px": cv.reprojection_rms_px, "object_point_std_m": None,
                "significant": None, "seconds": cv.seconds})
    return out


def calibration_sections(sol: BundleSolution, *, sensor: str, image_size, free: BundleSolution | None = None,
                         ranged: BundleSolution | None = None, stations: list[str] | None = None,
                         skipped: list[str] | None = None, target_ids=None, note: str = "",
                         board: str | None = None) -> tuple[dict, dict]:
    """Sections and sidecar arrays of a calibration file for the adjustment ``sol``.

    Parameters
    ----------
    sol : BundleSolution
        The adopted solution (its intrinsics and distortion become the file's).
    sensor : str
    image_size : (W, H)
    free : BundleSolution, optional
        The full-model solution when ``sol`` holds insignificant parameters fixed.
    ranged : BundleSolution, optional
        The range-augmented solution.
    stations, skipped : list of str, optional
        Station names used and those whose board was not found.
    target_ids : sequence of str, optional
        Ids of ``sol.points_m`` rows.
    note : str
        A warning to record (``geometry.note``), e.g. a weakly determined network.
    board : str, optional
        The board the targets were found on (``chessboard:...``).

    Returns
    -------
    sections : dict
    arrays : dict of ndarray
    """
    p, s = sol.params, sol.std
    method = ("calibration on known targets (OpenCV's Brown-Conrady model, least squares)" if sol.known_targets
              else "self-calibrating bundle adjustment (GTSAM Cal3DS2, free network)")
    geometry = {"method": method, "stations": len(sol.T_board_cam), "observations": int(sol.residuals_px.shape[0])}
    if board is not None:
        geometry["board"] = board
    if note:
        geometry["note"] = note
    geometry.update(solution_report(sol))
    geometry["opencv"] = opencv_report(sol.initial)
    if free is not None:
        geometry["full_model"] = solution_report(free)
    if ranged is not None:
        geometry["range_augmented"] = solution_report(ranged)
    if stations is not None:
        geometry["station_names"] = list(stations)
    if skipped:
        geometry["skipped_stations"] = list(skipped)
    if target_ids is not None:
        geometry["object_points_m"] = {str(k): [float(c) for c in xyz] for k, xyz in zip(target_ids, sol.points_m)}
        geometry["object_points_std_m"] = {str(k): [float(c) for c in sd]
                                           for k, sd in zip(target_ids, sol.point_std_m)}
    sections = {
        "sensor": sensor,
        "image_size": [int(image_size[0]), int(image_size[1])],
        "intrinsics": {"fx": p["fx"], "fy": p["fy"], "cx": p["cx"], "cy": p["cy"], "skew": p["skew"]},
        "intrinsics_std": {"fx": s["fx"], "fy": s["fy"], "cx": s["cx"], "cy": s["cy"], "skew": s["skew"]},
        "distortion": {"k1": p["k1"], "k2": p["k2"], "p1": p["p1"], "p2": p["p2"], "k3": p.get("k3", 0.0)},
        "distortion_std": {"k1": s["k1"], "k2": s["k2"], "p1": s["p1"], "p2": s["p2"], "k3": s.get("k3", 0.0)},
        "geometry": geometry,
    }
    arrays = {"geometry_T_board_cam": sol.T_board_cam, "geometry_residuals_px": sol.residuals_px,
              "geometry_covariance": sol.covariance}
    return sections, arrays
