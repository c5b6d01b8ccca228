"""rimproc calibrate geometry LEDFIELD.h5 -o CAL.yaml [--points POINTS.json] [--plots DIR] [--fix-insignificant]

Photogrammetric calibration: finds the LED board in each station of an
LED-field recording (threshold + intensity-weighted centroid on the intensity
image, frames of a station averaged; stations from the root attribute
frames_per_station, else /truth/station, else one frame each), or reads
2D-3D correspondences from POINTS.json, then runs a self-calibrating bundle
adjustment in GTSAM (Cal3DS2: fx, fy, skew, cx, cy, k1, k2, p1, p2; free
network with weak priors on the targets) and reports each parameter with its
a-posteriori standard deviation and a t-test at 95 %, the object-point
precision (x, y, depth = board normal) and relative accuracy, OpenCV's
calibrateCameraExtended on the same points, and (when the recording has
distances) a range-augmented adjustment with an unknown range offset and
scale. Writes the intrinsics, distortion and a geometry section into CAL.yaml
(other sections of an existing file are kept).
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``rimproc calibrate geometry``."""
    parser.add_argument("recording", nargs="?", help="LED-field recording (HDF5)")
    parser.add_argument("--points", metavar="POINTS.json", help="2D-3D correspondences instead of a recording")
    parser.add_argument("-o", "--output", required=True, metavar="CAL.yaml", help="calibration file to write")
    parser.add_argument("--plots", metavar="DIR", help="write residual, distortion and network plots here")
    parser.add_argument("--fix-insignificant", action="store_true",
                        help="re-solve with the insignificant additional parameters held at zero and adopt that")
    parser.add_argument("--threshold", choices=("tophat", "global", "adaptive"), default="tophat",
                        help="LED threshold: above the image's white top-hat (default: lit scenes, board "
                             "edges), one for the image, or above a local median background")
    parser.add_argument("--centroid-sigma", type=float, default=None, metavar="PX",
                        help="a-priori centroid precision [px] (default: estimated from the residuals)")
    parser.add_argument("--point-prior", type=float, default=0.003, metavar="M",
                        help="sigma of the weak priors at the nominal target coordinates [m] (default 0.003)")
    parser.add_argument("--weights", choices=("equal", "components"), default=None,
                        help="image weights: equal, or by the disc fits' own precisions scaled by "
                             "estimated variance components (default: rimproc.calib.bundle.BundleOptions')")
    parser.add_argument("--range-sigma", type=float, default=0.01, metavar="M",
                        help="a-priori ToF range precision for the range-augmented adjustment [m]")
    parser.add_argument("--no-ranges", action="store_true", help="skip the range-augmented adjustment")
    parser.add_argument("--quiet", action="store_true", help="print nothing on success")


def _observations(args):
    from rimproc.calib.bundle_obs import read_points_json
    from rimproc.calib.targets import TargetParams, observations_from_recording
    from rimproc.errors import InputError
    from rimproc.io import open_recording

    if args.points and args.recording:
        raise InputError("give either LEDFIELD.h5 or --points POINTS.json, not both")
    if args.points:
        return read_points_json(args.points), "external", [], str(args.points)
    if not args.recording:
        raise InputError("give an LED-field recording or --points POINTS.json")
    with open_recording(args.recording) as rec:
        obs, skipped = observations_from_recording(rec, params=TargetParams(threshold=args.threshold),
                                                   with_ranges=not args.no_ranges)
        sensor = rec.sensor.sensor
    obs.validate(args.recording)
    return obs, sensor, skipped, str(args.recording)


def run(args: argparse.Namespace) -> int:
    """Extract, adjust, write, plot."""
    import numpy as np

    from rimproc.calib.bundle import ADDITIONAL_PARAMETERS, BundleOptions, bundle_adjust
    from rimproc.calib.bundle_opencv import calibrate_opencv
    from rimproc.calib.bundle_report import calibration_sections
    from rimproc.calibfile import write_calibration_sections
    from rimproc.errors import InputError

    for name in ("centroid_sigma", "point_prior", "range_sigma"):
        v = getattr(args, name)
        if v is not None and not v > 0:
            raise InputError(f"--{name.replace('_', '-')} must be positive, got {v}")
    obs, sensor, skipped, source = _observations(args)
    init = calibrate_opencv(obs)
    weights = {} if args.weights is None else {"image_weights": args.weights}
    opts = BundleOptions(centroid_sigma_px=args.centroid_sigma, point_prior_sigma_m=args.point_prior,
                         range_sigma_m=args.range_sigma, **weights)
    free = bundle_adjust(obs, opts, initial=init)
    sol, full = free, None
    if args.fix_insignificant:
        fixed = tuple(n for n in ADDITIONAL_PARAMETERS if n not in free.significant)
        if fixed:
            opts = BundleOptions(centroid_sigma_px=free.sigma0_px, point_prior_sigma_m=args.point_prior,
                                 range_sigma_m=args.range_sigma, fixed=fixed, **weights)
            sol, full = bundle_adjust(obs, opts, initial=init), free
    ranged = None
    if not args.no_ranges and obs.range_m is not None and np.sum(np.isfinite(obs.range_m)) >= 3:
        ranged = bundle_adjust(obs, BundleOptions(centroid_sigma_px=sol.sigma0_px,
                                                  point_prior_sigma_m=args.point_prior,
                                                  range_sigma_m=args.range_sigma, fixed=sol.fixed,
                                                  use_ranges=True, **weights), initial=init)
    sections, arrays = calibration_sections(sol, sensor=sensor, image_size=obs.image_size, free=full, ranged=ranged,
                                            stations=list(obs.station_names), skipped=skipped,
                                            target_ids=obs.target_ids)
    write_calibration_sections(args.output, sections, arrays,
                               provenance={"stage": "geometry", "inputs": [source],
                                           "fixed": list(sol.fixed)})
    if args.plots:
        from rimproc.plots_geometry import write_geometry_plots
        write_geometry_plots(args.plots, obs, sol)
    if not args.quiet:
        p, s = sol.params, sol.std
        sx, sy, sz = (1e3 * v for v in sol.object_point_std_m)
        print(f"{obs.num_stations} stations, {obs.num_observations} points"
              + (f" ({len(skipped)} stations without a board: {', '.join(skipped)})" if skipped else ""))
        print(f"fx {p['fx']:.3f} +- {s['fx']:.3f}  fy {p['fy']:.3f} +- {s['fy']:.3f}  "
              f"cx {p['cx']:.3f} +- {s['cx']:.3f}  cy {p['cy']:.3f} +- {s['cy']:.3f} px")
        print("  ".join(f"{n} {p[n]:.3g} +- {s[n]:.2g}" + (" *" if n in sol.significant else "")
                        for n in ADDITIONAL_PARAMETERS) + "   (* significant at 95 %)")
        print(f"reprojection RMS {sol.reprojection_rms_px:.4f} px, sigma0 {sol.sigma0_px:.4f} px, "
              f"object points {sx:.2f} / {sy:.2f} / {sz:.2f} mm (x / y / depth)")
        print(f"OpenCV: fx {init.params['fx']:.3f} fy {init.params['fy']:.3f} cx {init.params['cx']:.3f} "
              f"cy {init.params['cy']:.3f}, RMS {init.reprojection_rms_px:.4f} px")
        if ranged is not None:
            o, sc = ranged.range_offset_scale
            print(f"range-augmented: offset {o * 1e3:.1f} mm, scale {sc * 1e6:.0f} ppm, "
                  f"fx {ranged.params['fx']:.3f} +- {ranged.std['fx']:.3f}")
        print(f"wrote {args.output}")
    return 0
