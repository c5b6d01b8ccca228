"""Export a calibration's intrinsics as OpenCV FileStorage YAML or ROS ``camera_info`` YAML."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rimproc.calibration import Calibration
from rimproc.errors import input_error
from rimproc.io import atomic_output

__all__ = ["FORMATS", "camera_model", "export_opencv", "export_ros", "export_calibration", "recording_calibration"]

FORMATS = ("opencv", "ros")


def camera_model(cal) -> tuple[tuple[int, int], np.ndarray, np.ndarray, str]:
    """(image size (W, H), K (3, 3), distortion, sensor name) of a calibration.

    The distortion is OpenCV's order: ``k1 k2 p1 p2 k3`` (5), or with the
    rational model's ``k4 k5 k6`` (8) when any of those is non-zero.

    Raises
    ------
    InputError
        When the calibration lacks image_size or intrinsics.
    """
    cam = cal.camera
    if cam is None or cam.image_size is None:
        raise input_error(cal.path, "needs image_size [W, H] and intrinsics {fx, fy, cx, cy} to export")
    return tuple(cam.image_size), cam.intrinsics.matrix(), cam.distortion.opencv(), str(cal.sensor or "camera")


def recording_calibration(recording) -> Calibration:
    """A recording's own ``/camera`` (and sensor name) as a :class:`Calibration`, for export.

    Raises
    ------
    InputError
        When the recording has no ``/camera`` intrinsics.
    """
    from rimproc.calibration import CameraModel
    from rimproc.io import as_recording

    with as_recording(recording) as rec:
        cam = CameraModel.from_sensor(rec.sensor)
        if cam is None:
            raise input_error(rec.path, "has no /camera intrinsics to export")
        return Calibration.from_sections({"sensor": rec.sensor.sensor, **cam.sections()}, path=rec.path)


def export_opencv(cal: Calibration, path) -> Path:
    """Write OpenCV FileStorage YAML (camera_matrix, distortion_coefficients, image_width/height)."""
    import cv2

    (w, h), K, D, _ = camera_model(cal)
    path = Path(path)
    with atomic_output(path, suffix=".yaml") as tmp:
        fs = cv2.FileStorage(str(tmp), cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_FORMAT_YAML)
        fs.write("image_width", w)
        fs.write("image_height", h)
        fs.write("camera_matrix", K)
        fs.write("distortion_coefficients", D.reshape(1, -1))
        fs.release()
    return path


def export_ros(cal: Calibration, path) -> Path:
    """Write a ROS ``camera_info`` YAML (camera_calibration_parsers layout; plumb_bob, or rational_polynomial with k4..k6)."""
    import yaml

    (w, h), K, D, name = camera_model(cal)
    P = np.hstack([K, np.zeros((3, 1))])
    doc = {
        "image_width": w,
        "image_height": h,
        "camera_name": name,
        "camera_matrix": {"rows": 3, "cols": 3, "data": [float(v) for v in K.ravel()]},
        "distortion_model": "rational_polynomial" if D.size == 8 else "plumb_bob",
        "distortion_coefficients": {"rows": 1, "cols": int(D.size), "data": [float(v) for v in D]},
        "rectification_matrix": {"rows": 3, "cols": 3, "data": [float(v) for v in np.eye(3).ravel()]},
        "projection_matrix": {"rows": 3, "cols": 4, "data": [float(v) for v in P.ravel()]},
    }
    path = Path(path)
    with atomic_output(path) as tmp:
        tmp.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def export_calibration(cal: Calibration, fmt: str, path) -> Path:
    """Export ``cal`` in format ``fmt`` (one of FORMATS) to ``path``."""
    if fmt == "opencv":
        return export_opencv(cal, path)
    if fmt == "ros":
        return export_ros(cal, path)
    raise input_error(None, f"unknown export format {fmt!r} (choose {', '.join(FORMATS)})")
