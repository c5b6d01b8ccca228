"""rimproc calibrate geometry (REC.h5 | --points POINTS.json | --images 'DIR/*.png' --board B) -o CAL.yaml

Geometric camera calibration with the precision and significance of every
parameter, and OpenCV's calibrateCameraExtended on the same points and model
side by side.

Targets of known geometry (a rigid printed board) are the default for
chessboard images (--images with --board chessboard:COLSxROWS:SQUARE_M, inner
corners and square side in metres; corners by OpenCV's findChessboardCorners +
cornerSubPix, else findChessboardCornersSB; images without the board, and
images of another size than the most common one, are listed and skipped),
for a ToF recording of a chessboard (its root attribute board, or --board:
corners in each station's mean amplitude image) and for --points: no point
unknowns (or priors of --target-sigma M), OpenCV's model (fx, fy, cx, cy, k1,
k2, p1, p2, k3; no skew) fitted by least squares. The LED field of the seed
paper (a recording without a board: LEDs by threshold + centroid / disc fit on
the intensity image, frames of a station averaged) is a free network by
default (GTSAM Cal3DS2: fx, fy, skew, cx, cy, k1, k2, p1, p2; weak priors on
the targets; Huber), and so is any input with --free-targets; a free network
on a planar target says that it is weakly determined. --fix holds parameters
at zero; --fix-insignificant re-solves with the insignificant ones held too.
The reprojection RMS is printed per point (OpenCV's figure) and per
coordinate. Writes the intrinsics, distortion and a geometry section into
CAL.yaml (other sections of an existing file are kept).
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``rimproc calibrate geometry``."""
    parser.add_argument("recording", nargs="?", help="LED-field or chessboard recording (HDF5)")
    parser.add_argument("--points", metavar="POINTS.json", help="2D-3D correspondences instead of a recording")
    parser.add_argument("--images", metavar="'DIR/*.png'",
                        help="chessboard images (a quoted glob pattern) instead of a recording; needs --board")
    parser.add_argument("--board", metavar="chessboard:COLSxROWS:SQUARE_M",
                        help="the chessboard (inner corners across x down, square side in metres) in --images or "
                             "in the recording's amplitude images (default: the recording's own board attribute); "
                             "or, for --images, a ChArUco board charuco:SXxSY:SQUARE_M:MARKER_M:DICT (squares "
                             "across x down, square and marker side in metres, OpenCV's dictionary such as "
                             "DICT_6X6_250)")
    parser.add_argument("--wall", metavar="WALL.h5",
                        help="a recording of a flat uniform wall by the same camera: a chessboard recording's "
                             "amplitude is divided by the camera's gain measured on it before the corners are "
                             "found (the emitter's cone and the vignetting otherwise pull the corners and shorten "
                             "the focal length by about 0.1 %%)")
    parser.add_argument("--free-targets", action="store_true",
                        help="free network (targets unknown, weak priors; GTSAM) instead of known targets")
    parser.add_argument("--target-sigma", type=float, default=None, metavar="M",
                        help="known targets held by priors of this sigma [m] instead of exactly")
    parser.add_argument("--fix", default=None, metavar="NAMES",
                        help="comma-separated parameters held at zero, of k1,k2,p1,p2,k3,skew, or 'none' "
                             "(default: skew for known targets, as OpenCV; k3 for the free network)")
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
                        help="free network: sigma of the weak priors at the nominal target coordinates [m] "
                             "(default 0.003)")
    parser.add_argument("--weights", choices=("equal", "components"), default=None,
                        help="image weights: equal (default, OpenCV's estimator), or estimated variance "
                             "components: each station's own corner precision on a known board, the disc "
                             "fits' own precisions scaled on the LED field")
    parser.add_argument("--range-sigma", type=float, default=0.01, metavar="M",
                        help="a-priori ToF range precision for the range-augmented adjustment [m]")
    parser.add_argument("--no-ranges", action="store_true", help="skip the range-augmented adjustment")
    parser.add_argument("--quiet", action="store_true", help="print nothing on success")


def run(args: argparse.Namespace) -> int:
    """Extract, adjust, write, plot."""
    from rimproc.commands._outputs import refuse_overwriting_inputs
    from rimproc.errors import InputError
    from rimproc.stages.geometry import GeometryOptions, calibrate_geometry

    given = [x for x in (args.recording, args.points, args.images) if x]
    if len(given) != 1:
        raise InputError("give one of: a recording (REC.h5), --points POINTS.json, or --images 'DIR/*.png'")
    if args.images and not args.board:
        raise InputError("--images needs --board chessboard:COLSxROWS:SQUARE_M or charuco:SXxSY:SQUARE_M:MARKER_M:DICT")
    if args.points and args.board:
        raise InputError("--board is for --images or a recording, not --points")
    if args.free_targets and args.target_sigma is not None:
        raise InputError("--target-sigma is for known targets; it cannot go with --free-targets")
    if args.wall and not args.recording:
        raise InputError("--wall is for a chessboard recording (REC.h5), not --points or --images")
    refuse_overwriting_inputs(args.output, args.recording, args.points, args.wall)
    fixed = None
    if args.fix is not None:
        fixed = () if args.fix.strip().lower() == "none" else tuple(n.strip() for n in args.fix.split(",") if n.strip())
    opts = GeometryOptions(threshold=args.threshold, centroid_sigma_px=args.centroid_sigma,
                           point_prior_sigma_m=args.point_prior, weights=args.weights,
                           range_sigma_m=args.range_sigma, ranges=not args.no_ranges,
                           fix_insignificant=args.fix_insignificant,
                           targets="free" if args.free_targets else None, target_sigma_m=args.target_sigma,
                           fixed=fixed, board=args.board, wall=args.wall)
    result = calibrate_geometry(args.recording, points=args.points, images=args.images, options=opts)
    result.calibration.merge_into(args.output)
    if args.plots:
        result.write_plots(args.plots)
    if not args.quiet:
        print(result.summary())
        print(f"wrote {args.output}")
    return 0
