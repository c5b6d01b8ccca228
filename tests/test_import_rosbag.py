"""ROS 1 and ROS 2 bags written with rosbags' own writers, imported back through the CLI."""

from __future__ import annotations

import numpy as np
import pytest

from rimproc.cli import main
from rimproc.io import open_recording
from tests.support.bags import TOPIC_A, TOPIC_D, TOPIC_I, header, image_msg, info_msg, typestore, write_bag
from tests.support.import_scene import DIST_RATIONAL, H, W, make_scene


def _expected_from_16uc1(scene, radial: bool) -> np.ndarray:
    """What a 16UC1 (mm) bag round-trips to: the quantised values divided by the OpenCV ray z."""
    vals = scene.distance_m if radial else scene.zdepth_m
    q = np.round(np.nan_to_num(vals) * 1000) / 1000.0
    out = q if radial else q / scene.ray_z
    return np.where(q > 0, out, np.nan)


@pytest.mark.parametrize("kind", ["ros1", "sqlite3", "mcap"])
def test_zdepth_16uc1_roundtrip_to_radial_distance(tmp_path, kind):
    sc = make_scene()
    bag = write_bag(tmp_path / ("rec.bag" if kind == "ros1" else "rec_bag"), sc, kind=kind)
    out = tmp_path / "rec.h5"
    assert main(["import", "rosbag", str(bag), "-o", str(out), "--distance-topic", TOPIC_D,
                 "--amplitude-topic", TOPIC_A, "--quiet"]) == 0
    with open_recording(out) as rec:
        assert rec.attrs["source"] == "import:rosbag"
        assert rec.raw is None
        np.testing.assert_allclose(rec.time_s, sc.time_s, rtol=0, atol=1e-6)
        d = rec.distance[:]
        want = _expected_from_16uc1(sc, radial=False)
        assert np.array_equal(np.isnan(d), np.isnan(want))
        assert np.isnan(d).any()                       # no-return pixels became NaN
        np.testing.assert_allclose(d, want, rtol=2e-6, atol=0, equal_nan=True)
        # against the simulated radial truth: within half a millimetre of z, scaled along the ray
        err = np.abs(d - sc.distance_m)
        assert np.nanmax(err / (0.5e-3 / sc.ray_z)) <= 1.0 + 1e-3
        np.testing.assert_array_equal(rec.amplitude[:], sc.amplitude.astype(np.float32))
        assert rec.sensor.intrinsics == sc.intr
        assert rec.sensor.distortion == sc.dist
        assert rec.sensor.frame_rate_hz == pytest.approx(10.0, rel=1e-6)


def test_ros2_single_db3_file_and_32fc1_rational_distortion(tmp_path):
    sc = make_scene(dist=DIST_RATIONAL)
    bag = write_bag(tmp_path / "b", sc, encoding="32FC1", kind="sqlite3", amplitude=False)
    db3 = next(bag.glob("*.db3"))
    out = tmp_path / "rec.h5"
    assert main(["import", "rosbag", str(db3), "-o", str(out), "--distance-topic", TOPIC_D, "--quiet"]) == 0
    with open_recording(out) as rec:
        assert rec.sensor.distortion == DIST_RATIONAL and rec.sensor.distortion.is_rational
        assert rec.amplitude is None
        want = sc.zdepth_m.astype(np.float32).astype(np.float64) / sc.ray_z
        np.testing.assert_allclose(rec.distance[:], want, rtol=3e-6, equal_nan=True)
        np.testing.assert_allclose(rec.distance[:], sc.distance_m, rtol=3e-6, equal_nan=True)


def test_radial_topic_without_camera_info(tmp_path):
    sc = make_scene()
    bag = write_bag(tmp_path / "r.bag", sc, encoding="32FC1", info=False, radial=True, amplitude=False)
    out = tmp_path / "rec.h5"
    assert main(["import", "rosbag", str(bag), "-o", str(out), "--distance-topic", TOPIC_D,
                 "--radial", "--quiet"]) == 0
    with open_recording(out) as rec:
        np.testing.assert_array_equal(rec.distance[:], sc.distance_m.astype(np.float32))
        assert rec.sensor.intrinsics is None


def _refused(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    return err


def test_bad_bags_are_refused_with_one_line(tmp_path, capsys):
    sc = make_scene(frames=4)
    out = tmp_path / "x.h5"
    ok = write_bag(tmp_path / "ok.bag", sc)
    base = ["import", "rosbag", "-o", str(out), "--quiet"]
    assert "missing topic /nope" in _refused(capsys, base + [str(ok), "--distance-topic", "/nope"])
    assert "camera_info" in _refused(capsys, base + [str(write_bag(tmp_path / "ni.bag", sc, info=False)),
                                                    "--distance-topic", TOPIC_D])
    assert "unknown encoding 'mono8'" in _refused(
        capsys, base + [str(write_bag(tmp_path / "m8.bag", sc, encoding="mono8")), "--distance-topic", TOPIC_D])
    back = sc.time_s.copy()
    back[2] = back[1] - 0.05
    assert "non-monotonic" in _refused(
        capsys, base + [str(write_bag(tmp_path / "nm.bag", sc, times=back)), "--distance-topic", TOPIC_D])
    sizes = [(W, H), (W, H), (W - 2, H), (W, H)]
    assert "mixed sizes" in _refused(
        capsys, base + [str(write_bag(tmp_path / "ms.bag", sc, sizes=sizes, info=False)),
                        "--distance-topic", TOPIC_D, "--radial"])
    assert "carries sensor_msgs/msg/CameraInfo" in _refused(capsys, base + [str(ok), "--distance-topic", TOPIC_I])
    data = ok.read_bytes()
    trunc = tmp_path / "trunc.bag"
    trunc.write_bytes(data[: len(data) // 2])
    assert "trunc.bag" in _refused(capsys, base + [str(trunc), "--distance-topic", TOPIC_D])
    assert not out.exists()
    assert not list(tmp_path.glob(".x.h5*"))        # no temporary left behind


def test_dropped_amplitude_frames_become_nan(tmp_path):
    sc = make_scene(frames=6)
    bag = write_bag(tmp_path / "d.bag", sc, drop_amplitude=(2, 5))
    out = tmp_path / "d.h5"
    assert main(["import", "rosbag", str(bag), "-o", str(out), "--distance-topic", TOPIC_D,
                 "--amplitude-topic", TOPIC_A, "--quiet"]) == 0
    with open_recording(out) as rec:
        amp = rec.amplitude[:]
        assert rec.num_frames == 6
        assert np.isnan(amp[[2, 5]]).all()
        np.testing.assert_array_equal(amp[[0, 1, 3, 4]], sc.amplitude[[0, 1, 3, 4]].astype(np.float32))


def test_pair_by_key_streams_and_bounds_memory():
    from rimproc.importers.common import pair_by_key
    items = [(True, 1, "d1"), (False, 1, "a1"), (True, 2, "d2"), (True, 3, "d3"), (False, 3, "a3"),
             (False, 4, "a4"), (True, 5, "d5")]
    assert list(pair_by_key(items)) == [("d1", "a1"), ("d2", None), ("d3", "a3"), ("d5", None)]
    # a secondary stream that never comes: primaries are released once max_pending are waiting
    gen = pair_by_key(((True, k, k) for k in range(10_000)), max_pending=4)
    assert next(gen) == (0, None)


def _compressed_depth_msg(ts, t_s, z_m: np.ndarray, encoding: str, ros1: bool, depth_max=10.0, z0=100.0):
    """A compressedDepth CompressedImage as image_transport's codec writes it (header + 16-bit PNG)."""
    import struct

    import cv2
    if encoding == "16UC1":
        img = np.round(np.nan_to_num(z_m) * 1000).astype(np.uint16)
        a = b = 0.0
    else:
        a = np.float32(z0 * (z0 + 1.0))
        b = np.float32(1.0 - a / depth_max)
        with np.errstate(divide="ignore", invalid="ignore"):
            q = np.where(np.isfinite(z_m) & (z_m < depth_max), a / z_m.astype(np.float32) + b, 0)
        img = q.astype(np.uint16)                 # the codec's float -> ushort conversion truncates
    ok, png = cv2.imencode(".png", img)
    data = struct.pack("<iff", 0, a, b) + png.tobytes()
    Compressed = ts.types["sensor_msgs/msg/CompressedImage"]
    return Compressed(header=header(ts, t_s, ros1), format=f"{encoding}; compressedDepth png",
                      data=np.frombuffer(data, np.uint8).copy()), img, (a, b)


@pytest.mark.parametrize("encoding", ["16UC1", "32FC1"])
def test_compressed_depth_topic(tmp_path, encoding):
    from rosbags.rosbag2 import Writer
    sc = make_scene(frames=3)
    ts = typestore(False)
    bag = tmp_path / "c"
    expected = []
    with Writer(bag, version=9) as w:
        cd = w.add_connection(TOPIC_D, "sensor_msgs/msg/CompressedImage", typestore=ts)
        ci = w.add_connection(TOPIC_I, "sensor_msgs/msg/CameraInfo", typestore=ts)
        for k, t in enumerate(sc.time_s):
            msg, img, (a, b) = _compressed_depth_msg(ts, t, sc.zdepth_m[k], encoding, False)
            z = img / 1000.0 if encoding == "16UC1" else np.float64(a) / (img - np.float64(b))
            expected.append(np.where(img > 0, z / sc.ray_z, np.nan))
            w.write(cd, int(t * 1e9), ts.serialize_cdr(msg, "sensor_msgs/msg/CompressedImage"))
            w.write(ci, int(t * 1e9), ts.serialize_cdr(info_msg(ts, t, sc.intr, sc.dist, False),
                                                       "sensor_msgs/msg/CameraInfo"))
    out = tmp_path / "c.h5"
    assert main(["import", "rosbag", str(bag), "-o", str(out), "--distance-topic", TOPIC_D, "--quiet"]) == 0
    with open_recording(out) as rec:
        np.testing.assert_allclose(rec.distance[:], np.stack(expected), rtol=3e-6, equal_nan=True)
        # inverse-depth quantisation step at z: z^2 / A (A = z0 (z0 + 1), codec defaults z0 = 100, 10 m):
        # at most one step (truncation) from the truth, 3 mm at 5.6 m
        step = np.nanmax(sc.zdepth_m) ** 2 / (100.0 * 101.0) if encoding == "32FC1" else 0.5e-3
        assert np.nanmax(np.abs(rec.distance[:] - sc.distance_m) * sc.ray_z) <= step * 1.001


def test_empty_header_stamps_need_the_bag_time(tmp_path, capsys):
    sc = make_scene(frames=4)
    bag = write_bag(tmp_path / "z.bag", sc, times=np.zeros(4), amplitude=True)
    out = tmp_path / "z.h5"
    base = ["import", "rosbag", str(bag), "-o", str(out), "--distance-topic", TOPIC_D, "--amplitude-topic", TOPIC_A,
            "--quiet"]
    assert "non-monotonic" in _refused(capsys, base)
    assert main(base + ["--time-source", "bag"]) == 0
    with open_recording(out) as rec:
        np.testing.assert_allclose(rec.time_s, sc.time_s, atol=1e-6)       # the bag's log times
        np.testing.assert_array_equal(rec.amplitude[:], sc.amplitude.astype(np.float32))
        assert rec.attrs["ros_time_source"] == "bag"


def test_rectified_topic_takes_p_and_no_distortion(tmp_path):
    """A rectified depth image: an undistorted camera (P) describes it, K and D belong to the raw image."""
    from rosbags.rosbag1 import Writer
    from rimproc.model import Distortion
    from tests.support.import_scene import INTR
    sc = make_scene(frames=2, dist=Distortion())           # the rectified image: an ideal pinhole camera
    ts = typestore(True)
    bag = tmp_path / "rect.bag"
    with Writer(bag) as w:
        cd = w.add_connection(TOPIC_D, "sensor_msgs/msg/Image", typestore=ts)
        ci = w.add_connection(TOPIC_I, "sensor_msgs/msg/CameraInfo", typestore=ts)
        for k, t in enumerate(sc.time_s):
            img = sc.zdepth_m[k].astype(np.float32)
            w.write(cd, int(t * 1e9), ts.serialize_ros1(image_msg(ts, t, img, "32FC1", True, k), "sensor_msgs/msg/Image"))
            raw_k = type(INTR)(fx=INTR.fx * 1.1, fy=INTR.fy * 1.1, cx=INTR.cx + 2, cy=INTR.cy - 1)
            w.write(ci, int(t * 1e9), ts.serialize_ros1(info_msg(ts, t, raw_k, DIST_RATIONAL, True, p_intr=INTR),
                                                        "sensor_msgs/msg/CameraInfo"))
    out = tmp_path / "rect.h5"
    assert main(["import", "rosbag", str(bag), "-o", str(out), "--distance-topic", TOPIC_D, "--rectified",
                 "--quiet"]) == 0
    with open_recording(out) as rec:
        assert rec.sensor.intrinsics == INTR and rec.sensor.distortion.is_zero
        np.testing.assert_allclose(rec.distance[:], sc.distance_m, rtol=3e-6, equal_nan=True)
