"""Read a camera calibration written by any tool: rim's CAL.yaml, OpenCV FileStorage or ROS ``camera_info`` YAML.

The inverse of :mod:`rimproc.calib.export` for the other tools' files, so that
their calibrations can be scored like rim's:

* **OpenCV FileStorage** (YAML ``%YAML:1.0`` or XML): ``camera_matrix`` (3 x 3) and
  ``distortion_coefficients`` (k1 k2 p1 p2 [k3 [k4 k5 k6]]), optional ``image_width`` /
  ``image_height``, as OpenCV's calibration sample (``calibration.cpp``) writes them; read
  with ``cv2.FileStorage``.
* **ROS camera_info** (camera_calibration_parsers): ``image_width``, ``image_height``,
  ``camera_matrix: {rows, cols, data}``, ``distortion_model`` (``plumb_bob`` or
  ``rational_polynomial``), ``distortion_coefficients: {rows, cols, data}``.
* **rim CAL.yaml** (:class:`rimproc.calibration.Calibration`), with standard deviations and
  a distance model when it has them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rimproc.calibration import Calibration, CameraModel
from rimproc.errors import input_error
from rimproc.model import Distortion, Intrinsics

__all__ = ["CameraFile", "read_camera_file", "CAMERA_FILE_FORMATS"]

#: Formats :func:`read_camera_file` recognises.
CAMERA_FILE_FORMATS = ("rim", "opencv", "ros")


@dataclass(frozen=True)
class CameraFile:
    """A calibration file as read.

    Attributes
    ----------
    path : Path
    format : {"rim", "opencv", "ros"}
    camera : CameraModel
    std : dict
        Standard deviations by parameter name (fx, fy, cx, cy, k1, ...) where the file gives
        them (rim's ``intrinsics_std`` / ``distortion_std``); empty otherwise.
    calibration : Calibration or None
        The whole rim calibration (distance and warm-up models); None for OpenCV and ROS files.
    """

    path: Path
    format: str
    camera: CameraModel
    std: dict = field(default_factory=dict)
    calibration: Calibration | None = None


def _distortion(coefs, path) -> Distortion:
    c = np.asarray(coefs, dtype=float).ravel()
    if c.size not in (4, 5, 8) or not np.all(np.isfinite(c)):
        raise input_error(path, f"distortion_coefficients must be 4, 5 or 8 finite numbers, got {c.size}")
    names = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")
    return Distortion(**{n: float(v) for n, v in zip(names, c)})


def _intrinsics(K, path) -> Intrinsics:
    K = np.asarray(K, dtype=float)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise input_error(path, "camera_matrix must be a finite 3 x 3 matrix with fx, fy > 0")
    return Intrinsics(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), float(K[0, 1]))


def _read_opencv(path: Path) -> CameraFile:
    import cv2

    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except cv2.error as exc:
        raise input_error(path, f"not a readable OpenCV FileStorage file ({str(exc).strip().splitlines()[-1]})") \
            from None
    try:
        K = fs.getNode("camera_matrix").mat()
        D = fs.getNode("distortion_coefficients").mat()
        if K is None or D is None:
            raise input_error(path, "OpenCV FileStorage without camera_matrix and distortion_coefficients")
        w, h = fs.getNode("image_width"), fs.getNode("image_height")
        size = (int(w.real()), int(h.real())) if not w.empty() and not h.empty() else None
    finally:
        fs.release()
    return CameraFile(path, "opencv", CameraModel(_intrinsics(K, path), _distortion(D, path), size))


def _matrix(doc: dict, key: str, path) -> np.ndarray:
    node = doc.get(key)
    if not isinstance(node, dict) or "data" not in node:
        raise input_error(path, f"camera_info: {key} must be a mapping with rows, cols and data")
    try:
        data = np.asarray(node["data"], dtype=float)
        return data.reshape(int(node.get("rows", 1)), int(node.get("cols", data.size)))
    except (TypeError, ValueError) as exc:
        raise input_error(path, f"camera_info: bad {key} ({exc})") from None


def _read_ros(doc: dict, path: Path) -> CameraFile:
    model = doc.get("distortion_model", "plumb_bob")
    if model not in ("plumb_bob", "rational_polynomial"):
        raise input_error(path, f"camera_info: distortion_model {model!r} is not plumb_bob or rational_polynomial")
    K = _matrix(doc, "camera_matrix", path)
    D = _matrix(doc, "distortion_coefficients", path)
    size = None
    if isinstance(doc.get("image_width"), int) and isinstance(doc.get("image_height"), int):
        size = (doc["image_width"], doc["image_height"])
    return CameraFile(path, "ros", CameraModel(_intrinsics(K, path), _distortion(D, path), size))


def _read_rim(path: Path) -> CameraFile:
    cal = Calibration.read(path)
    cam = cal.camera
    if cam is None:
        raise input_error(path, "rim calibration without intrinsics (run rimproc calibrate geometry)")
    std = {}
    for sec in ("intrinsics_std", "distortion_std"):
        for k, v in (cal.section(sec) or {}).items():
            if isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v):
                std[k] = float(v)
    return CameraFile(path, "rim", cam, std, cal)


def read_camera_file(path) -> CameraFile:
    """Read a calibration in any of :data:`CAMERA_FILE_FORMATS`, recognised by its content.

    Raises
    ------
    InputError
        One line naming the file: unreadable, or none of the formats.
    """
    import yaml

    path = Path(path)
    if not path.is_file():
        raise input_error(path, "no such calibration file")
    head = path.read_bytes()[:64].lstrip()
    if head.startswith(b"%YAML") or head.startswith(b"<?xml") or head.startswith(b"<opencv_storage"):
        return _read_opencv(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise input_error(path, f"not YAML ({type(exc).__name__})") from None
    if isinstance(doc, dict) and isinstance(doc.get("camera_matrix"), dict):
        return _read_ros(doc, path)
    if isinstance(doc, dict) and "intrinsics" in doc:
        return _read_rim(path)
    raise input_error(path, "not a calibration this reads (rim CAL.yaml with intrinsics, OpenCV FileStorage "
                            "camera_matrix, ROS camera_info)")
