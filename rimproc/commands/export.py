"""rimproc export CAL.yaml --format opencv|ros -o FILE -- export the camera intrinsics.

Writes the calibration's intrinsics and distortion (k1, k2, p1, p2, k3) as
OpenCV FileStorage YAML (camera_matrix, distortion_coefficients, image_width,
image_height; readable by cv2.FileStorage) or as a ROS camera_info YAML
(plumb_bob model; readable by camera_calibration_parsers).
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``rimproc export``."""
    parser.add_argument("calibration", help="calibration file (YAML)")
    parser.add_argument("--format", required=True, choices=("opencv", "ros"), help="output format")
    parser.add_argument("-o", "--output", required=True, help="output file")


def run(args: argparse.Namespace) -> int:
    """Export and say where."""
    from rimproc.calib.export import export_calibration
    from rimproc.calibfile import read_calibration

    cal = read_calibration(args.calibration)
    path = export_calibration(cal, args.format, args.output)
    print(f"wrote {path}")
    return 0
