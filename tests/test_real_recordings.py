"""Every command on real recordings (tests/data/real, see each SOURCE.md), checked against independent numbers.

Real files: an Azure Kinect MKV (one NFOV capture with its factory calibration)
and two Kinect depth PNG pairs (TUM RGB-D convention, 5000 counts/m, and mm).
Independent checks: the MKV's own DEPTH pixels decoded with PyAV and rays from
OpenCV's undistortPoints of the file's calibration.json; exported camera
models re-read with yaml / cv2.FileStorage and compared through
cv2.projectPoints; PLY points re-projected with OpenCV.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from rimproc.cli import main

REAL = Path(__file__).resolve().parent / "data" / "real"
MKV = REAL / "k4a_pyk4a_mug" / "recording.mkv"
TUM = {"tum_fr2": (REAL / "tum_fr2_desk_slambook", ["--scale", "tum", "--intrinsics", "520.9,521.0,325.1,249.7"]),
       "tum_fr1": (REAL / "tum_fr1_desk_opencv", ["--scale", "0.001", "--intrinsics", "525,525,319.5,239.5"])}


def _one_line_exit_2(capsys, argv, *needles):
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for n in needles:
        assert n in err[0], err[0]


@pytest.fixture(scope="module")
def recs(tmp_path_factory):
    d = tmp_path_factory.mktemp("real")
    out = {"k4a": d / "k4a.h5"}
    assert main(["import", "k4a", str(MKV), "-o", str(out["k4a"]), "--quiet"]) == 0
    for name, (folder, opts) in TUM.items():
        out[name] = d / f"{name}.h5"
        assert main(["import", "images", str(folder), "--z-depth", *opts, "-o", str(out[name]), "--quiet"]) == 0
    return d, out


def _mkv_depth_and_calibration():
    """The MKV's DEPTH frame [m] (z-depth) and its depth camera (K, 8 rational coefficients) from calibration.json."""
    import av

    from rimproc.importers.k4a import depth_camera_from_calibration

    with av.open(str(MKV)) as c:
        depth = next(s for s in c.streams.video if s.metadata.get("title") == "DEPTH")
        z = next(f for p in c.demux(depth) for f in p.decode()).to_ndarray().astype(float) * 1e-3
        att = next(s for s in c.streams if s.type == "attachment" and s.name == "calibration.json")
        cal = json.loads(bytes(att.data).decode().rstrip("\x00"))
    cam = next(x for x in cal["CalibrationInformation"]["Cameras"]
               if x["Purpose"] == "CALIBRATION_CameraPurposeDepth")
    p = dict(zip(("cx", "cy", "fx", "fy", "k1", "k2", "k3", "k4", "k5", "k6", "codx", "cody", "p2", "p1"),
                 cam["Intrinsics"]["ModelParameters"]))
    # NFOV unbinned: the 1024x1024 calibration cropped by (192, 180), pixel centres at integers
    K = np.array([[p["fx"] * 1024, 0, p["cx"] * 1024 - 192.5], [0, p["fy"] * 1024, p["cy"] * 1024 - 180.5], [0, 0, 1]])
    D = np.array([p[k] for k in ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")])
    intr, _, _ = depth_camera_from_calibration(cal, "NFOV_UNBINNED", MKV)
    np.testing.assert_allclose([intr.fx, intr.fy, intr.cx, intr.cy], [K[0, 0], K[1, 1], K[0, 2], K[1, 2]])
    return z, K, D


def _opencv_ray_norm(K, D, w, h):
    import cv2

    v, u = np.mgrid[0:h, 0:w]
    pts = np.stack([u.ravel(), v.ravel()], axis=1).astype(np.float64)[:, None, :]
    xy = cv2.undistortPoints(pts, K, D, criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12))
    xy = xy.reshape(h, w, 2)
    return np.sqrt(1.0 + (xy ** 2).sum(axis=-1))


def test_k4a_import_matches_the_mkv_and_its_factory_model(recs):
    from rimproc.io import open_recording

    d, out = recs
    z, K, D = _mkv_depth_and_calibration()
    with open_recording(out["k4a"]) as rec:
        dist = rec.read("distance", 0)
        ir = rec.read("amplitude", 0)
        assert rec.sensor.frame_rate_hz == 5.0                     # the depth stream's average rate
        assert rec._h5["camera"].attrs["source"] == "device factory calibration"
        np.testing.assert_allclose(rec.sensor.distortion.opencv(), D)
    valid = z > 0
    assert np.array_equal(np.isfinite(dist), valid)
    norm = _opencv_ray_norm(K, D, z.shape[1], z.shape[0])
    # the model is valid inside the metric radius; OpenCV's iterative undistortion converges there
    inner = valid & (norm < 1.6)
    np.testing.assert_allclose(dist[inner], (z * norm)[inner], rtol=2e-6)
    assert np.isfinite(ir).all() and ir.max() > 1000


def test_info_is_strict_json_with_nulls_for_unknowns(recs, capsys):
    d, out = recs
    capsys.readouterr()
    assert main(["info", str(out["k4a"]), "--json"]) == 0
    info = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert info["frame_rate_hz"] == 5.0 and info["modulation_hz"] is None
    assert info["camera_source"] == "device factory calibration" and info["ground_truth"] is False
    assert main(["info", str(out["tum_fr2"])]) == 0
    text = capsys.readouterr().out
    assert "unknown MHz" in text and "30 Hz" in text


@pytest.mark.parametrize("name", ["k4a", "tum_fr2", "tum_fr1"])
def test_preview_shows_the_real_frame(recs, name):
    from PIL import Image

    from rimproc.io import open_recording
    from simbench.cli import main as simbench_main
    from simbench.preview import range_scale_m

    d, out = recs
    png = d / f"{name}.png"
    assert simbench_main(["preview", str(out[name]), "-o", str(png), "--quiet"]) == 0
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape[0] > 200 and len(np.unique(img.reshape(-1, 3), axis=0)) > 200    # not one solid colour
    with open_recording(out[name]) as rec:
        lo, hi = range_scale_m(rec, [0])
        d0 = rec.read("distance", 0)
    p1, p99 = np.nanpercentile(d0, [1, 99])
    assert lo == pytest.approx(p1) and hi == pytest.approx(p99)       # the data's own range, not 0..NaN


def test_exported_camera_models_reproduce_opencv_projections(recs):
    import cv2
    import yaml

    from rimproc.io import open_recording

    d, out = recs
    with open_recording(out["k4a"]) as rec:
        K, D = rec.sensor.intrinsics.matrix(), rec.sensor.distortion.opencv()
    assert D.size == 8
    assert main(["export", str(out["k4a"]), "--format", "ros", "-o", str(d / "ros.yaml"), "--quiet"]) == 0
    assert main(["export", str(out["k4a"]), "--format", "opencv", "-o", str(d / "cv.yaml"), "--quiet"]) == 0
    ros = yaml.safe_load((d / "ros.yaml").read_text())
    assert ros["distortion_model"] == "rational_polynomial" and ros["distortion_coefficients"]["cols"] == 8
    K_ros = np.array(ros["camera_matrix"]["data"]).reshape(3, 3)
    D_ros = np.array(ros["distortion_coefficients"]["data"])
    fs = cv2.FileStorage(str(d / "cv.yaml"), cv2.FILE_STORAGE_READ)
    K_cv, D_cv = fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat()
    assert int(fs.getNode("image_width").real()) == 640 and D_cv.shape == (1, 8)
    fs.release()
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-1, 1, 500), rng.uniform(-1, 1, 500), rng.uniform(1.0, 3.0, 500)])
    ref, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, D)
    for Ke, De in ((K_ros, D_ros), (K_cv, D_cv)):
        got, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), Ke, De)
        assert np.max(np.abs(got - ref)) < 1e-6


@pytest.mark.parametrize("name", ["k4a", "tum_fr2"])
def test_ply_points_reproject_onto_their_pixels(recs, name):
    import cv2
    import open3d as o3d

    from rimproc.io import open_recording

    d, out = recs
    folder = d / f"{name}_ply"
    assert main(["export", str(out[name]), "--format", "ply", "-o", str(folder), "--frames", "0-0", "--quiet"]) == 0
    assert sorted(p.name for p in folder.iterdir()) == ["frame_000000.ply"]
    pc = o3d.t.io.read_point_cloud(str(folder / "frame_000000.ply"))
    xyz = pc.point.positions.numpy().astype(np.float64)
    with open_recording(out[name]) as rec:
        dist = rec.read("distance", 0)
        amp = rec.read("amplitude", 0) if rec.amplitude is not None else None
        K, D = rec.sensor.intrinsics.matrix(), rec.sensor.distortion.opencv()
    valid = np.isfinite(dist)
    assert len(xyz) == valid.sum()                                   # invalid pixels left out
    np.testing.assert_allclose(np.linalg.norm(xyz, axis=1), dist[valid], rtol=1e-6)
    v, u = np.nonzero(valid)
    uv, _ = cv2.projectPoints(xyz, np.zeros(3), np.zeros(3), K, D)
    uv = uv.reshape(-1, 2)
    inner = np.hypot(*(xyz[:, :2] / xyz[:, 2:3]).T) < 0.8                 # inside the model's valid radius
    assert np.max(np.abs(uv[inner] - np.column_stack([u, v])[inner])) < 1e-3
    if amp is not None:
        np.testing.assert_array_equal(pc.point.intensity.numpy().ravel(), amp[valid].astype(np.float32))


@pytest.fixture(scope="module")
def offset_calibration(recs):
    """A distance calibration of a 640x480 camera that only subtracts 1 cm (zero cyclic error, constant FPN)."""
    from rimproc.calib.distance import DistanceCalibration
    from rimproc.calib.distance.models import CyclicModel
    from rimproc.calibration import Calibration

    d, _ = recs
    cyc = CyclicModel("lut", {"knots_m": [0.0, 7.0], "values_m": [0.0, 0.0]}, (0.0, 7.0))
    model = DistanceCalibration(cyc, np.full((480, 640), 0.01), None, 20e6, {})
    sec, arrays = model.to_section()
    return Calibration.from_sections({"image_size": [640, 480], "distance": sec}, arrays).write(d / "offset.yaml")


@pytest.mark.parametrize("name", ["tum_fr2", "k4a"])
def test_correct_applies_a_known_offset_to_a_real_recording(recs, offset_calibration, name):
    from rimproc.calib.distance import DistanceCalibration
    from rimproc.calib.distance.models import CyclicModel
    from rimproc.calibration import Calibration
    from rimproc.io import open_recording

    d, out = recs
    cal = d / "offset.yaml"
    if name == "k4a":          # the same 1 cm model for the Kinect's 640x576 depth camera
        cyc = CyclicModel("lut", {"knots_m": [0.0, 7.0], "values_m": [0.0, 0.0]}, (0.0, 7.0))
        sec, arrays = DistanceCalibration(cyc, np.full((576, 640), 0.01), None, 20e6, {}).to_section()
        cal = Calibration.from_sections({"image_size": [640, 576], "sensor": "azure-kinect", "distance": sec},
                                        arrays).write(d / "offset_k4a.yaml")
    assert main(["correct", str(out[name]), "--calibration", str(cal), "-o", str(d / f"{name}_corr.h5"),
                 "--quiet"]) == 0
    with open_recording(out[name]) as a, open_recording(d / f"{name}_corr.h5") as b:
        raw, corr = a.read("distance"), b.read("distance")
    np.testing.assert_array_equal(np.isnan(raw), np.isnan(corr))
    np.testing.assert_allclose(corr[np.isfinite(raw)], raw[np.isfinite(raw)] - 0.01, atol=2e-6)


def test_track_score_and_a_calibration_for_another_camera_on_real_recordings(recs, offset_calibration, capsys,
                                                                          tmp_path):
    import motmetrics as mm

    d, out = recs
    # frames 0 and 2 of a hand-held sequence (the camera moves, unlike the tracker's static camera): it runs,
    # and writes MOTChallenge files that motmetrics reads, with boxes inside the image and frames 1..2
    assert main(["track", str(out["tum_fr1"]), "-o", str(tmp_path / "t"), "--method", "threshold", "--quiet"]) == 0
    assert (tmp_path / "t" / "overlay.gif").stat().st_size > 0
    rows = mm.io.loadtxt(str(tmp_path / "t" / "tracks.csv"), fmt="mot15-2D")
    if len(rows):
        frames = rows.index.get_level_values("FrameId")
        assert frames.min() >= 1 and frames.max() <= 2
        assert (rows["X"] >= -1).all() and (rows["X"] + rows["Width"] <= 640).all()
        assert (rows["Y"] >= -1).all() and (rows["Y"] + rows["Height"] <= 480).all()
    # one frame: a background model needs more
    _one_line_exit_2(capsys, ["track", str(out["k4a"]), "-o", str(tmp_path / "k")], "k4a.h5", "at least 2")
    assert not (tmp_path / "k").exists()
    # a calibration of a 640x480 camera on the 640x576 Kinect: refused, naming both
    _one_line_exit_2(capsys, ["export", str(out["k4a"]), "--format", "ply", "-o", str(tmp_path / "p"),
                              "--calibration", str(d / "offset.yaml")], "offset.yaml", "640x480", "640x576")
    assert not (tmp_path / "p").exists()
    _one_line_exit_2(capsys, ["correct", str(out["k4a"]), "--calibration", str(d / "offset.yaml"),
                              "-o", str(tmp_path / "c.h5")], "offset.yaml", "640x480", "640x576")
    assert not (tmp_path / "c.h5").exists()
    _one_line_exit_2(capsys, ["score", str(out["k4a"]), "--calibration", str(d / "offset.yaml"),
                              "-o", str(tmp_path / "s.json")], "no ground truth")


def test_a_pattern_that_mixes_depth_and_ir_images_is_refused(tmp_path, capsys):
    import shutil

    import cv2

    for f in TUM["tum_fr2"][0].glob("*.png"):
        shutil.copy(f, tmp_path / f.name)
    cv2.imwrite(str(tmp_path / "3_ir.png"), np.zeros((480, 640), np.uint8))
    _one_line_exit_2(capsys, ["import", "images", str(tmp_path), "--scale", "tum", "-o", str(tmp_path / "r.h5")],
                     "3_ir.png", "1_depth.png", "--distance-glob")
    assert not (tmp_path / "r.h5").exists()
    assert main(["import", "images", str(tmp_path), "--scale", "tum", "--distance-glob", "*_depth.png",
                 "-o", str(tmp_path / "r.h5"), "--quiet"]) == 0


def test_batch_imports_and_tracks_a_real_folder(tmp_path):
    folder, _ = TUM["tum_fr1"]
    pipe = tmp_path / "pipe.yaml"
    pipe.write_text("stages:\n  - import: {kind: images, scale: '0.001', z_depth: true, intrinsics: '525,525,319.5,239.5'}\n"
                    "  - track: {method: threshold}\n")
    assert main(["batch", str(folder), "--pipeline", str(pipe), "-o", str(tmp_path / "out"), "--quiet"]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["counts"]["ok"] == 1 and summary["counts"]["error"] == 0
    produced = sorted(p.name for p in (tmp_path / "out").rglob("*") if p.is_file())
    assert "tracks.csv" in produced and "recording.h5" in produced
