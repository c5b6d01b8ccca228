"""rimproc calibrate geometry LEDFIELD.h5 -o CAL.yaml [--points POINTS.json] [--plots DIR] [--fix-insignificant]

Photogrammetric calibration: finds the LED board in each station of an
LED-field recording (threshold + intensity-weighted centroid on the intensity
image, frames of a station averaged; stations from the root attribute
frames_per_station, else /meta/station, else one frame each), or reads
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


def run(args: argparse.Namespace) -> int:
    """Extract, adjust, write, plot."""
    from rimproc.commands._outputs import refuse_overwriting_inputs
    from rimproc.errors import InputError
    from rimproc.stages.geometry import GeometryOptions, calibrate_geometry

    if args.points and args.recording:
        raise InputError("give either LEDFIELD.h5 or --points POINTS.json, not both")
    if not (args.points or args.recording):
        raise InputError("give an LED-field recording or --points POINTS.json")
    refuse_overwriting_inputs(args.output, args.recording, args.points)
    opts = GeometryOptions(threshold=args.threshold, centroid_sigma_px=args.centroid_sigma,
                           point_prior_sigma_m=args.point_prior, weights=args.weights,
                           range_sigma_m=args.range_sigma, ranges=not args.no_ranges,
                           fix_insignificant=args.fix_insignificant)
    result = calibrate_geometry(args.recording, points=args.points, options=opts)
    result.calibration.merge_into(args.output)
    if args.plots:
        result.write_plots(args.plots)
    if not args.quiet:
        print(result.summary())
        print(f"wrote {args.output}")
    return 0
