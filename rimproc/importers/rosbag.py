"""ROS 1 (``.bag``) and ROS 2 (directory, ``.db3``, ``.mcap``) bags of depth images -> recordings.

Reads ``sensor_msgs/Image`` depth (and optional amplitude) topics and a
``sensor_msgs/CameraInfo`` topic with the ``rosbags`` library. Encodings
``16UC1`` / ``mono16`` hold millimetres, ``32FC1`` metres (REP 118). Depth
topics may also be ``sensor_msgs/CompressedImage`` in image_transport's
``compressedDepth`` PNG format (16UC1 as is; 32FC1 as quantised inverse depth). ROS
depth images hold z-depth, converted to radial distance with the
camera_info intrinsics and distortion unless the topic already holds radial
distance (``radial=True``). Frame times are the images' header stamps.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rimproc.errors import input_error
from rimproc.importers.common import DepthFrame, ImportMeta, pair_by_key, write_depth_recording
from rimproc.model import Distortion, Intrinsics
from rimproc.progress import progress_bar

__all__ = ["RosbagOptions", "import_rosbag", "image_to_array", "compressed_depth_to_array", "camera_from_info",
           "ENCODINGS"]

#: Supported image encodings -> (numpy dtype, metres per count).
ENCODINGS = {"16UC1": (np.uint16, 1e-3), "mono16": (np.uint16, 1e-3), "32FC1": (np.float32, 1.0)}
_IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/Image")
_COMPRESSED_TYPES = ("sensor_msgs/msg/CompressedImage", "sensor_msgs/CompressedImage")
_INFO_TYPES = ("sensor_msgs/msg/CameraInfo", "sensor_msgs/CameraInfo")


@dataclass(frozen=True)
class RosbagOptions:
    """What to read from a bag.

    Attributes
    ----------
    distance_topic : str
        Image topic of z-depth (or radial distance with ``radial``).
    amplitude_topic : str or None
        Image topic of amplitude / IR, matched to the depth frames by header stamp
        (a depth frame without one gets a NaN amplitude image).
    camera_info_topic : str or None
        None: the bag's only CameraInfo topic, if it has exactly one.
    radial : bool
        The distance topic already holds radial distance (no conversion).
    sensor : str or None
        Sensor name (default: the images' ``frame_id``).
    time_source : {"header", "bag"}
        Frame times from the header stamps, or from the bag's receive (log) times.
    modulation_hz : float or None
        Stored in the recording when known (NaN otherwise).
    rectified : bool
        The images are rectified: intrinsics from camera_info's P, no distortion.
    """

    distance_topic: str
    amplitude_topic: str | None = None
    camera_info_topic: str | None = None
    radial: bool = False
    sensor: str | None = None
    time_source: str = "header"
    modulation_hz: float | None = None
    rectified: bool = False


def image_to_array(msg, path, topic: str, index: int, scale: bool = True) -> np.ndarray:
    """Decode a ``sensor_msgs/Image`` message of a supported encoding.

    Parameters
    ----------
    msg : sensor_msgs/Image
    path, topic, index
        For error messages.
    scale : bool
        Return metres (depth topics) instead of raw values (amplitude topics).

    Returns
    -------
    (H, W) float64
        Metres (``scale``) or raw values.
    """
    enc = str(msg.encoding)
    if enc not in ENCODINGS:
        raise input_error(path, f"topic {topic} message {index}: unknown encoding {enc!r} "
                                f"(supported: {', '.join(ENCODINGS)})")
    dtype, metres = ENCODINGS[enc]
    dt = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.asarray(msg.data, dtype=np.uint8)
    if h <= 0 or w <= 0 or step < w * dt.itemsize or data.size != h * step:
        raise input_error(path, f"topic {topic} message {index}: {data.size} bytes do not make a "
                                f"{w}x{h} {enc} image with step {step}")
    rows = data.reshape(h, step)[:, : w * dt.itemsize]
    img = np.ascontiguousarray(rows).view(dt).reshape(h, w).astype(np.float64)
    return img * metres if scale else img


def compressed_depth_to_array(msg, path, topic: str, index: int) -> np.ndarray:
    """Decode a ``compressedDepth`` ``sensor_msgs/CompressedImage`` to metres, ``(H, W)`` float64.

    Notes
    -----
    image_transport's compressed_depth codec: 12 header bytes (int32 format,
    float32 ``A``, ``B``) then a 16-bit PNG. For 16UC1 the PNG holds the mm
    values; for 32FC1 it holds quantised inverse depth ``q`` with
    ``z = A / (q - B)`` [m], ``q = 0`` meaning no return.
    """
    import struct

    import cv2

    fmt = str(msg.format)
    enc, _, rest = fmt.partition(";")
    enc, rest = enc.strip(), rest.strip()
    where = f"topic {topic} message {index}"
    if not rest.startswith("compressedDepth"):
        raise input_error(path, f"{where}: unknown encoding {fmt!r} (compressed depth must be "
                                "'16UC1; compressedDepth png' or '32FC1; compressedDepth png')")
    if rest not in ("compressedDepth", "compressedDepth png"):
        raise input_error(path, f"{where}: compressed depth format {fmt!r} is not supported (png only)")
    data = np.asarray(msg.data, dtype=np.uint8).tobytes()
    if len(data) <= 12:
        raise input_error(path, f"{where}: compressed depth message of {len(data)} bytes has no image")
    quant_a, quant_b = struct.unpack("<ff", data[4:12])
    img = cv2.imdecode(np.frombuffer(data, np.uint8, offset=12), cv2.IMREAD_UNCHANGED)
    if img is None or img.ndim != 2 or img.dtype != np.uint16:
        raise input_error(path, f"{where}: compressed depth image is not a 16-bit grey PNG (corrupt?)")
    if enc == "16UC1":
        return img.astype(np.float64) * 1e-3
    if enc == "32FC1":
        q = img.astype(np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(q > 0, np.float64(np.float32(quant_a)) / (q - np.float64(np.float32(quant_b))), np.nan)
    raise input_error(path, f"{where}: unknown encoding {enc!r} in compressed depth (16UC1 or 32FC1)")


def camera_from_info(info, path, topic: str, rectified: bool = False) -> tuple[Intrinsics, Distortion, int, int]:
    """Intrinsics, distortion and image size from a ``sensor_msgs/CameraInfo`` (ROS 1 or 2 field names).

    With ``rectified`` (images already undistorted, e.g. ``image_rect``) the
    intrinsics are the projection matrix P's left 3x3 block and there is no
    distortion, as the camera_info documentation prescribes for rectified images.
    """
    if rectified:
        pm = np.asarray(getattr(info, "p", getattr(info, "P", None)), dtype=float)
        if pm.size != 12 or not np.all(np.isfinite(pm)) or pm[0] <= 0 or pm[5] <= 0:
            raise input_error(path, f"topic {topic}: camera_info has no valid P matrix (needed with --rectified)")
        pm = pm.reshape(3, 4)
        intr = Intrinsics(fx=pm[0, 0], fy=pm[1, 1], cx=pm[0, 2], cy=pm[1, 2], skew=pm[0, 1])
        return intr, Distortion(), int(info.width), int(info.height)
    k = np.asarray(getattr(info, "k", getattr(info, "K", None)), dtype=float)
    d = np.asarray(getattr(info, "d", getattr(info, "D", None)), dtype=float)
    if k.size != 9 or not np.all(np.isfinite(k)) or k[0] <= 0 or k[4] <= 0:
        raise input_error(path, f"topic {topic}: camera_info has no valid K matrix")
    if int(info.binning_x) > 1 or int(info.binning_y) > 1 or int(info.roi.width) or int(info.roi.height):
        raise input_error(path, f"topic {topic}: camera_info uses binning or a region of interest, "
                                "which this importer does not apply")
    model = str(info.distortion_model)
    names = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")
    if model in ("plumb_bob", "rational_polynomial") or (model == "" and d.size == 0):
        if d.size > 8:
            raise input_error(path, f"topic {topic}: {d.size} distortion coefficients for {model!r}")
        dist = Distortion(**{n: float(v) for n, v in zip(names, d)})
    else:
        raise input_error(path, f"topic {topic}: distortion model {model!r} is not supported "
                                "(plumb_bob or rational_polynomial)")
    kk = k.reshape(3, 3)
    intr = Intrinsics(fx=kk[0, 0], fy=kk[1, 1], cx=kk[0, 2], cy=kk[1, 2], skew=kk[0, 1])
    return intr, dist, int(info.width), int(info.height)


def _stamp_s(msg) -> float:
    st = msg.header.stamp
    return float(st.sec) + 1e-9 * float(st.nanosec)


def _stamp_ns(msg) -> int:
    st = msg.header.stamp
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


def import_rosbag(bag, out, options: RosbagOptions, quiet: bool = True) -> dict:
    """Import a bag's depth image topic as a depth-only recording.

    Parameters
    ----------
    bag : path-like
        ``.bag`` file, ROS 2 bag directory, or a ROS 2 ``.db3`` / ``.mcap`` file.
    out : path-like
        Recording to write.
    options : RosbagOptions
    quiet : bool
        No progress bar.

    Returns
    -------
    dict
        Summary from :func:`~rimproc.importers.common.write_depth_recording`.

    Raises
    ------
    InputError
        Unreadable or truncated bag, missing topic, wrong message type,
        unknown encoding, mixed image sizes, non-monotonic header stamps,
        z-depth without camera_info.

    Notes
    -----
    REP 118: depth images hold z along the optical axis, 16UC1 in mm and 32FC1
    in m, with 0 / NaN for no return; radial distance is ``D = z / d_z`` (see
    :func:`~rimproc.importers.common.radial_per_depth`).
    """
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    path = Path(bag)
    if not path.exists():
        raise input_error(path, "no such bag")
    if path.is_file() and path.suffix not in (".bag", ".db3", ".mcap"):
        raise input_error(path, f"unknown bag type {path.suffix!r} (.bag, .db3, .mcap or a ROS 2 bag folder)")
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except (AnyReaderError, FileNotFoundError, OSError, ValueError, KeyError) as exc:
        raise input_error(path, f"cannot open bag ({_first_line(exc)})") from None
    try:
        return _import_open(reader, path, out, options, quiet)
    except _read_errors() as exc:
        raise input_error(path, f"cannot read bag, truncated or corrupt ({_first_line(exc)})") from None
    finally:
        reader.close()


def _read_errors():
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as R1
    from rosbags.rosbag2 import ReaderError as R2
    import sqlite3
    import struct
    return (AnyReaderError, R1, R2, sqlite3.DatabaseError, struct.error, EOFError, OSError, IndexError)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


def _connections(reader, path, topic: str, types: tuple[str, ...], what: str) -> list:
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        topics = sorted({c.topic for c in reader.connections})
        raise input_error(path, f"missing topic {topic} ({what}); the bag has: {', '.join(topics) or 'none'}")
    bad = [c.msgtype for c in conns if c.msgtype not in types]
    if bad:
        raise input_error(path, f"topic {topic} carries {bad[0]}, expected {types[0]}")
    return conns


def _import_open(reader, path: Path, out, opt: RosbagOptions, quiet: bool) -> dict:
    if opt.time_source not in ("header", "bag"):
        raise input_error(path, f"unknown time source {opt.time_source!r} (header or bag)")
    depth_conns = _connections(reader, path, opt.distance_topic, _IMAGE_TYPES + _COMPRESSED_TYPES, "distance")
    amp_conns = (_connections(reader, path, opt.amplitude_topic, _IMAGE_TYPES, "amplitude")
                 if opt.amplitude_topic else [])
    info_topic = opt.camera_info_topic
    if info_topic is None:
        infos = sorted({c.topic for c in reader.connections if c.msgtype in _INFO_TYPES})
        if len(infos) > 1:
            raise input_error(path, f"several camera_info topics ({', '.join(infos)}): choose one with "
                                    "--camera-info-topic")
        info_topic = infos[0] if infos else None
    intr, dist = None, Distortion()
    info_size = None
    if info_topic is not None:
        info_conns = _connections(reader, path, info_topic, _INFO_TYPES, "camera_info")
        for conn, _, raw in reader.messages(connections=info_conns):
            info = reader.deserialize(raw, conn.msgtype)
            intr, dist, iw, ih = camera_from_info(info, path, info_topic, rectified=opt.rectified)
            info_size = (iw, ih) if iw > 0 and ih > 0 else None     # some drivers leave the size at 0
            break
        if intr is None:
            raise input_error(path, f"topic {info_topic}: no camera_info message")
    if not opt.radial and intr is None:
        raise input_error(path, "depth images hold z-depth; converting them to radial distance needs "
                                "camera_info (--camera-info-topic), or say --radial if they hold radial distance")

    if opt.amplitude_topic == opt.distance_topic:
        raise input_error(path, "the amplitude and distance topics are the same")
    frame_ids: list[str] = []
    total = sum(c.msgcount for c in depth_conns)

    def items():
        count = {True: 0, False: 0}
        for conn, log_ns, raw in reader.messages(connections=depth_conns + amp_conns):
            msg = reader.deserialize(raw, conn.msgtype)
            primary = conn.topic == opt.distance_topic
            i = count[primary]
            count[primary] += 1
            key = int(log_ns) if opt.time_source == "bag" else _stamp_ns(msg)
            if primary:
                yield True, key, (i, msg, key)
            else:
                yield False, key, image_to_array(msg, path, opt.amplitude_topic, i, scale=False).astype(np.float32)

    def frames():
        pairs = progress_bar(pair_by_key(items()), total=total, desc="import", quiet=quiet, leave=False)
        for (i, msg, key_ns), amp in pairs:
            if not frame_ids:
                frame_ids.append(str(msg.header.frame_id))
            if hasattr(msg, "format"):          # sensor_msgs/CompressedImage
                depth_m = compressed_depth_to_array(msg, path, opt.distance_topic, i)
            else:
                depth_m = image_to_array(msg, path, opt.distance_topic, i)
            if info_size is not None and depth_m.shape != (info_size[1], info_size[0]):
                raise input_error(path, f"topic {opt.distance_topic} message {i}: image is "
                                        f"{depth_m.shape[1]}x{depth_m.shape[0]}, camera_info says "
                                        f"{info_size[0]}x{info_size[1]}")
            if amp_conns and amp is None:
                amp = np.full(depth_m.shape, np.nan, np.float32)
            t_s = _stamp_s(msg) if opt.time_source == "header" else key_ns * 1e-9
            yield DepthFrame(t_s, depth_m, amp, label=f"topic {opt.distance_topic} message {i}")

    it = frames()
    first = next(it, None)
    if first is None:
        raise input_error(path, f"topic {opt.distance_topic} has no messages")
    attrs = {"ros_distance_topic": opt.distance_topic, "ros_frame_id": frame_ids[0] if frame_ids else "",
             "ros_time_source": opt.time_source}
    if opt.amplitude_topic:
        attrs["ros_amplitude_topic"] = opt.amplitude_topic
    if info_topic:
        attrs["ros_camera_info_topic"] = info_topic
        attrs["ros_camera_model"] = "P (rectified)" if opt.rectified else "K, D"
    meta = ImportMeta(kind="rosbag", sensor=opt.sensor or (frame_ids[0] if frame_ids and frame_ids[0] else "ros"),
                      intrinsics=intr, distortion=dist, z_depth=not opt.radial, attrs=tuple(attrs.items()),
                      modulation_hz=opt.modulation_hz)

    def chained():
        yield first
        yield from it

    return write_depth_recording(out, path, chained(), meta)
