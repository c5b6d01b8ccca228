"""Export a calibration's intrinsics as OpenCV FileStorage YAML or ROS ``camera_info`` YAML."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rimproc.calibfile import CalibrationFile
from rimproc.errors import input_error
from rimproc.io import atomic_output

__all__ = ["FORMATS", "camera_model", "export_opencv", "export_ros", "export_calibration"]

FORMATS = ("opencv", "ros")


def camera_model(cal: CalibrationFile) -> tuple[tuple[int, int], np.ndarray, np.ndarray, str]:
    """(image size (W, H), K (3, 3), distortion (5,) k1 k2 p1 p2 k3, sensor name) of a calibration file.

    Raises
    ------
    InputError
        When the file lacks image_size, intrinsics or distortion numbers.
    """
    d = cal.data
    try:
        w, h = (int(v) for v in d["image_size"])
        i = d["intrinsics"]
        K = np.array([[float(i["fx"]), float(i.get("skew", 0.0)), float(i["cx"])],
                      [0.0, float(i["fy"]), float(i["cy"])], [0.0, 0.0, 1.0]])
        dist = d.get("distortion") or {}
        D = np.array([float(dist.get(k, 0.0)) for k in ("k1", "k2", "p1", "p2", "k3")])
    except (KeyError, TypeError, ValueError):
        raise input_error(cal.path, "needs image_size [W, H] and intrinsics {fx, fy, cx, cy} to export") from None
    return (w, h), K, D, str(d.get("sensor", "camera"))


def export_opencv(cal: CalibrationFile, path) -> Path:
    """Write OpenCV FileStorage YAML (camera_matrix, distortion_coefficients, image_width/height)."""
    import cv2

    (w, h), K, D, _ = camera_model(cal)
    path = Path(path)
    with atomic_output(path, suffix=".yaml") as tmp:
        fs = cv2.FileStorage(str(tmp), cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_FORMAT_YAML)
        fs.write("image_width", w)
        fs.write("image_height", h)
        fs.write("camera_matrix", K)
        fs.write("distortion_coefficients", D.reshape(1, 5))
        fs.release()
    return path


def export_ros(cal: CalibrationFile, path) -> Path:
    """Write a ROS ``camera_info`` YAML (camera_calibration_parsers layout, plumb_bob model)."""
    import yaml

    (w, h), K, D, name = camera_model(cal)
    P = np.hstack([K, np.zeros((3, 1))])
    doc = {
        "image_width": w,
        "image_height": h,
        "camera_name": name,
        "camera_matrix": {"rows": 3, "cols": 3, "data": [float(v) for v in K.ravel()]},
        "distortion_model": "plumb_bob",
        "distortion_coefficients": {"rows": 1, "cols": 5, "data": [float(v) for v in D]},
        "rectification_matrix": {"rows": 3, "cols": 3, "data": [float(v) for v in np.eye(3).ravel()]},
        "projection_matrix": {"rows": 3, "cols": 4, "data": [float(v) for v in P.ravel()]},
    }
    path = Path(path)
    with atomic_output(path) as tmp:
        tmp.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def export_calibration(cal: CalibrationFile, fmt: str, path) -> Path:
    """Export ``cal`` in format ``fmt`` (one of FORMATS) to ``path``."""
    if fmt == "opencv":
        return export_opencv(cal, path)
    if fmt == "ros":
        return export_ros(cal, path)
    raise input_error(None, f"unknown export format {fmt!r} (choose {', '.join(FORMATS)})")
