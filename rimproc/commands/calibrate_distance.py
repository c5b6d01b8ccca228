"""rimproc calibrate distance TRACKLINE.h5 [--wall WALL.h5] [--reference CSV] -o CAL.yaml [--plots DIR]

Fits the distance calibration of a range camera from a track line: a plane
perpendicular to the optical axis stepped through the range, several frames a
step. Writes the ``distance`` section of CAL.yaml (created or updated; the FPN
map goes to the .npz sidecar): the cyclic-error model (additive look-up
table, cubic B-spline or harmonic series in phase, whichever has the lower
residual on held-out steps), the per-pixel offset (FPN) map and, when it
lowers the held-out residual, a term in ln(amplitude) (reflectivity).

Reference distances (perpendicular, camera to plane, metres) come from the
recording's /truth/reference_distance_m or, for real recordings, from
``--reference CSV``: a header line ``frame,reference_distance_m`` then one row
per frame, frames numbered from 0, every frame of the recording exactly once.
Per-pixel ranges (``--ranges``, default ``auto``): ``d / z`` with ``z`` the
pixel ray's z component from the intrinsics and distortion in CAL.yaml when it
has them (run ``rimproc calibrate geometry`` first); else, for simulated
recordings, /truth/range_m (the truth stands in for calibrated rays); else
``d / z`` from the recording's nominal /camera intrinsics (no distortion: the
error of nominal rays grows with distance towards the image edges).

With ``--wall`` (a wall at a known perpendicular distance: its
/truth/reference_distance_m or ``--wall-distance-m``) the FPN map is the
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


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``rimproc calibrate distance``."""
    parser.add_argument("trackline", help="track-line recording (/raw or /distance)")
    parser.add_argument("--wall", help="wall recording for the FPN map (same sensor and size)")
    parser.add_argument("--wall-mode", choices=("fpn", "joint"), default="fpn",
                        help="fpn: FPN map from the wall (default); joint: the wall is one more step of the fit")
    parser.add_argument("--wall-distance-m", type=float,
                        help="perpendicular wall distance [m] (default: the wall's truth)")
    parser.add_argument("--reference", help="CSV frame,reference_distance_m (frames 0-based, every frame once)")
    parser.add_argument("-o", "--output", required=True, help="calibration YAML to create or update")
    parser.add_argument("--plots", help="directory for the figures (error vs distance, LUT, FPN map)")
    parser.add_argument("--ranges", choices=("auto", "plane", "truth"), default="auto",
                        help="per-pixel reference ranges: plane d/z or /truth/range_m (default auto, see above)")
    parser.add_argument("--models", default=None,
                        help="comma-separated cyclic-model variants to compare (default all: "
                             "lut,bspline,bspline-0.25m,harmonic)")
    parser.add_argument("--no-reflectivity", action="store_true", help="do not try a reflectivity term")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def read_reference_csv(path, num_frames: int):
    """Reference distance per frame from ``frame,reference_distance_m`` (InputError on any mismatch)."""
    import csv

    import numpy as np

    from rimproc.errors import input_error
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except OSError as exc:
        raise input_error(path, f"cannot read reference CSV ({exc.strerror})") from None
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows or [c.strip() for c in rows[0]] != ["frame", "reference_distance_m"]:
        raise input_error(path, "reference CSV must start with the header 'frame,reference_distance_m'")
    ref = np.full(num_frames, np.nan)
    for line, r in enumerate(rows[1:], start=2):
        if len(r) != 2:
            raise input_error(path, f"line {line}: expected 2 columns, got {len(r)}")
        try:
            frame, dist = int(r[0]), float(r[1])
        except ValueError:
            raise input_error(path, f"line {line}: not a frame number and a distance: {','.join(r)!r}") from None
        if not 0 <= frame < num_frames:
            raise input_error(path, f"line {line}: frame {frame} outside the recording's frames 0..{num_frames - 1}")
        if not np.isnan(ref[frame]):
            raise input_error(path, f"line {line}: frame {frame} listed twice")
        if not (np.isfinite(dist) and dist > 0):
            raise input_error(path, f"line {line}: reference distance must be a positive number, got {r[1]!r}")
        ref[frame] = dist
    missing = np.flatnonzero(np.isnan(ref))
    if missing.size:
        raise input_error(path, f"reference CSV lists {num_frames - missing.size} of the recording's {num_frames} "
                                f"frames (first missing: {missing[0]})")
    return ref


def camera_for(rec, cal):
    """Intrinsics and distortion: from ``cal`` (CalibrationFile or None) if it has them for this size, else /camera."""
    from rimproc.errors import input_error
    from rimproc.model import Distortion, Intrinsics
    if cal is not None:
        intr, dist, size = cal.section("intrinsics"), cal.section("distortion"), cal.data.get("image_size")
        if intr is not None and (size is None or list(size) == [rec.width, rec.height]):
            return Intrinsics.from_mapping(intr), Distortion.from_mapping(dist or {}), "calibration intrinsics"
    if rec.sensor.intrinsics is None:
        raise input_error(rec.path, "has no /camera intrinsics and the calibration file none either "
                                    "(needed to turn the perpendicular reference into per-pixel ranges)")
    return rec.sensor.intrinsics, rec.sensor.distortion, "recording /camera intrinsics"


def range_model(rec, cal, choice: str):
    """``(z_map or None, description)``: how per-pixel reference ranges are formed (see the module help).

    ``cal`` is the existing calibration file (CalibrationFile) or None.
    """
    from rimproc.calib.trackline import ray_z
    from rimproc.errors import input_error
    has_truth = rec.has_truth and "range_m" in rec.truth
    if choice == "truth" and not has_truth:
        raise input_error(rec.path, "has no /truth/range_m for --ranges truth")
    if choice == "truth":
        return None, "truth/range_m"
    intr, dist, source = camera_for(rec, cal)
    if choice == "auto" and has_truth and source != "calibration intrinsics":
        return None, "truth/range_m"
    return ray_z(rec.width, rec.height, intr, dist), f"plane d/z, {source}"


def run(args: argparse.Namespace) -> int:
    """Fit and write the distance calibration."""
    from pathlib import Path

    import numpy as np

    from rimproc.calib.distance import fit_from_steps
    from rimproc.calib.trackline import aggregate_trackline, aggregate_wall
    from rimproc.calibfile import read_calibration, write_calibration_sections
    from rimproc.errors import input_error
    from rimproc.io import open_recording
    from rimproc.progress import progress_bar

    from rimproc.calib.distance import CYCLIC_VARIANTS
    kinds = tuple(CYCLIC_VARIANTS)
    if args.models:
        kinds = tuple(k.strip() for k in args.models.split(",") if k.strip())
        unknown = [k for k in kinds if k not in CYCLIC_VARIANTS]
        if unknown or not kinds:
            raise input_error(None, f"--models: unknown variant(s) {', '.join(unknown) or '(none given)'}; "
                                    f"choose from {', '.join(CYCLIC_VARIANTS)}")
    with open_recording(args.trackline) as rec:
        if args.reference:
            ref = read_reference_csv(args.reference, rec.num_frames)
            ref_source = str(args.reference)
        elif rec.has_truth and "reference_distance_m" in rec.truth:
            ref = np.asarray(rec.read("truth/reference_distance_m"), dtype=float)
            ref_source = "truth/reference_distance_m"
        else:
            raise input_error(args.trackline, "has no /truth/reference_distance_m: give the reference "
                                              "distances with --reference CSV")
        existing = read_calibration(args.output) if Path(args.output).exists() else None  # read once
        z_map, cam_source = range_model(rec, existing, args.ranges)
        wall = None
        if args.wall:
            with open_recording(args.wall) as wrec:
                if (wrec.width, wrec.height) != (rec.width, rec.height):
                    raise input_error(args.wall, f"wall recording is {wrec.width}x{wrec.height} pixels, the "
                                                 f"track line {rec.width}x{rec.height}")
                if wrec.sensor.modulation_hz != rec.sensor.modulation_hz:
                    raise input_error(args.wall, f"wall modulation {wrec.sensor.modulation_hz:g} Hz differs from "
                                                 f"the track line's {rec.sensor.modulation_hz:g} Hz")
                if args.wall_distance_m is not None:
                    d_wall = float(args.wall_distance_m)
                elif wrec.has_truth and "reference_distance_m" in wrec.truth:
                    d_wall = float(np.median(wrec.read("truth/reference_distance_m")))
                else:
                    raise input_error(args.wall, "has no /truth/reference_distance_m: give --wall-distance-m")
                z_wall, wall_source = range_model(wrec, existing, args.ranges)
                wall = aggregate_wall(wrec, d_wall, z_wall)
        bar = progress_bar(total=rec.num_frames, desc="track line", quiet=args.quiet)
        data = aggregate_trackline(rec, ref, z_map, progress=bar.update)
        bar.close()
        if len(np.unique(data.step)) < 2:
            raise input_error(args.trackline, "a track line needs valid data at two or more reference distances")
        cal = fit_from_steps(data, rec.sensor.modulation_hz, wall=wall, reflectivity=not args.no_reflectivity,
                             kinds=kinds, wall_mode=args.wall_mode,
                             wall_distance_m=d_wall if args.wall else float("nan"))
        levels = None
        if rec.has_truth and "reflectance" in rec.truth:
            refl = rec.read("truth/reflectance", 0)
            levels = int(np.unique(np.round(refl[np.isfinite(refl)], 3)).size)
        sensor, size = rec.sensor.sensor, [rec.width, rec.height]
    section, arrays = cal.to_section()
    section.update({"reference_source": ref_source, "range_source": cam_source,
                    "wall_distance_m": float(d_wall) if args.wall else None})
    if levels is not None:
        section["reflectance_levels_in_truth"] = levels
    sections = {"distance": section}
    old = existing.data if existing is not None else {}
    if "sensor" not in old:
        sections["sensor"] = sensor
    if "image_size" not in old:
        sections["image_size"] = size
    elif list(old["image_size"]) != size:
        raise input_error(args.output, f"calibration is for {old['image_size'][0]}x{old['image_size'][1]} pixels, "
                                       f"the track line {size[0]}x{size[1]}")
    inputs = [str(args.trackline)] + ([str(args.wall)] if args.wall else []) + \
             ([str(args.reference)] if args.reference else [])
    write_calibration_sections(args.output, sections, arrays,
                               provenance={"stage": "calibrate distance", "inputs": inputs,
                                           "selected": cal.info.get("selected")})
    if args.plots:
        from rimproc.plots_distance import plot_distance_calibration
        plot_distance_calibration(args.plots, data, cal)
    return 0
