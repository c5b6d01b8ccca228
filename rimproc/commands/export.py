"""rimproc export CAL.yaml|REC.h5 --format opencv|ros|mot|ply -o OUT -- export a camera model, truth or point clouds.

``opencv`` / ``ros``: the intrinsics and distortion of a calibration file, or
of a recording's own /camera (a device's factory calibration, say), as OpenCV
FileStorage YAML (camera_matrix, distortion_coefficients 1x5, or 1x8 with
OpenCV's rational model k4..k6; readable by cv2.FileStorage) or as a ROS
camera_info YAML (plumb_bob with 5 coefficients, or rational_polynomial with
8; the layout camera_calibration_parsers reads).

``mot`` (REC.h5 with /truth/people): the truth as a MOTChallenge sequence in
MOT17 layout, OUT/<scene>/gt/gt.txt + OUT/<scene>/seqinfo.ini, so TrackEval
or motmetrics score ``tracks.csv`` of ``rimproc track`` unchanged.

``ply`` (REC.h5): one binary PLY a frame, OUT/frame_000000.ply and on (xyz in
metres in the camera frame, the amplitude as ``intensity``, invalid pixels
left out); ``--frames A-B`` (0-based, inclusive) for some frames only,
``--calibration CAL.yaml`` for calibrated rays instead of /camera.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``rimproc export``."""
    parser.add_argument("input", metavar="CAL.yaml|REC.h5", help="calibration file (YAML) or recording (HDF5)")
    parser.add_argument("--format", required=True, choices=("opencv", "ros", "mot", "ply"), help="output format")
    parser.add_argument("-o", "--output", required=True, help="output file (opencv, ros) or folder (mot, ply)")
    parser.add_argument("--frames", metavar="A-B", help="ply: frames to export (0-based, inclusive)")
    parser.add_argument("--calibration", metavar="CAL.yaml", help="ply: camera model for the rays")
    parser.add_argument("--quiet", action="store_true", help="no summary line")


def _is_recording(path: str) -> bool:
    return path.lower().endswith((".h5", ".hdf5"))


def run(args: argparse.Namespace) -> int:
    """Export and say where."""
    from rimproc.commands._outputs import refuse_overwriting_inputs
    from rimproc.errors import input_error

    refuse_overwriting_inputs(args.output, args.input, args.calibration)
    if args.format in ("mot", "ply") and not _is_recording(args.input):
        raise input_error(args.input, f"--format {args.format} exports a recording (REC.h5)")
    if args.format == "mot":
        from rimproc.score.mot_export import export_mot_truth
        path = export_mot_truth(args.input, args.output)
    elif args.format == "ply":
        from rimproc.pointcloud import export_ply
        path = export_ply(args.input, args.output, frames=args.frames, calibration=args.calibration)
    else:
        from rimproc.calib.export import export_calibration, recording_calibration
        from rimproc.calibration import Calibration

        cal = recording_calibration(args.input) if _is_recording(args.input) else Calibration.read(args.input)
        path = export_calibration(cal, args.format, args.output)
    if not args.quiet:
        print(f"wrote {path}")
    return 0
