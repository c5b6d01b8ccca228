"""Stage: photogrammetric self-calibration of the camera from an LED field or 2D-3D correspondences."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rimproc.calibration import Calibration, provenance_entry
from rimproc.errors import InputError
from rimproc.io import as_recording

__all__ = ["GeometryOptions", "GeometryResult", "calibrate_geometry"]


@dataclass(frozen=True)
class GeometryOptions:
    """Options of :func:`calibrate_geometry`.

    Attributes
    ----------
    threshold : {"tophat", "global", "adaptive"}
        LED threshold (see :class:`rimproc.calib.targets.TargetParams`).
    centroid_sigma_px : float or None
        A-priori centroid precision [px]; default estimated from the residuals.
    point_prior_sigma_m : float
        Sigma of the weak priors at the nominal target coordinates [m].
    weights : {"equal", "components"} or None
        Image weights; None for the bundle's default.
    range_sigma_m : float
        A-priori ToF range precision of the range-augmented adjustment [m].
    ranges : bool
        Also run the range-augmented adjustment when the recording has distances.
    fix_insignificant : bool
        Re-solve with the insignificant additional parameters held at zero and adopt that.
    """

    threshold: str = "tophat"
    centroid_sigma_px: float | None = None
    point_prior_sigma_m: float = 0.003
    weights: str | None = None
    range_sigma_m: float = 0.01
    ranges: bool = True
    fix_insignificant: bool = False

    def __post_init__(self) -> None:
        for name in ("centroid_sigma_px", "point_prior_sigma_m", "range_sigma_m"):
            v = getattr(self, name)
            if v is not None and not v > 0:
                raise InputError(f"{name} must be positive, got {v}")


@dataclass(frozen=True)
class GeometryResult:
    """What :func:`calibrate_geometry` gives.

    Attributes
    ----------
    solution : BundleSolution
        The adopted adjustment.
    free : BundleSolution or None
        The adjustment with every parameter free, when ``fix_insignificant`` re-solved.
    ranged : BundleSolution or None
        The range-augmented adjustment.
    opencv : OpenCVSolution
        OpenCV's calibrateCameraExtended on the same points (also the initial values).
    observations : Observations
    skipped : list of str
        Stations without a board.
    calibration : Calibration
        The camera model and ``geometry`` section to merge into a calibration file.
    """

    solution: Any
    free: Any
    ranged: Any
    opencv: Any
    observations: Any
    skipped: list = field(default_factory=list)
    calibration: Calibration = field(default_factory=Calibration)

    def write_plots(self, directory) -> Path:
        """Residual, distortion and network plots as PNGs in ``directory``."""
        from rimproc.plots_geometry import write_geometry_plots
        write_geometry_plots(directory, self.observations, self.solution)
        return Path(directory)

    def summary(self) -> str:
        """A few lines for the terminal: stations, parameters with sigmas, RMS, OpenCV side by side."""
        from rimproc.calib.bundle import ADDITIONAL_PARAMETERS

        sol, obs, init = self.solution, self.observations, self.opencv
        p, s = sol.params, sol.std
        sx, sy, sz = (1e3 * v for v in sol.object_point_std_m)
        skipped = self.skipped
        lines = [f"{obs.num_stations} stations, {obs.num_observations} points"
                 + (f" ({len(skipped)} stations without a board: {', '.join(skipped)})" if skipped else ""),
                 f"fx {p['fx']:.3f} +- {s['fx']:.3f}  fy {p['fy']:.3f} +- {s['fy']:.3f}  "
                 f"cx {p['cx']:.3f} +- {s['cx']:.3f}  cy {p['cy']:.3f} +- {s['cy']:.3f} px",
                 "  ".join(f"{n} {p[n]:.3g} +- {s[n]:.2g}" + (" *" if n in sol.significant else "")
                           for n in ADDITIONAL_PARAMETERS) + "   (* significant at 95 %)",
                 f"reprojection RMS {sol.reprojection_rms_px:.4f} px, sigma0 {sol.sigma0_px:.4f} px, "
                 f"object points {sx:.2f} / {sy:.2f} / {sz:.2f} mm (x / y / depth)",
                 f"OpenCV: fx {init.params['fx']:.3f} fy {init.params['fy']:.3f} cx {init.params['cx']:.3f} "
                 f"cy {init.params['cy']:.3f}, RMS {init.reprojection_rms_px:.4f} px"]
        if self.ranged is not None:
            o, sc = self.ranged.range_offset_scale
            lines.append(f"range-augmented: offset {o * 1e3:.1f} mm, scale {sc * 1e6:.0f} ppm, "
                         f"fx {self.ranged.params['fx']:.3f} +- {self.ranged.std['fx']:.3f}")
        return "\n".join(lines)


def _observations(recording, points, opts: GeometryOptions):
    """(Observations, sensor name, skipped stations, source) from a recording or POINTS.json."""
    from rimproc.calib.bundle import Observations, read_points_json
    from rimproc.calib.targets import TargetParams, observations_from_recording

    if (points is None) == (recording is None):
        raise InputError("give either an LED-field recording or POINTS.json correspondences, not both")
    if points is not None:
        if isinstance(points, Observations):
            return points, "external", [], "observations"
        return read_points_json(points), "external", [], str(points)
    with as_recording(recording) as rec:
        obs, skipped = observations_from_recording(rec, params=TargetParams(threshold=opts.threshold),
                                                   with_ranges=opts.ranges)
        sensor, source = rec.sensor.sensor, str(rec.path)
    obs.validate(source)
    return obs, sensor, skipped, source


def calibrate_geometry(recording=None, *, points=None, options: GeometryOptions | None = None) -> GeometryResult:
    """Self-calibrating bundle adjustment (GTSAM Cal3DS2) with the precision and significance of every parameter.

    Parameters
    ----------
    recording : path-like or Recording, optional
        An LED-field recording: the board is found in each station
        (threshold + centroid / disc fit, frames of a station averaged; stations
        from the root attribute ``frames_per_station``, else ``/meta/station``,
        else one frame each).
    points : path-like or Observations, optional
        2D-3D correspondences (POINTS.json) instead of a recording.
    options : GeometryOptions, optional

    Returns
    -------
    GeometryResult
    """
    from rimproc.calib.bundle import (ADDITIONAL_PARAMETERS, BundleOptions, bundle_adjust, calibrate_opencv,
                                      calibration_sections)

    opts = options or GeometryOptions()
    obs, sensor, skipped, source = _observations(recording, points, opts)
    init = calibrate_opencv(obs)
    weights = {} if opts.weights is None else {"image_weights": opts.weights}
    common = {"point_prior_sigma_m": opts.point_prior_sigma_m, "range_sigma_m": opts.range_sigma_m, **weights}
    free = bundle_adjust(obs, BundleOptions(centroid_sigma_px=opts.centroid_sigma_px, **common), initial=init)
    sol, full = free, None
    if opts.fix_insignificant:
        fixed = tuple(n for n in ADDITIONAL_PARAMETERS if n not in free.significant)
        if fixed:
            sol = bundle_adjust(obs, BundleOptions(centroid_sigma_px=free.sigma0_px, fixed=fixed, **common),
                                initial=init)
            full = free
    ranged = None
    if opts.ranges and obs.range_m is not None and np.sum(np.isfinite(obs.range_m)) >= 3:
        ranged = bundle_adjust(obs, BundleOptions(centroid_sigma_px=sol.sigma0_px, fixed=sol.fixed, use_ranges=True,
                                                  **common), initial=init)
    sections, arrays = calibration_sections(sol, sensor=sensor, image_size=obs.image_size, free=full, ranged=ranged,
                                            stations=list(obs.station_names), skipped=skipped,
                                            target_ids=obs.target_ids)
    sections = dict(sections)
    sections["provenance"] = [provenance_entry("geometry", [source], fixed=list(sol.fixed))]
    cal = Calibration.from_sections(sections, arrays)
    return GeometryResult(sol, full, ranged, init, obs, list(skipped), cal)
