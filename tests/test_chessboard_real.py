"""Calibration from real chessboard photos against OpenCV's own answer on the same corners.

Fixtures: ``tests/data/real/opencv_chessboard_stereo`` (OpenCV's stereo samples, two
640x480 cameras) and ``tests/data/real/udacity_chessboard`` (1280x720, a third camera;
two images are 1281x721 and are skipped). All boards have 9 x 6 inner corners.
"""

from __future__ import annotations

import glob
from pathlib import Path

import numpy as np
import pytest
import yaml

from rimproc.cli import main
from rimproc.stages.geometry import GeometryOptions, calibrate_geometry

DATA = Path(__file__).parent / "data" / "real"
SETS = {"opencv_left": DATA / "opencv_chessboard_stereo" / "left" / "*.jpg",
        "opencv_right": DATA / "opencv_chessboard_stereo" / "right" / "*.jpg",
        "udacity": DATA / "udacity_chessboard" / "*.jpg"}
BOARD = "chessboard:9x6:0.025"


@pytest.fixture(scope="module")
def results():
    return {k: calibrate_geometry(images=str(p), options=GeometryOptions(board=BOARD)) for k, p in SETS.items()}


def _opencv_on(obs):
    """OpenCV's calibrateCameraExtended, default model (k1, k2, p1, p2, k3), on the observations' corners."""
    import cv2

    obj, img = [], []
    for i in range(obs.num_stations):
        ti, uv = obs.station(i)
        obj.append(obs.object_points_m[ti].astype(np.float32))
        img.append(uv.astype(np.float32))
    rms, K, dist, _, _, std, _, _ = cv2.calibrateCameraExtended(obj, img, tuple(obs.image_size), None, None)
    std = np.asarray(std).ravel()
    return rms, {"fx": (K[0, 0], std[0]), "fy": (K[1, 1], std[1]), "cx": (K[0, 2], std[2]),
                 "cy": (K[1, 2], std[3])}


@pytest.mark.parametrize("name", sorted(SETS))
def test_default_model_gives_opencvs_answer(results, name):
    res = results[name]
    sol = res.solution
    assert sol.known_targets and sol.fixed == ("skew",) and "k3" in sol.names
    rms, cv = _opencv_on(res.observations)
    for p, (est, sd) in cv.items():
        assert abs(sol.params[p] - est) <= 0.2 * sd, (name, p, sol.params[p], est, sd)
    assert abs(sol.reprojection_rms_point_px / rms - 1.0) <= 0.01, (sol.reprojection_rms_point_px, rms)
    assert sol.reprojection_rms_px == pytest.approx(sol.reprojection_rms_point_px / np.sqrt(2), rel=1e-9)


@pytest.mark.parametrize("name", sorted(SETS))
def test_station_weights_on_real_photos(results, name):
    """``--weights components`` on the same corners: the iteration converges, every station gets a sigma,
    the poorest station by its equal-weight residuals gets the largest, and the intrinsics stay within 2 of
    OpenCV's sigmas of the equal-weight answer (measured: 0.5-0.7 on the left camera, up to 1.6 on the right
    one, whose one poor station, 0.47 px against 0.12-0.16, pulls equal weights; up to 1.5 on udacity, whose
    stations range from 0.13 to 0.95 px)."""
    from rimproc.calib.bundle import BundleOptions
    from rimproc.calib.bundle.station_components import adjust_known_with_station_components

    eq = results[name].solution
    obs = results[name].observations
    w = adjust_known_with_station_components(obs, BundleOptions(huber_k=None, fixed=eq.fixed), eq.initial)
    vc = w.variance_components
    sig = np.array([vc["station_sigma_px"][n] for n in obs.station_names])
    assert vc["converged"] and len(sig) == obs.num_stations and np.all(sig > 0)
    assert int(np.argmax(sig)) == int(np.argmax(eq.station_rms_px))
    for p in ("fx", "fy", "cx", "cy"):
        assert abs(w.params[p] - eq.params[p]) < 2 * eq.std[p], (name, p, w.params[p], eq.params[p], eq.std[p])


@pytest.mark.parametrize("name", sorted(SETS))
def test_images_find_every_board_opencv_finds(results, name):
    import cv2

    found_by_cv = []
    for f in glob.glob(str(SETS[name])):
        gray = cv2.imread(f, cv2.IMREAD_GRAYSCALE)
        if gray.shape[::-1] != tuple(results[name].observations.image_size):
            continue  # another image size: skipped by design
        ok, _ = cv2.findChessboardCorners(gray, (9, 6))
        if ok:
            found_by_cv.append(Path(f).name)
    assert len(found_by_cv) >= 10
    assert set(found_by_cv) <= set(results[name].observations.station_names)


def test_images_of_another_size_are_skipped_and_listed(results):
    res = results["udacity"]
    assert res.observations.image_size == (1280, 720)
    assert "calibration7.jpg (1281x721, not 1280x720)" in res.skipped
    assert "calibration15.jpg (1281x721, not 1280x720)" in res.skipped
    assert "calibration1.jpg (no board)" in res.skipped
    assert "calibration7.jpg" not in res.observations.station_names
    assert "calibration7.jpg (1281x721, not 1280x720)" in res.summary()


def test_command_line_prints_both_rms_and_writes_the_model(tmp_path, capsys):
    cal = tmp_path / "cal.yaml"
    assert main(["calibrate", "geometry", "--images", str(SETS["opencv_left"]), "--board", BOARD,
                 "-o", str(cal)]) == 0
    out = capsys.readouterr().out
    assert "px per point (as OpenCV)" in out and "px per coordinate" in out
    assert "model: fx, fy, cx, cy, k1, k2, p1, p2, k3 (fixed at 0: skew)" in out
    doc = yaml.safe_load(cal.read_text())
    geo = doc["geometry"]
    assert geo["targets"] == "known" and geo["board"] == BOARD
    assert geo["reprojection_rms_point_px"] == pytest.approx(np.sqrt(2) * geo["reprojection_rms_px"])
    assert geo["skew"]["fixed"] is True and "t" in geo["k3"]
    assert doc["distortion"]["k3"] == geo["k3"]["est"] != 0.0
    assert geo["opencv"]["fx"]["est"] == pytest.approx(geo["fx"]["est"], abs=0.2 * geo["opencv"]["fx"]["std"])
    assert "rms_note" in geo


def test_fix_and_free_targets(tmp_path, capsys):
    cal = tmp_path / "cal.yaml"
    assert main(["calibrate", "geometry", "--images", str(SETS["opencv_right"]), "--board", BOARD,
                 "--fix", "k3,skew", "-o", str(cal), "--quiet"]) == 0
    geo = yaml.safe_load(cal.read_text())["geometry"]
    assert geo["k3"]["fixed"] is True and geo["k3"]["est"] == 0.0
    assert geo["opencv"]["k3"]["fixed"] is True  # OpenCV side by side with the same model
    assert main(["calibrate", "geometry", "--images", str(SETS["opencv_right"]), "--board", BOARD,
                 "--free-targets", "-o", str(cal)]) == 0
    out = capsys.readouterr().out
    assert "weakly determined" in out
    geo = yaml.safe_load(cal.read_text())["geometry"]
    assert geo["targets"] == "free network" and "weakly determined" in geo["note"]
    assert main(["calibrate", "geometry", "--images", str(SETS["opencv_right"]), "--board", BOARD,
                 "--target-sigma", "0.0005", "-o", str(cal), "--quiet"]) == 0
    geo = yaml.safe_load(cal.read_text())["geometry"]
    assert geo["targets"] == "known with priors" and geo["object_point_std_m"][0] > 0


@pytest.mark.parametrize("argv, says", [
    (["--images", str(SETS["opencv_left"])], "--board"),
    (["--images", str(SETS["opencv_left"]), "--board", "chess:9x6"], "chessboard:COLSxROWS:SQUARE_M"),
    (["--images", str(DATA / "nothing_here" / "*.png"), "--board", BOARD], "no image file matches"),
    (["--images", str(SETS["opencv_left"]), "--board", "chessboard:8x5:0.025"], "no image shows"),
    (["--images", str(SETS["opencv_left"]), "--board", BOARD, "--fix", "fx"], "cannot fix"),
])
def test_bad_image_inputs_exit_2_with_one_line(tmp_path, capsys, argv, says):
    assert main(["calibrate", "geometry", *argv, "-o", str(tmp_path / "c.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and says in err, err
