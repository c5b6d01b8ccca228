"""Azure Kinect Matroska recordings (``k4arecorder`` layout) -> depth-only recordings, read with PyAV.

Layout (Azure Kinect Sensor SDK, "Recording file format"): video tracks named
``DEPTH`` and ``IR`` (``V_MS/VFW/FOURCC`` with FOURCC ``b16g``: 16-bit
big-endian grey, depth in mm), the tags ``K4A_DEPTH_MODE`` (on the depth
track) and ``K4A_START_OFFSET_NS`` (block times are device times minus this
offset), and the device's ``calibration.json`` attachment. Its depth camera
("CALIBRATION_CameraPurposeDepth") holds Brown-Conrady intrinsics
normalised to the 1024 x 1024 sensor with the origin at the top-left pixel's
corner; they are scaled to the depth mode's binned resolution, shifted by the
mode's crop and by half a pixel (pixel centres at integers), as the SDK's
``transformation_get_mode_specific_depth_camera_calibration`` does.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from rimproc.errors import input_error
from rimproc.importers.common import DepthFrame, ImportMeta, pair_by_key, write_depth_recording
from rimproc.model import Distortion, Intrinsics
from rimproc.progress import progress_bar

__all__ = ["DEPTH_MODES", "depth_camera_from_calibration", "import_k4a"]

#: Depth mode -> (binned calibration resolution, crop offset, output size), all (x, y) [px];
#: the Azure Kinect SDK's mode table (src/transformation/mode_specific_calibration.c).
DEPTH_MODES = {
    "NFOV_2X2BINNED": ((512, 512), (96, 90), (320, 288)),
    "NFOV_UNBINNED": ((1024, 1024), (192, 180), (640, 576)),
    "WFOV_2X2BINNED": ((512, 512), (0, 0), (512, 512)),
    "WFOV_UNBINNED": ((1024, 1024), (0, 0), (1024, 1024)),
    "PASSIVE_IR": ((1024, 1024), (0, 0), (1024, 1024)),
}
#: Order of ``ModelParameters`` in calibration.json.
_PARAMS = ("cx", "cy", "fx", "fy", "k1", "k2", "k3", "k4", "k5", "k6", "codx", "cody", "p2", "p1")


def depth_camera_from_calibration(calibration: dict, depth_mode: str, path) -> tuple[Intrinsics, Distortion, float]:
    """The depth camera's pixel intrinsics for a depth mode from a parsed ``calibration.json``.

    Parameters
    ----------
    calibration : dict
        Parsed calibration.json.
    depth_mode : str
        ``K4A_DEPTH_MODE`` tag value, a key of :data:`DEPTH_MODES`.
    path
        For error messages.

    Returns
    -------
    intrinsics : Intrinsics
    distortion : Distortion
        OpenCV rational model (k1..k6, p1, p2).
    metric_radius : float
        Normalised radius within which the distortion model is valid.

    Notes
    -----
    ``cx_px = cx * W_binned - crop_x - 0.5``, ``fx_px = fx * W_binned`` (and the
    same in y): the JSON's principal point and focal length are fractions of
    the sensor size with the origin at the top-left pixel's corner.
    """
    if depth_mode not in DEPTH_MODES:
        raise input_error(path, f"unknown K4A_DEPTH_MODE {depth_mode!r} (expected one of {', '.join(DEPTH_MODES)})")
    try:
        cams = calibration["CalibrationInformation"]["Cameras"]
        cam = next(c for c in cams if c.get("Purpose") == "CALIBRATION_CameraPurposeDepth")
        intr = cam["Intrinsics"]
        model = intr["ModelType"]
        params = [float(v) for v in intr["ModelParameters"]]
        sensor_w, sensor_h = int(cam["SensorWidth"]), int(cam["SensorHeight"])
        metric_radius = float(cam.get("MetricRadius", np.nan))
    except (KeyError, TypeError, ValueError, StopIteration):
        raise input_error(path, "calibration.json has no depth camera with intrinsics "
                                "(CalibrationInformation/Cameras, Purpose CALIBRATION_CameraPurposeDepth)") from None
    if model != "CALIBRATION_LensDistortionModelBrownConrady":
        raise input_error(path, f"depth camera lens model {model!r} is not supported "
                                "(CALIBRATION_LensDistortionModelBrownConrady)")
    if len(params) < len(_PARAMS):
        raise input_error(path, f"depth camera has {len(params)} model parameters, expected {len(_PARAMS)}")
    if (sensor_w, sensor_h) != (1024, 1024):
        raise input_error(path, f"depth camera calibration is for a {sensor_w}x{sensor_h} sensor, expected 1024x1024")
    p = dict(zip(_PARAMS, params))
    (bw, bh), (ox, oy), _ = DEPTH_MODES[depth_mode]
    intrinsics = Intrinsics(fx=p["fx"] * bw, fy=p["fy"] * bh, cx=p["cx"] * bw - ox - 0.5, cy=p["cy"] * bh - oy - 0.5)
    distortion = Distortion(k1=p["k1"], k2=p["k2"], p1=p["p1"], p2=p["p2"], k3=p["k3"],
                            k4=p["k4"], k5=p["k5"], k6=p["k6"])
    return intrinsics, distortion, metric_radius


def _tag(container, stream, name: str) -> str | None:
    for md in (stream.metadata if stream is not None else {}, container.metadata):
        for k, v in md.items():
            if k.upper() == name:
                return v
    return None


def import_k4a(mkv, out, quiet: bool = True, sensor: str = "azure-kinect", modulation_hz: float | None = None) -> dict:
    """Import an Azure Kinect recording's depth (and IR, as amplitude) as a depth-only recording.

    Parameters
    ----------
    mkv : path-like
        Matroska file in the Azure Kinect layout.
    out : path-like
        Recording to write.
    quiet : bool
        No progress bar.
    sensor : str
        Sensor name for the recording.
    modulation_hz : float or None
        Stored when given; the Azure Kinect mixes several frequencies, so NaN by default.

    Returns
    -------
    dict
        Summary from :func:`~rimproc.importers.common.write_depth_recording`.

    Raises
    ------
    InputError
        Not a Matroska file, no DEPTH track, a track that is not 16-bit grey,
        no calibration.json or an unusable one, unknown depth mode, frame size
        that disagrees with the depth mode, non-monotonic timestamps, truncated data.

    Notes
    -----
    Device time of a frame ``t = pts * time_base + K4A_START_OFFSET_NS * 1e-9`` [s];
    depth holds z [mm] (0 = no return), converted to radial distance [m];
    the IR image of the same time stamp becomes ``/amplitude``.
    """
    import av
    import av.logging

    path = Path(mkv)
    if not path.is_file():
        raise input_error(path, "no such file")
    # FFmpeg reports a cut-off Matroska file only in its log ("File ended prematurely"), so the
    # errors logged while reading are captured and a truncated file is refused, not half imported
    level = av.logging.get_level()
    av.logging.set_level(av.logging.ERROR)
    try:
        with av.logging.Capture(True) as logs:
            try:
                container = av.open(str(path))
            except (av.error.FFmpegError, OSError, UnicodeDecodeError) as exc:
                raise input_error(path, f"not a readable Matroska file ({_line(exc)})") from None
            try:
                _truncation_check(logs, path)
                summary = _import_open(container, path, out, quiet, sensor, lambda: _truncation_check(logs, path),
                                       modulation_hz)
            except av.error.FFmpegError as exc:
                raise input_error(path, f"cannot decode, truncated or corrupt ({_line(exc)})") from None
            finally:
                container.close()
    finally:
        av.logging.set_level(level)
    return summary


def _truncation_check(logs, path) -> None:
    for _, _, message in logs:
        if "prematurely" in message or "truncat" in message.lower():
            raise input_error(path, f"truncated file ({message.strip()})")


def _line(exc: BaseException) -> str:
    return (str(exc).strip() or type(exc).__name__).splitlines()[0]


def _import_open(container, path: Path, out, quiet: bool, sensor: str, check=lambda: None,
                 modulation_hz: float | None = None) -> dict:
    if "matroska" not in container.format.name:
        raise input_error(path, f"is {container.format.name}, not a Matroska recording")
    video = {s.metadata.get("title", s.metadata.get("TITLE", "")): s for s in container.streams.video}
    depth = video.get("DEPTH")
    if depth is None:
        raise input_error(path, f"missing DEPTH track (video tracks: {', '.join(map(repr, video)) or 'none'})")
    ir = video.get("IR")
    for name, s in (("DEPTH", depth), ("IR", ir)):
        if s is not None and (s.codec_context.name != "rawvideo" or s.codec_context.format is None
                              or s.codec_context.format.name != "gray16be"):
            fmt = s.codec_context.format.name if s.codec_context.format is not None else "?"
            raise input_error(path, f"{name} track is {s.codec_context.name}/{fmt}, expected rawvideo gray16be (b16g)")
    calib_name = _tag(container, None, "K4A_CALIBRATION_FILE") or "calibration.json"
    attach = [s for s in container.streams if s.type == "attachment" and s.name == calib_name]
    if not attach:
        raise input_error(path, f"missing {calib_name} attachment (the device calibration)")
    try:
        calibration = json.loads(bytes(attach[0].data).decode("utf-8").rstrip("\x00"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise input_error(path, f"{calib_name} is not valid JSON ({_line(exc)})") from None
    mode = _tag(container, depth, "K4A_DEPTH_MODE")
    if mode is None:
        raise input_error(path, "missing K4A_DEPTH_MODE tag")
    intr, dist, metric_radius = depth_camera_from_calibration(calibration, mode, path)
    w_mode, h_mode = DEPTH_MODES[mode][2]
    if (depth.codec_context.width, depth.codec_context.height) != (w_mode, h_mode):
        raise input_error(path, f"DEPTH track is {depth.codec_context.width}x{depth.codec_context.height}, "
                                f"depth mode {mode} gives {w_mode}x{h_mode}")
    try:
        offset_s = int(_tag(container, None, "K4A_START_OFFSET_NS") or 0) * 1e-9
    except ValueError:
        raise input_error(path, "K4A_START_OFFSET_NS is not an integer") from None

    streams = [depth] + ([ir] if ir is not None else [])
    total = depth.frames or None

    def items():
        for packet in container.demux(streams):
            for frame in packet.decode():
                if frame.pts is None:
                    raise input_error(path, f"{packet.stream.metadata.get('title')} frame without a time stamp")
                if packet.stream is depth:
                    yield True, frame.pts, (frame.pts, frame.to_ndarray())
                else:
                    yield False, frame.pts, frame.to_ndarray().astype(np.float32)
        check()

    def frames():
        for count, ((pts, img), ir_img) in enumerate(pair_by_key(items())):
            if ir is not None and ir_img is None:
                ir_img = np.full(img.shape, np.nan, np.float32)
            yield DepthFrame(float(pts * depth.time_base) + offset_s, img.astype(np.float64) * 1e-3, ir_img,
                             label=f"DEPTH frame {count} (pts {pts})")

    attrs = {"k4a_depth_mode": mode, "k4a_metric_radius": metric_radius, "k4a_start_offset_s": offset_s}
    serial = _tag(container, None, "K4A_DEVICE_SERIAL_NUMBER")
    if serial:
        attrs["k4a_device_serial_number"] = serial
    rate = depth.average_rate or depth.guessed_rate
    meta = ImportMeta(kind="k4a", sensor=sensor, intrinsics=intr, distortion=dist, z_depth=True,
                      attrs=tuple(attrs.items()), modulation_hz=modulation_hz,
                      frame_rate_hz=float(rate) if rate else None, camera_source="device factory calibration")
    bar = progress_bar(frames(), total=total, desc="import", quiet=quiet, leave=False)
    return write_depth_recording(out, path, bar, meta)
