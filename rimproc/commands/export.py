"""rimproc export CAL.yaml --format opencv|ros -o FILE -- export the camera intrinsics.

Writes the calibration's intrinsics and distortion (k1, k2, p1, p2, k3, and
k4..k6 of OpenCV's rational model when non-zero) as
OpenCV FileStorage YAML (camera_matrix, distortion_coefficients, image_width,
image_height; readable by cv2.FileStorage) or as a ROS camera_info YAML
(plumb_bob, or rational_polynomial with 8 coefficients; readable by
camera_calibration_parsers).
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
    from rimproc.calibration import Calibration
    from rimproc.commands._outputs import refuse_overwriting_inputs

    refuse_overwriting_inputs(args.output, args.calibration)
    path = export_calibration(Calibration.read(args.calibration), args.format, args.output)
    print(f"wrote {path}")
    return 0
