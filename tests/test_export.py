"""`rimproc export`: OpenCV FileStorage and ROS camera_info files read back by their own readers."""

from __future__ import annotations

import json

import numpy as np
import yaml

from rimproc.calib.bundle.observations import observations_to_mapping
from tests.support.bundle_synth import synthetic_network
from rimproc.cli import main


def test_export_opencv_and_ros(tmp_path):
    import cv2

    net = synthetic_network(np.random.default_rng(24), 8, centroid_sigma_px=0.02)
    pts = tmp_path / "points.json"
    pts.write_text(json.dumps(observations_to_mapping(net.observations)))
    cal = tmp_path / "cal.yaml"
    assert main(["calibrate", "geometry", "--points", str(pts), "-o", str(cal), "--quiet"]) == 0
    doc = yaml.safe_load(cal.read_text())
    i, d = doc["intrinsics"], doc["distortion"]
    assert main(["export", str(cal), "--format", "opencv", "-o", str(tmp_path / "cv.yaml")]) == 0
    fs = cv2.FileStorage(str(tmp_path / "cv.yaml"), cv2.FILE_STORAGE_READ)
    K = fs.getNode("camera_matrix").mat()
    D = fs.getNode("distortion_coefficients").mat().ravel()
    assert int(fs.getNode("image_width").real()) == 160
    fs.release()
    np.testing.assert_allclose(K, [[i["fx"], i["skew"], i["cx"]], [0, i["fy"], i["cy"]], [0, 0, 1]], rtol=1e-12)
    np.testing.assert_allclose(D, [d["k1"], d["k2"], d["p1"], d["p2"], d["k3"]], rtol=1e-12)
    assert main(["export", str(cal), "--format", "ros", "-o", str(tmp_path / "ros.yaml")]) == 0
    ros = yaml.safe_load((tmp_path / "ros.yaml").read_text())
    assert ros["distortion_model"] == "plumb_bob" and ros["image_height"] == 124
    np.testing.assert_allclose(np.reshape(ros["camera_matrix"]["data"], (3, 3)), K, rtol=1e-12)
    np.testing.assert_allclose(np.reshape(ros["projection_matrix"]["data"], (3, 4))[:, :3], K, rtol=1e-12)


def test_export_needs_intrinsics(tmp_path, capsys):
    cal = tmp_path / "cal.yaml"
    cal.write_text("sensor: SR2\n")
    assert main(["export", str(cal), "--format", "opencv", "-o", str(tmp_path / "x.yaml")]) == 2
    assert "needs image_size" in capsys.readouterr().err
    assert not (tmp_path / "x.yaml").exists()
