"""rimproc calibrate distance TRACKLINE.h5 [--wall WALL.h5] [--reference CSV] -o CAL.yaml [--plots DIR]

Fits the distance calibration of a range camera from a track line: a plane
perpendicular to the optical axis stepped through the range, several frames a
step. Writes the ``distance`` section of CAL.yaml (created or updated; the FPN
map goes to the .npz sidecar): the cyclic-error model (additive look-up
table, cubic B-spline or harmonic series in phase, whichever has the lower
residual on held-out steps), the per-pixel offset (FPN) map and, when it
lowers the held-out residual, a term in ln(amplitude) (reflectivity).

Reference distances (perpendicular, camera to plane, metres) come from the
recording's /meta/reference_distance_m (what the experimenter measured; the
simulator writes it) or from ``--reference CSV``: a header line
``frame,reference_distance_m`` then one row per frame, frames numbered from 0,
every frame of the recording exactly once. Per-pixel ranges are ``d / z`` with
``z`` the pixel ray's z component from the intrinsics and distortion in
CAL.yaml when it has them (run ``rimproc calibrate geometry`` first), else
from the recording's nominal /camera (the error of nominal rays grows with
distance towards the image edges). Pixels at a range edge of the step's mean
reading (mixed pixels at the target's rim) are left out.

With ``--wall`` (a wall at a known perpendicular distance: its
/meta/reference_distance_m or ``--wall-distance-m``) the FPN map is the
wall's residual as in the seed paper (``--wall-mode fpn``, default), or the
wall joins the track-line fit as one more step (``--wall-mode joint``: a lower
FPN noise on the track line, but the reflectivity term is then pinned by one
step only). Without a wall, a pixel that always
sees the same reflectance (each half of a two-tone plate) cannot tell its own
offset from its reflectance's: the FPN map then carries the plate's
reflectivity offsets, which is exact for the track line's geometry but not
for a scene of other reflectances; a wall of one reflectance separates the
two, so give one when you have it.
"""

from __future__ import annotations

import argparse

from rimproc.commands._flags import add_keep_flags


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``rimproc calibrate distance``."""
    parser.add_argument("trackline", help="track-line recording (/raw or /distance)")
    parser.add_argument("--wall", help="wall recording for the FPN map (same sensor and size)")
    parser.add_argument("--wall-mode", choices=("fpn", "joint"), default="fpn",
                        help="fpn: FPN map from the wall (default); joint: the wall is one more step of the fit")
    parser.add_argument("--wall-distance-m", type=float,
                        help="perpendicular wall distance [m] (default: the wall's /meta/reference_distance_m)")
    parser.add_argument("--reference", help="CSV frame,reference_distance_m (frames 0-based, every frame once)")
    parser.add_argument("-o", "--output", required=True, help="calibration YAML to create or update")
    parser.add_argument("--plots", help="directory for the figures (error vs distance, LUT, FPN map)")
    parser.add_argument("--models", default=None,
                        help="comma-separated cyclic-model variants to compare (default all: "
                             "lut,bspline,bspline-0.25m,harmonic)")
    parser.add_argument("--no-reflectivity", action="store_true", help="do not try a reflectivity term")
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no summary line")
    add_keep_flags(parser)


def run(args: argparse.Namespace) -> int:
    """Fit and write the distance calibration."""
    from rimproc.calibration import Calibration
    from rimproc.commands._outputs import refuse_overwriting_inputs
    from rimproc.progress import progress_bar
    from rimproc.commands._flags import skip_flags
    from rimproc.stages.distance import DistanceOptions, calibrate_distance

    refuse_overwriting_inputs(args.output, args.trackline, args.wall, args.reference)
    models = None if args.models is None else tuple(k.strip() for k in args.models.split(",") if k.strip())
    existing = Calibration.read_or_empty(args.output)
    bar = progress_bar(total=None, desc="track line", quiet=args.quiet)
    fit = calibrate_distance(args.trackline, wall=args.wall, reference=args.reference,
                             camera=existing if existing.camera is not None else None,
                             options=DistanceOptions(args.wall_mode, args.wall_distance_m, models,
                                                     not args.no_reflectivity, skip_flags(args)),
                             progress=bar.update)
    bar.close()
    fit.calibration.merge_into(args.output)
    if args.plots:
        fit.write_plots(args.plots)
    if not args.quiet:
        info = fit.model.info
        est = info.get("selection_estimate_m")
        note = f" (held-out estimate of the corrected RMS {est * 1e3:.2f} mm)" if est is not None else ""
        print(f"distance model {info.get('selected')}{note} -> {args.output}")
    return 0
