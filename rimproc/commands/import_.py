"""rimproc import rosbag|k4a|images|npz INPUT -o REC.h5 [options] -- import a real recording.

Kinds:
  rosbag   ROS 1 .bag or ROS 2 bag (folder, .db3, .mcap): sensor_msgs/Image depth
           (16UC1 mm or 32FC1 m, z-depth per REP 118 unless --radial; or CompressedImage
           in image_transport's compressedDepth png format) and camera_info
  k4a      Azure Kinect Matroska (DEPTH and IR tracks, calibration.json attachment)
  images   folder of 16-bit PNG/TIFF distance or z-depth images (--scale 1/5000 for TUM)
  npz      NumPy .npz/.npy: taps [T,4,H,W] (-> /raw) or distance [T,H,W]

The output is a recording with source="import:<kind>": depth-only imports hold
/distance (radial, metres, NaN where there is no return), /amplitude when the
input has one, and no /raw. Bad input (missing topic, unknown encoding, images of
mixed sizes, non-monotonic timestamps, corrupt files) exits with code 2 and one line.
"""

from __future__ import annotations

import argparse

def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``rimproc import``: one sub-command per input kind."""
    sub = parser.add_subparsers(dest="kind", metavar="KIND", parser_class=type(parser))
    sub.required = True
    for kind, (add_kind_arguments, run_kind, help_text) in KINDS.items():
        p = sub.add_parser(kind, help=help_text, description=f"rimproc import {kind}: {help_text}.")
        p.add_argument("input", help="input file or folder")
        p.add_argument("-o", "--output", required=True, help="output recording REC.h5 (written atomically)")
        p.add_argument("--quiet", action="store_true", help="no progress bar")
        p.add_argument("--sensor", default=None, help="sensor name stored in the recording")
        p.add_argument("--modulation-hz", type=float, default=None,
                       help="modulation frequency [Hz] stored in the recording (unknown, NaN, by default; "
                            "NumPy taps need it unless the file has it)")
        add_kind_arguments(p)
        p.set_defaults(_import=run_kind)


def _add_rosbag(p: argparse.ArgumentParser) -> None:
    p.add_argument("--distance-topic", required=True, help="sensor_msgs/Image topic of z-depth (or radial distance)")
    p.add_argument("--amplitude-topic", default=None, help="sensor_msgs/Image topic of amplitude / IR")
    p.add_argument("--camera-info-topic", default=None,
                   help="sensor_msgs/CameraInfo topic (default: the bag's only one)")
    p.add_argument("--radial", action="store_true", help="the distance topic holds radial distance, not z-depth")
    p.add_argument("--rectified", action="store_true",
                   help="the images are rectified (image_rect): intrinsics from camera_info's P, no distortion")
    p.add_argument("--time-source", choices=("header", "bag"), default="header",
                   help="frame times from the images' header stamps (default) or the bag's receive times "
                        "(for drivers that leave the stamps empty)")


def _add_k4a(p: argparse.ArgumentParser) -> None:
    del p  # the recording says everything


def _add_camera(p: argparse.ArgumentParser) -> None:
    p.add_argument("--z-depth", action="store_true", help="the values are z-depth: convert to radial distance")
    p.add_argument("--intrinsics", default=None, metavar="FX,FY,CX,CY[,SKEW]", help="pinhole intrinsics [px]")
    p.add_argument("--distortion", default=None, metavar="K1,K2,P1,P2[,K3[,K4,K5,K6]]",
                   help="Brown-Conrady distortion, OpenCV order (write --distortion=-0.2,... for a negative k1)")
    p.add_argument("--calibration", default=None, metavar="CAL.yaml",
                   help="take intrinsics and distortion from a calibration file")


def _add_images(p: argparse.ArgumentParser) -> None:
    p.add_argument("--distance-glob", default="*.png", help="distance / depth images (default *.png)")
    p.add_argument("--amplitude-glob", default=None, help="amplitude images, same count and order")
    p.add_argument("--scale", default=None, metavar="S",
                   help="metres per count of integer images (default 0.001; TUM RGB-D: 1/5000 or tum)")
    p.add_argument("--timestamps", default=None, metavar="FILE",
                   help="one time [s] a line, or 'time name' lines (TUM depth.txt)")
    p.add_argument("--frame-rate", type=float, default=30.0, help="frame rate [Hz] without --timestamps (default 30)")
    _add_camera(p)


def _add_npz(p: argparse.ArgumentParser) -> None:
    p.add_argument("--frame-rate", type=float, default=None, help="frame rate [Hz] when the file has no time_s")
    p.add_argument("--scale", default=None, metavar="S",
                   help="metres per count of an integer distance array (e.g. 0.001 or 1/1000 for mm)")
    _add_camera(p)


def _camera_args(args):
    """Intrinsics and distortion from --intrinsics/--distortion or --calibration (None, None if absent)."""
    from rimproc.errors import InputError, input_error
    from rimproc.importers.common import parse_floats
    from rimproc.model import Distortion, Intrinsics

    intr = dist = None
    if args.calibration:
        from rimproc.calibration import Calibration

        cal = Calibration.read(args.calibration)
        if cal.camera is None:
            raise input_error(args.calibration, "has no intrinsics section")
        intr, dist = cal.camera.intrinsics, cal.camera.distortion
    if args.intrinsics:
        v = parse_floats(args.intrinsics, "--intrinsics", (4, 5))
        intr = Intrinsics(*v)
    if args.distortion:
        v = parse_floats(args.distortion, "--distortion", (4, 5, 8))
        dist = Distortion(**dict(zip(("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"), v)))
    if dist is not None and intr is None:
        raise InputError("--distortion needs --intrinsics")
    return intr, dist


def _scale_arg(args) -> float | None:
    """--scale parsed (metres per count), None when not given."""
    from rimproc.importers.common import parse_scale

    return parse_scale(args.scale) if args.scale is not None else None


def _run_rosbag(args) -> dict:
    from rimproc.importers.rosbag import RosbagOptions, import_rosbag

    opt = RosbagOptions(args.distance_topic, args.amplitude_topic, args.camera_info_topic, args.radial, args.sensor,
                        time_source=args.time_source, modulation_hz=args.modulation_hz, rectified=args.rectified)
    return import_rosbag(args.input, args.output, opt, quiet=args.quiet)


def _run_k4a(args) -> dict:
    from rimproc.importers.k4a import import_k4a

    return import_k4a(args.input, args.output, quiet=args.quiet, sensor=args.sensor or "azure-kinect",
                      modulation_hz=args.modulation_hz)


def _run_images(args) -> dict:
    from rimproc.importers.images import ImagesOptions, import_images
    from rimproc.model import Distortion

    intr, dist = _camera_args(args)
    opt = ImagesOptions(distance_glob=args.distance_glob, amplitude_glob=args.amplitude_glob,
                        scale_m=_scale_arg(args),
                        timestamps=args.timestamps, frame_rate_hz=args.frame_rate, z_depth=args.z_depth,
                        intrinsics=intr, distortion=dist or Distortion(), sensor=args.sensor or "unknown",
                        modulation_hz=args.modulation_hz)
    return import_images(args.input, args.output, opt, quiet=args.quiet)


def _run_npz(args) -> dict:
    from rimproc.importers.npz import NpzOptions, import_npz

    intr, dist = _camera_args(args)
    opt = NpzOptions(modulation_hz=args.modulation_hz, frame_rate_hz=args.frame_rate,
                     scale_m=_scale_arg(args), z_depth=args.z_depth,
                     sensor=args.sensor, intrinsics=intr, distortion=dist)
    return import_npz(args.input, args.output, opt, quiet=args.quiet)


#: kind -> (function adding its arguments, function running it, one-line help)
KINDS = {
    "rosbag": (_add_rosbag, _run_rosbag, "ROS 1 / ROS 2 bag of depth images"),
    "k4a": (_add_k4a, _run_k4a, "Azure Kinect Matroska recording"),
    "images": (_add_images, _run_images, "folder of 16-bit PNG / TIFF images"),
    "npz": (_add_npz, _run_npz, "NumPy .npz / .npy arrays (taps or distance)"),
}


def run(args: argparse.Namespace) -> int:
    """Import one input; prints a one-line summary unless --quiet."""
    from pathlib import Path

    from rimproc.errors import input_error

    if Path(args.output).resolve() == Path(args.input).resolve():
        raise input_error(args.output, "output would overwrite the input")
    summary = args._import(args)
    if not args.quiet:
        extra = f", {100 * summary['valid_fraction']:.1f}% valid pixels" if "valid_fraction" in summary else ""
        print(f"{args.output}: {summary['frames']} frames {summary['width']}x{summary['height']} "
              f"imported from {args.kind}{extra}")
    return 0
