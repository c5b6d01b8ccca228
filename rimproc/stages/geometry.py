"""Stage: geometric camera calibration from an LED field, a chessboard (images or a recording) or 2D-3D correspondences."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rimproc.calibration import Calibration, provenance_entry
from rimproc.errors import InputError, input_error
from rimproc.io import as_recording

__all__ = ["GeometryOptions", "GeometryResult", "calibrate_geometry"]


#: What ``GeometryOptions.fixed`` may hold (the known-target model's tested parameters).
FIXABLE = ("k1", "k2", "p1", "p2", "k3", "skew")
#: The default model of known boards: OpenCV's (fx, fy, cx, cy, k1, k2, p1, p2, k3; no skew).
KNOWN_DEFAULT_FIXED = ("skew",)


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
        Sigma of the weak priors at the nominal target coordinates of the free network [m].
    weights : {"equal", "components"} or None
        Image weights; None for the default (equal). "components": for the
        free network, the disc fits' own precisions scaled by estimated
        variance components (:mod:`rimproc.calib.bundle.vce`); for known
        targets, each station's own variance, estimated
        (:mod:`rimproc.calib.bundle.station_components`).
    range_sigma_m : float
        A-priori ToF range precision of the range-augmented adjustment [m].
    ranges : bool
        Also run the range-augmented adjustment when the recording has distances (free network only).
    fix_insignificant : bool
        Re-solve with the insignificant additional parameters held at zero and adopt that.
    targets : {"known", "free"} or None
        Known targets (a rigid board: no point unknowns, or priors of
        ``target_sigma_m``; :mod:`rimproc.calib.bundle.known`) or the free
        network of the LED field (GTSAM, weak priors). None: free for LED-field
        recordings, known for boards, images and POINTS.json.
    target_sigma_m : float or None
        Known targets held by priors of this standard deviation [m] instead of exactly.
    fixed : tuple of str or None
        Parameters held at zero (of FIXABLE). None: OpenCV's default for known
        targets (skew), k3 for the free network (GTSAM's Cal3DS2 has no k3, so
        the free network always holds it at zero).
    board : str or None
        ``chessboard:COLSxROWS:SQUARE_M``: find this board in the images or the
        recording's amplitude frames (a recording names its own in the root
        attribute ``board``); or ``charuco:SXxSY:SQUARE_M:MARKER_M:DICT`` for
        images (:mod:`rimproc.calib.targets.charuco`: views of part of the
        board count).
    wall : path-like or None
        A recording of a flat uniform wall by the same camera (the distance
        calibration's wall): a chessboard recording's amplitude images are
        divided by the camera's gain measured on it
        (:func:`rimproc.calib.wall_gain.gain_from_wall`) before the corners are
        found, so the emitter's cone and the vignetting do not pull them. Only
        for chessboard recordings.
    """

    threshold: str = "tophat"
    centroid_sigma_px: float | None = None
    point_prior_sigma_m: float = 0.003
    weights: str | None = None
    range_sigma_m: float = 0.01
    ranges: bool = True
    fix_insignificant: bool = False
    targets: str | None = None
    target_sigma_m: float | None = None
    fixed: tuple[str, ...] | None = None
    board: str | None = None
    wall: str | Path | None = None

    def __post_init__(self) -> None:
        for name in ("centroid_sigma_px", "point_prior_sigma_m", "range_sigma_m", "target_sigma_m"):
            v = getattr(self, name)
            if v is not None and not v > 0:
                raise InputError(f"{name} must be positive, got {v}")
        if self.targets not in (None, "known", "free"):
            raise InputError(f"targets must be 'known' or 'free', got {self.targets!r}")
        for n in self.fixed or ():
            if n not in FIXABLE:
                raise InputError(f"cannot fix {n!r}: only {', '.join(FIXABLE)} can be held at zero")
        if self.target_sigma_m is not None and self.targets == "free":
            raise InputError("target_sigma_m is for known targets, not the free network")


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
        Stations without a board (and images of another size), with the reason.
    calibration : Calibration
        The camera model and ``geometry`` section to merge into a calibration file.
    note : str
        A warning about the solution ("weakly determined" for a free network on a planar target).
    """

    solution: Any
    free: Any
    ranged: Any
    opencv: Any
    observations: Any
    skipped: list = field(default_factory=list)
    calibration: Calibration = field(default_factory=Calibration)
    note: str = ""

    def write_plots(self, directory) -> Path:
        """Residual, distortion and network plots as PNGs in ``directory``."""
        from rimproc.plots_geometry import write_geometry_plots
        write_geometry_plots(directory, self.observations, self.solution)
        return Path(directory)

    def summary(self) -> str:
        """A few lines for the terminal: stations, parameters with sigmas, RMS both ways, OpenCV side by side."""
        sol, obs, init = self.solution, self.observations, self.opencv
        p, s = sol.params, sol.std
        skipped = self.skipped
        lines = [f"{obs.num_stations} stations, {obs.num_observations} points"
                 + (f" ({len(skipped)} skipped: {', '.join(skipped)})" if skipped else ""),
                 f"model: {model_description(sol)}",
                 f"fx {p['fx']:.3f} +- {s['fx']:.3f}  fy {p['fy']:.3f} +- {s['fy']:.3f}  "
                 f"cx {p['cx']:.3f} +- {s['cx']:.3f}  cy {p['cy']:.3f} +- {s['cy']:.3f} px",
                 "  ".join(f"{n} {p.get(n, 0.0):.4g}" + (" fixed" if n not in sol.tested or n in sol.fixed else
                                                         f" +- {s[n]:.2g}" + (" *" if n in sol.significant else ""))
                           for n in ("k1", "k2", "p1", "p2", "k3", "skew")) + "   (* significant at 95 %)",
                 f"reprojection RMS {sol.reprojection_rms_point_px:.4f} px per point (as OpenCV), "
                 f"{sol.reprojection_rms_px:.4f} px per coordinate; sigma0 {sol.sigma0_px:.4f} px"]
        if sol.known_targets:
            lines.append("targets known (rigid board)" if sol.target_sigma_m is None else
                         f"targets known to {sol.target_sigma_m * 1e3:g} mm (priors)")
        else:
            sx, sy, sz = (1e3 * v for v in sol.object_point_std_m)
            lines.append(f"free network: object points {sx:.2f} / {sy:.2f} / {sz:.2f} mm (x / y / depth)")
        vc = sol.variance_components
        if vc is not None and vc.get("groups") == "stations":
            sig = np.array(list(vc["station_sigma_px"].values()))
            lines.append(f"weights: each station's own corner precision, {sig.min():.3f}-{sig.max():.3f} px "
                         f"(variance components, {vc['iterations']} iterations)")
        if self.note:
            lines.append(self.note)
        lines.append(f"OpenCV ({opencv_model_description(init)}): fx {init.params['fx']:.3f} fy {init.params['fy']:.3f} "
                     f"cx {init.params['cx']:.3f} cy {init.params['cy']:.3f}, "
                     f"RMS {init.reprojection_rms_point_px:.4f} px per point")
        if self.ranged is not None:
            o, sc = self.ranged.range_offset_scale
            lines.append(f"range-augmented: offset {o * 1e3:.1f} mm, scale {sc * 1e6:.0f} ppm, "
                         f"fx {self.ranged.params['fx']:.3f} +- {self.ranged.std['fx']:.3f}")
        return "\n".join(lines)


#: Said of a free network on a planar target (the issue it answers: bending trades with the intrinsics).
WEAK_PLANAR_NOTE = ("weakly determined: a free network on a planar target lets the board bend, and the "
                    "bending trades with the principal point and the focal lengths; use known targets")


def model_description(sol) -> str:
    """``fx, fy, cx, cy, k1, k2, p1, p2, k3`` (the estimated parameters) and what is fixed."""
    est = [n for n in ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "skew")
           if n in sol.names and n not in sol.fixed]
    fixed = [n for n in ("k1", "k2", "p1", "p2", "k3", "skew") if n not in est]
    return ", ".join(est) + (f" (fixed at 0: {', '.join(fixed)})" if fixed else "")


def opencv_model_description(cv) -> str:
    held = [n for n in ("k1", "k2", "p1", "p2", "k3") if n in cv.fixed]
    return "no skew" + (f", {', '.join(held)} fixed" if held else "")


def _observations(recording, points, images, opts: GeometryOptions):
    """(Observations, sensor name, skipped stations, source, kind) from a recording, images or POINTS.json.

    ``kind`` is "led" (LED field), "board" (a chessboard) or "points".
    """
    from rimproc.calib.bundle import Observations, read_points_json
    from rimproc.calib.targets import TargetParams, observations_from_recording
    from rimproc.calib.targets.chessboard import Chessboard, observations_from_amplitude, observations_from_images

    if sum(x is not None for x in (recording, points, images)) != 1:
        raise InputError("give one of: a recording, POINTS.json correspondences, or chessboard images")
    if points is not None:
        if isinstance(points, Observations):
            return points, "external", [], "observations", "points"
        return read_points_json(points), "external", [], str(points), "points"
    if images is not None:
        if opts.board is None:
            raise InputError("images need the board: give --board chessboard:COLSxROWS:SQUARE_M "
                             "or charuco:SXxSY:SQUARE_M:MARKER_M:DICT")
        if opts.board.strip().startswith("charuco:"):
            from rimproc.calib.targets.charuco import CharucoBoard, observations_from_charuco_images
            obs, skipped = observations_from_charuco_images(images, CharucoBoard.parse(opts.board))
        else:
            obs, skipped = observations_from_images(images, Chessboard.parse(opts.board))
        source = str(images) if isinstance(images, (str, Path)) else "images"
        obs.validate(source)
        return obs, "external", skipped, source, "board"
    with as_recording(recording) as rec:
        spec = opts.board or rec.attrs.get("board")
        if spec is not None:
            spec = spec.decode() if isinstance(spec, bytes) else str(spec)
            if spec.strip().startswith("charuco:"):
                raise input_error(rec.path, "ChArUco boards are for --images: a ToF amplitude image is too "
                                            "coarse for the markers")
            gain = None
            if opts.wall is not None:
                from rimproc.calib.wall_gain import gain_from_wall
                gain = gain_from_wall(opts.wall)
                if gain.shape != (rec.height, rec.width):
                    raise input_error(opts.wall, f"is {gain.shape[1]}x{gain.shape[0]} px, the chessboard "
                                                 f"recording {rec.width}x{rec.height} px: not the same camera")
            obs, skipped = observations_from_amplitude(rec, Chessboard.parse(spec), gain=gain)
            kind = "board"
        else:
            if opts.wall is not None:
                raise input_error(rec.path, "a wall's gain (--wall) is for chessboard recordings; this one "
                                            "has no board")
            obs, skipped = observations_from_recording(rec, params=TargetParams(threshold=opts.threshold),
                                                       with_ranges=opts.ranges)
            kind = "led"
        sensor, source = rec.sensor.sensor, str(rec.path)
    obs.validate(source)
    return obs, sensor, skipped, source, kind


def _adjust_known(obs, opts: GeometryOptions):
    """(adopted, full model or None, OpenCV) of the known-target adjustment."""
    from rimproc.calib.bundle import BundleOptions, calibrate_opencv
    from rimproc.calib.bundle.known import adjust_known_targets
    from rimproc.calib.bundle.station_components import adjust_known_with_station_components

    fixed = tuple(opts.fixed) if opts.fixed is not None else KNOWN_DEFAULT_FIXED
    init = calibrate_opencv(obs, fixed=fixed)
    # plain least squares, as OpenCV (the board's corners have no outliers a robust kernel should catch);
    # "components": each station weighted by its own estimated corner precision
    adjust = adjust_known_with_station_components if opts.weights == "components" else adjust_known_targets
    base = BundleOptions(centroid_sigma_px=opts.centroid_sigma_px, huber_k=None, fixed=fixed)
    free = adjust(obs, base, init, opts.target_sigma_m)
    sol, full = free, None
    if opts.fix_insignificant:
        more = tuple(n for n in free.tested if n not in free.fixed and n not in free.significant)
        if more:
            sol = adjust(obs, dataclasses.replace(base, fixed=fixed + more), init, opts.target_sigma_m)
            full = free
    return sol, full, init


def _adjust_free(obs, opts: GeometryOptions):
    """(adopted, full model or None, range-augmented or None, OpenCV) of the free network (GTSAM)."""
    from rimproc.calib.bundle import ADDITIONAL_PARAMETERS, BundleOptions, bundle_adjust, calibrate_opencv

    fixed = tuple(n for n in (opts.fixed or ()) if n != "k3")  # Cal3DS2 has no k3: always zero here
    init = calibrate_opencv(obs)
    weights = {} if opts.weights is None else {"image_weights": opts.weights}
    common = {"point_prior_sigma_m": opts.point_prior_sigma_m, "range_sigma_m": opts.range_sigma_m, **weights}
    free = bundle_adjust(obs, BundleOptions(centroid_sigma_px=opts.centroid_sigma_px, fixed=fixed, **common),
                         initial=init)
    sol, full = free, None
    if opts.fix_insignificant:
        more = tuple(n for n in ADDITIONAL_PARAMETERS if n not in free.significant and n not in fixed)
        if more:
            sol = bundle_adjust(obs, BundleOptions(centroid_sigma_px=free.sigma0_px, fixed=fixed + more, **common),
                                initial=init)
            full = free
    ranged = None
    if opts.ranges and obs.range_m is not None and np.sum(np.isfinite(obs.range_m)) >= 3:
        ranged = bundle_adjust(obs, BundleOptions(centroid_sigma_px=sol.sigma0_px, fixed=sol.fixed, use_ranges=True,
                                                  **common), initial=init)
    return sol, full, ranged, init


def calibrate_geometry(recording=None, *, points=None, images=None,
                       options: GeometryOptions | None = None) -> GeometryResult:
    """Geometric camera calibration with the precision and significance of every parameter.

    Parameters
    ----------
    recording : path-like or Recording, optional
        An LED-field recording (the board is found in each station:
        threshold + centroid / disc fit, frames of a station averaged;
        stations from the root attribute ``frames_per_station``, else
        ``/meta/station``, else one frame each), or a recording of a
        chessboard (root attribute ``board`` or ``options.board``: corners in
        the stations' mean amplitude images).
    points : path-like or Observations, optional
        2D-3D correspondences (POINTS.json) instead of a recording.
    images : str or sequence of path, optional
        Image files of a chessboard (a glob pattern or the files; ``options.board`` names the board).
    options : GeometryOptions, optional

    Returns
    -------
    GeometryResult

    Notes
    -----
    Known targets (boards, images, POINTS.json by default):
    :func:`rimproc.calib.bundle.known.adjust_known_targets`, OpenCV's model
    and OpenCV side by side with the same model. Free network (LED fields by
    default, ``targets="free"``): :func:`rimproc.calib.bundle.bundle_adjust`
    (GTSAM, Huber, weak point priors, range-augmented when there are
    distances); on a planar target its result is flagged as weakly determined.
    """
    from rimproc.calib.bundle import calibration_sections
    from rimproc.calib.bundle.opencv_peer import planar_frame

    opts = options or GeometryOptions()
    obs, sensor, skipped, source, kind = _observations(recording, points, images, opts)
    targets = opts.targets or ("free" if kind == "led" else "known")
    ranged, note = None, ""
    try:
        if targets == "known":
            sol, full, init = _adjust_known(obs, opts)
        else:
            sol, full, ranged, init = _adjust_free(obs, opts)
    except InputError as exc:               # a network the adjustment refuses: say which input it came from
        message = str(exc)
        raise (exc if message.startswith(source) else input_error(source, message)) from None
    if targets != "known" and planar_frame(obs.object_points_m, tol=1e-6) is not None:
        note = WEAK_PLANAR_NOTE
    sections, arrays = calibration_sections(sol, sensor=sensor, image_size=obs.image_size, free=full, ranged=ranged,
                                            stations=list(obs.station_names), skipped=skipped,
                                            target_ids=obs.target_ids, note=note,
                                            board=opts.board if kind == "board" else None)
    sections = dict(sections)
    inputs = [source] + ([str(opts.wall)] if opts.wall is not None else [])
    sections["provenance"] = [provenance_entry("geometry", inputs, fixed=list(sol.fixed))]
    cal = Calibration.from_sections(sections, arrays)
    return GeometryResult(sol, full, ranged, init, obs, list(skipped), cal, note)
