"""ROS 1 and ROS 2 bags of a simulated scene, written with rosbags' own writers (for the importer tests)."""

from __future__ import annotations

import numpy as np

from tests.support.import_scene import H, W

TOPIC_D, TOPIC_A, TOPIC_I = "/tof/depth/image_raw", "/tof/amplitude/image_raw", "/tof/depth/camera_info"


def typestore(ros1: bool):
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)


def header(ts, t_s: float, ros1: bool, seq: int = 0):
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    sec = int(np.floor(t_s))
    stamp = Time(sec=sec, nanosec=int(round((t_s - sec) * 1e9)))
    return Header(seq=seq, stamp=stamp, frame_id="tof_optical") if ros1 else Header(stamp=stamp, frame_id="tof_optical")


def image_msg(ts, t_s, arr: np.ndarray, encoding: str, ros1: bool, seq: int = 0, bigendian: bool = False,
              pad: int = 0):
    """A sensor_msgs/Image holding ``arr`` (rows padded by ``pad`` bytes)."""
    Image = ts.types["sensor_msgs/msg/Image"]
    a = arr.astype(arr.dtype.newbyteorder(">" if bigendian else "<"))
    rows = a.view(np.uint8).reshape(a.shape[0], -1)
    if pad:
        rows = np.concatenate([rows, np.zeros((rows.shape[0], pad), np.uint8)], axis=1)
    return Image(header=header(ts, t_s, ros1, seq), height=a.shape[0], width=a.shape[1], encoding=encoding,
                 is_bigendian=int(bigendian), step=rows.shape[1], data=np.ascontiguousarray(rows).ravel())


def info_msg(ts, t_s, intr, dist, ros1: bool, w=W, h=H, p_intr=None):
    """A sensor_msgs/CameraInfo with plumb_bob or rational_polynomial distortion (P from ``p_intr``)."""
    CameraInfo = ts.types["sensor_msgs/msg/CameraInfo"]
    Roi = ts.types["sensor_msgs/msg/RegionOfInterest"]
    k = intr.matrix().ravel()
    d = dist.opencv()
    model = "rational_polynomial" if dist.is_rational else "plumb_bob"
    p = np.concatenate([(p_intr or intr).matrix(), np.zeros((3, 1))], axis=1).ravel()
    fields = dict(header=header(ts, t_s, ros1), height=h, width=w, distortion_model=model,
                  binning_x=0, binning_y=0, roi=Roi(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))
    if ros1:
        return CameraInfo(D=d, K=k, R=np.eye(3).ravel(), P=p, **fields)
    return CameraInfo(d=d, k=k, r=np.eye(3).ravel(), p=p, **fields)


def write_bag(path, scene, encoding="16UC1", kind="ros1", amplitude=True, info=True, radial=False, times=None,
              sizes=None, drop_amplitude=()):
    """Write ``scene`` as a bag: ``kind`` ros1 | sqlite3 | mcap; returns the path to import."""
    ros1 = kind == "ros1"
    ts = typestore(ros1)
    img_t = "sensor_msgs/msg/Image"
    info_t = "sensor_msgs/msg/CameraInfo"
    if ros1:
        from rosbags.rosbag1 import Writer
        writer = Writer(path)
        ser = ts.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer
        writer = Writer(path, version=9,
                        storage_plugin=StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3)
        ser = ts.serialize_cdr
    values = scene.distance_m if radial else scene.zdepth_m
    stamps = scene.time_s if times is None else times   # header stamps; the bag's log times stay in order
    with writer as w:
        cd = w.add_connection(TOPIC_D, img_t, typestore=ts)
        ca = w.add_connection(TOPIC_A, img_t, typestore=ts) if amplitude else None
        ci = w.add_connection(TOPIC_I, info_t, typestore=ts) if info else None
        for k, t in enumerate(stamps):
            t_ns = int(round(scene.time_s[k] * 1e9))
            if encoding in ("16UC1", "mono16"):
                img = np.round(np.nan_to_num(values[k]) * 1000).astype(np.uint16)
            elif encoding == "32FC1":
                img = values[k].astype(np.float32)
            else:
                img = np.round(np.nan_to_num(values[k]) * 50).astype(np.uint8)
            if sizes is not None:
                img = img[: sizes[k][1], : sizes[k][0]]
            w.write(cd, t_ns, ser(image_msg(ts, t, img, encoding, ros1, k, bigendian=(k % 2 == 1), pad=4 * (k % 3)),
                                  img_t))
            if ca is not None and k not in drop_amplitude:
                w.write(ca, t_ns, ser(image_msg(ts, t, scene.amplitude[k], "16UC1", ros1, k), img_t))
            if ci is not None:
                w.write(ci, t_ns, ser(info_msg(ts, t, scene.intr, scene.dist, ros1, values.shape[2], values.shape[1]),
                                      info_t))
    return path
