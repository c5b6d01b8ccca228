"""Azure Kinect Matroska files written with PyAV in the k4arecorder layout, imported back.

PyAV writes the layout directly: rawvideo gray16be tracks stored as
V_MS/VFW/FOURCC 'b16g' (needs the muxer options allow_raw_vfw=1 and
strict=unofficial, else FFmpeg drops the FOURCC), track titles DEPTH and IR,
the K4A_DEPTH_MODE track tag, the K4A_START_OFFSET_NS tag, and the
calibration.json attachment through OutputContainer.add_attachment.
"""

from __future__ import annotations

import json
from fractions import Fraction

import numpy as np
import pytest

from rimproc.cli import main
from rimproc.importers.k4a import DEPTH_MODES, depth_camera_from_calibration
from rimproc.io import open_recording
from rimproc.model import Distortion, Intrinsics
from tests.support.import_scene import make_scene

MODE = "NFOV_2X2BINNED"
MW, MH = DEPTH_MODES[MODE][2]
K4A_INTR = Intrinsics(fx=252.4, fy=252.6, cx=163.7, cy=167.2)
K4A_DIST = Distortion(k1=0.62, k2=-0.03, p1=8.1e-5, p2=-5.1e-5, k3=-0.004, k4=0.95, k5=0.12, k6=-0.021)
OFFSET_NS = 200_344_000


def k4a_calibration(intr: Intrinsics, dist: Distortion, mode: str, model="CALIBRATION_LensDistortionModelBrownConrady"):
    """calibration.json content whose depth camera gives ``intr`` in ``mode`` (the SDK's mode formula inverted)."""
    (bw, bh), (ox, oy), _ = DEPTH_MODES[mode]
    params = [(intr.cx + 0.5 + ox) / bw, (intr.cy + 0.5 + oy) / bh, intr.fx / bw, intr.fy / bh,
              dist.k1, dist.k2, dist.k3, dist.k4, dist.k5, dist.k6, 0.0, 0.0, dist.p2, dist.p1]
    depth = {"Intrinsics": {"ModelParameterCount": 14, "ModelParameters": params, "ModelType": model},
             "Location": "CALIBRATION_CameraLocationD0", "Purpose": "CALIBRATION_CameraPurposeDepth",
             "MetricRadius": 1.74, "Rt": {"Rotation": [1, 0, 0, 0, 1, 0, 0, 0, 1], "Translation": [0, 0, 0]},
             "SensorHeight": 1024, "SensorWidth": 1024, "Shutter": "CALIBRATION_ShutterTypeUndefined",
             "ThermalAdjustmentParams": {"Params": [0.0] * 12}}
    color = {"Intrinsics": {"ModelParameterCount": 14, "ModelParameters": [0.5] * 14,
                            "ModelType": "CALIBRATION_LensDistortionModelBrownConrady"},
             "Location": "CALIBRATION_CameraLocationPV0", "Purpose": "CALIBRATION_CameraPurposePhotoVideo",
             "MetricRadius": 0, "SensorHeight": 3072, "SensorWidth": 4096}
    return {"CalibrationInformation": {"Cameras": [depth, color], "InertialSensors": [], "Metadata": {}}}


def write_k4a(path, depth_mm, ir, pts_ms, calibration, mode=MODE, pix_fmt="gray16be", with_ir=True,
              with_calibration=True, title="DEPTH"):
    """Write a Matroska file in the Azure Kinect layout; frames at ``pts_ms`` (block times [ms])."""
    import av

    opts = {"allow_raw_vfw": "1", "strict": "unofficial"}
    c = av.open(str(path), "w", format="matroska", options=opts)
    c.metadata["K4A_START_OFFSET_NS"] = str(OFFSET_NS)
    c.metadata["K4A_DEVICE_SERIAL_NUMBER"] = "000123456789"
    tracks = [(title, depth_mm)] + ([("IR", ir)] if with_ir else [])
    streams = []
    for name, _ in tracks:
        s = c.add_stream("rawvideo", rate=30)
        s.width, s.height, s.pix_fmt = depth_mm.shape[2], depth_mm.shape[1], pix_fmt
        s.codec_context.time_base = Fraction(1, 1000)
        if pix_fmt == "gray16be":
            s.codec_context.codec_tag = "b16g"
        s.metadata["title"] = name
        if name == title:
            s.metadata["K4A_DEPTH_MODE"] = mode
        streams.append(s)
    if with_calibration:
        c.metadata["K4A_CALIBRATION_FILE"] = "calibration.json"
        c.add_attachment("calibration.json", "application/octet-stream", json.dumps(calibration).encode())
    for k, t in enumerate(pts_ms):
        for s, (_, data) in zip(streams, tracks):
            frame = av.VideoFrame.from_ndarray(data[k], format=pix_fmt)
            frame.pts, frame.time_base = int(t), Fraction(1, 1000)
            for p in s.encode(frame):
                c.mux(p)
    for s in streams:
        for p in s.encode():
            c.mux(p)
    c.close()
    return path


@pytest.fixture(scope="module")
def k4a_scene():
    sc = make_scene(frames=4, dist=K4A_DIST, intr=K4A_INTR, w=MW, h=MH)
    depth_mm = np.round(np.nan_to_num(sc.zdepth_m) * 1000).astype(np.uint16)
    pts_ms = np.round(np.arange(4) * 1000 / 30.0 + 17)
    return sc, depth_mm, pts_ms


def test_sdk_mode_formula_reproduces_published_device_numbers():
    """A real device's calibration.json values and what the SDK printed for NFOV_UNBINNED."""
    cal = k4a_calibration(Intrinsics(1, 1, 1, 1), Distortion(), "NFOV_UNBINNED")
    cal["CalibrationInformation"]["Cameras"][0]["Intrinsics"]["ModelParameters"] = [
        0.5122697949409485, 0.49451231956481934, 0.4921168386936188, 0.4921667277812958,
        3.1305770874023438, 2.324939012527466, 0.1304156482219696, 3.458651542663574,
        3.350114583969116, 0.6629416346549988, 0, 0, -0.0000511557373101823, 0.00008132171933539212]
    intr, dist, radius = depth_camera_from_calibration(cal, "NFOV_UNBINNED", "calibration.json")
    assert (intr.cx, intr.cy, intr.fx, intr.fy) == pytest.approx((332.064270, 325.880615, 503.927643, 503.978729),
                                                                  abs=2e-4)
    assert (dist.k1, dist.k4, dist.p1, dist.p2) == pytest.approx((3.130577, 3.458652, 0.000081, -0.000051), abs=1e-6)
    assert radius == pytest.approx(1.74)


def test_k4a_roundtrip(tmp_path, k4a_scene):
    sc, depth_mm, pts_ms = k4a_scene
    mkv = write_k4a(tmp_path / "rec.mkv", depth_mm, sc.amplitude, pts_ms, k4a_calibration(K4A_INTR, K4A_DIST, MODE))
    out = tmp_path / "rec.h5"
    assert main(["import", "k4a", str(mkv), "-o", str(out), "--quiet"]) == 0
    with open_recording(out) as rec:
        assert rec.attrs["source"] == "import:k4a" and rec.attrs["k4a_depth_mode"] == MODE
        assert rec.attrs["k4a_device_serial_number"] == "000123456789"
        assert (rec.width, rec.height) == (MW, MH) and rec.raw is None
        np.testing.assert_allclose(rec.time_s, pts_ms * 1e-3 + OFFSET_NS * 1e-9, rtol=0, atol=1e-9)
        intr = rec.sensor.intrinsics
        assert (intr.fx, intr.fy, intr.cx, intr.cy) == pytest.approx(
            (K4A_INTR.fx, K4A_INTR.fy, K4A_INTR.cx, K4A_INTR.cy), abs=1e-9)
        assert rec.sensor.distortion.as_dict() == pytest.approx(K4A_DIST.as_dict(), abs=1e-12)
        d = rec.distance[:]
        q = depth_mm / 1000.0
        want = np.where(depth_mm > 0, q / sc.ray_z, np.nan)
        assert np.isnan(d).any()
        np.testing.assert_allclose(d, want, rtol=3e-6, equal_nan=True)
        np.testing.assert_array_equal(rec.amplitude[:], sc.amplitude.astype(np.float32))


def _refused(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    return err


def test_bad_k4a_files_are_refused(tmp_path, capsys, k4a_scene):
    sc, depth_mm, pts_ms = k4a_scene
    cal = k4a_calibration(K4A_INTR, K4A_DIST, MODE)
    out = tmp_path / "x.h5"

    def run(mkv):
        return _refused(capsys, ["import", "k4a", str(mkv), "-o", str(out), "--quiet"])

    assert "missing DEPTH track" in run(write_k4a(tmp_path / "a.mkv", depth_mm, sc.amplitude, pts_ms, cal,
                                                  title="COLOR", with_ir=False))
    assert "calibration.json" in run(write_k4a(tmp_path / "b.mkv", depth_mm, sc.amplitude, pts_ms, cal,
                                               with_calibration=False))
    assert "NFOV_UNBINNED gives 640x576" in run(write_k4a(tmp_path / "c.mkv", depth_mm, sc.amplitude, pts_ms, cal,
                                                          mode="NFOV_UNBINNED"))
    assert "unknown K4A_DEPTH_MODE" in run(write_k4a(tmp_path / "d.mkv", depth_mm, sc.amplitude, pts_ms, cal,
                                                     mode="SUPER_WIDE"))
    bad_model = k4a_calibration(K4A_INTR, K4A_DIST, MODE, model="CALIBRATION_LensDistortionModelRational6KT")
    assert "Rational6KT" in run(write_k4a(tmp_path / "e.mkv", depth_mm, sc.amplitude, pts_ms, bad_model))
    assert "expected rawvideo gray16be" in run(write_k4a(tmp_path / "f.mkv", (depth_mm >> 8).astype(np.uint8),
                                                         sc.amplitude.astype(np.uint8), pts_ms, cal, pix_fmt="gray"))
    data = (tmp_path / "f.mkv").read_bytes()
    (tmp_path / "g.mkv").write_bytes(data[:200])
    assert "g.mkv" in run(tmp_path / "g.mkv")
    good = write_k4a(tmp_path / "h.mkv", depth_mm, sc.amplitude, pts_ms, cal).read_bytes()
    (tmp_path / "i.mkv").write_bytes(good[: int(0.6 * len(good))])
    assert "truncated" in run(tmp_path / "i.mkv")
    assert not out.exists()


@pytest.mark.slow
def test_k4a_full_size_nfov_unbinned(tmp_path):
    """The device's usual mode at full size (640x576), with the published device's distortion."""
    mode = "NFOV_UNBINNED"
    w, h = DEPTH_MODES[mode][2]
    intr = Intrinsics(fx=503.927643, fy=503.978729, cx=332.064270, cy=325.880615)
    dist = Distortion(k1=3.130577, k2=2.324939, p1=0.000081, p2=-0.000051, k3=0.130416, k4=3.458652,
                      k5=3.350115, k6=0.662942)
    sc = make_scene(frames=3, dist=dist, intr=intr, w=w, h=h)
    depth_mm = np.round(np.nan_to_num(sc.zdepth_m) * 1000).astype(np.uint16)
    pts_ms = np.array([0.0, 33.0, 67.0])
    mkv = write_k4a(tmp_path / "full.mkv", depth_mm, sc.amplitude, pts_ms, k4a_calibration(intr, dist, mode), mode=mode)
    out = tmp_path / "full.h5"
    assert main(["import", "k4a", str(mkv), "-o", str(out), "--quiet"]) == 0
    with open_recording(out) as rec:
        want = np.where(depth_mm > 0, depth_mm / 1000.0 / sc.ray_z, np.nan)
        np.testing.assert_allclose(rec.distance[:], want, rtol=3e-6, equal_nan=True)
        assert rec.sensor.intrinsics.cx == pytest.approx(intr.cx, abs=1e-9)
