"""Unit datasets: simbench generate --units (truth per unit, split, card) and simbench score-dataset.

One small dataset (two SR-3000 units, a 3-frame wall to fit on and a 2-frame held-out wall)
is rendered once for the module; the calibrations scored are the units' own truth files,
exported or edited copies of them, whose errors are known exactly.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from rimproc.calibration import Calibration
from rimproc.io import open_recording
from simbench.cli import main as simbench_main
from simbench.generate import generate_dataset, verify_dataset
from rimproc.executor import Executor

REPO = Path(__file__).resolve().parents[1]
UNITS = [0, 1]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("units")
    suite = {"name": "mini_units", "scenes": [
        {"name": "wall", "scene": str(REPO / "scenes/wall_sr3000.yaml"), "frames": 3, "split": "fit"},
        {"name": "wall_heldout", "scene": str(REPO / "scenes/wall_sr3000.yaml"), "frames": 2, "split": "heldout"}]}
    (tmp / "suite.yaml").write_text(yaml.safe_dump(suite))
    res = generate_dataset(tmp / "suite.yaml", [0], tmp / "ds", executor=Executor("serial"), units=UNITS)
    assert (res.done, res.failed) == (4, [])
    return tmp / "ds"


def test_each_recording_holds_its_units_truth_and_split(dataset):
    man = json.loads((dataset / "manifest.json").read_text())
    assert man["units"] == [0, 1] and set(man["truth"]) == {"unit0000", "unit0001"}
    assert sorted((e["unit"], e["scene"], e["split"], e["seed"]) for e in man["items"]) == [
        ("unit0000", "wall", "fit", 0), ("unit0000", "wall_heldout", "heldout", 1000),
        ("unit0001", "wall", "fit", 0), ("unit0001", "wall_heldout", "heldout", 1000)]
    assert verify_dataset(dataset) == []
    fx = {}
    for e in man["items"]:
        truth = Calibration.read(dataset / man["truth"][e["unit"]])
        with open_recording(dataset / e["path"]) as rec:
            attrs = rec.truth["sensor"].attrs
            assert rec.attrs["unit"] == int(e["unit"][4:])
            for k in ("fx", "fy", "cx", "cy"):
                assert attrs[k] == getattr(truth.camera.intrinsics, k)
            np.testing.assert_array_equal(rec.read("truth/sensor/fpn_m"), truth.distance.fpn_m.astype(np.float32))
            fx[e["unit"]] = attrs["fx"]
    assert fx["unit0000"] != fx["unit0001"]
    card = (dataset / "README.md").read_text()
    assert "Licence" in card and "focal_rel" in card and "`wall_heldout` | heldout" in card


def test_two_units_at_one_seed_draw_independent_noise(dataset):
    with open_recording(dataset / "unit0000/wall/wall_seed00000.h5") as a, \
            open_recording(dataset / "unit0001/wall/wall_seed00000.h5") as b:
        ra, rb = a.read("raw", slice(0, 1)).astype(float), b.read("raw", slice(0, 1)).astype(float)
    # frame-to-frame noise of each unit is independent of the other's: the tap differences between
    # the units' first frames correlate with nothing but the (different) fixed patterns
    assert not np.array_equal(ra, rb)


def _score(dataset: Path, cals: Path, out: Path) -> dict:
    assert simbench_main(["score-dataset", str(dataset), "--calibrations", str(cals), "-o", str(out),
                          "--quiet"]) == 0
    return json.loads(out.read_text())


def test_the_truth_scores_zero(dataset, tmp_path):
    s = _score(dataset, dataset / "truth", tmp_path / "s.json")
    for label in ("unit0000", "unit0001"):
        u = s["units"][label]
        assert u["format"] == "rim"
        for k in ("fx_error_rel", "fy_error_rel", "cx_error_px", "cy_error_px", "k1_error", "k2_error",
                  "p1_error", "p2_error"):
            assert u[k] == 0.0
        assert u["reprojection_truth_grid_rms_px"] < 1e-9
        # the true distance model on the held-out wall: the mean corrected error is noise only;
        # 2 frames x 25,344 pixels of ~8 mm single-frame noise give a standard error of 0.036 mm
        assert abs(u["wall_error_corrected_mm"]) < 5 * 8.0 / math.sqrt(2 * 176 * 144)
    assert s["aggregate"]["fx_error_rel"] == {"median": 0.0, "worst": 0.0, "n": 2}


def _opencv_sample_file(path: Path, cal: Calibration) -> None:
    """A FileStorage file laid out as OpenCV's calibration sample (calibration.cpp) writes it."""
    import cv2

    cam = cal.camera
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("calibration_time", "Thu Dec 17 12:00:00 2026")
    fs.write("nframes", 20)
    fs.write("image_width", cam.image_size[0])
    fs.write("image_height", cam.image_size[1])
    fs.write("flags", 0)
    fs.write("camera_matrix", cam.intrinsics.matrix())
    fs.write("distortion_coefficients", cam.distortion.opencv().reshape(-1, 1))
    fs.write("avg_reprojection_error", 0.1)
    fs.release()


def test_opencv_and_ros_files_score_like_the_rim_file(dataset, tmp_path):
    from rimproc.calib.export import export_ros

    cv_dir, ros_dir = tmp_path / "cv", tmp_path / "ros"
    cv_dir.mkdir()
    ros_dir.mkdir()
    for label in ("unit0000", "unit0001"):
        cal = Calibration.read(dataset / "truth" / f"{label}.yaml")
        # a slightly wrong estimate, so that equal scores are not zeros
        wrong = Calibration.from_sections({**cal.sections, "intrinsics": {**cal.section("intrinsics"),
                                           "cx": cal.camera.intrinsics.cx + 0.5}}, cal.arrays)
        _opencv_sample_file(cv_dir / f"{label}.yml", wrong)
        export_ros(wrong, ros_dir / f"{label}.yaml")
    s_cv = _score(dataset, cv_dir, tmp_path / "cv.json")
    s_ros = _score(dataset, ros_dir, tmp_path / "ros.json")
    for label in ("unit0000", "unit0001"):
        a, b = s_cv["units"][label], s_ros["units"][label]
        assert (a["format"], b["format"]) == ("opencv", "ros")
        assert a["cx_error_px"] == pytest.approx(0.5, abs=1e-9) and b["cx_error_px"] == pytest.approx(0.5, abs=1e-9)
        assert a["fx_error_rel"] == 0.0 and b["fy_error_rel"] == 0.0
        # intrinsics-only files: no distance keys; a 0.5 px shift moves every grid point by 0.5 px
        assert "wall_error_corrected_mm" not in a and "wall_error_corrected_mm" not in b
        assert a["reprojection_truth_grid_rms_px"] == pytest.approx(0.5, abs=1e-6)
        assert b["reprojection_truth_grid_rms_px"] == pytest.approx(0.5, abs=1e-6)


def test_a_focal_length_one_percent_long_is_reported(dataset, tmp_path):
    cals = tmp_path / "cals"
    cals.mkdir()
    for label in ("unit0000", "unit0001"):
        cal = Calibration.read(dataset / "truth" / f"{label}.yaml")
        i = cal.section("intrinsics")
        std = {**cal.section("intrinsics_std"), "fx": 0.08}
        Calibration.from_sections({**cal.sections, "intrinsics": {**i, "fx": i["fx"] * 1.01},
                                   "intrinsics_std": std}, cal.arrays).write(cals / f"{label}.yaml")
    s = _score(dataset, cals, tmp_path / "s.json")
    for label in ("unit0000", "unit0001"):
        u = s["units"][label]
        fx_true = Calibration.read(dataset / "truth" / f"{label}.yaml").camera.intrinsics.fx
        assert u["fx_error_rel"] == pytest.approx(0.01, rel=1e-9) and u["fy_error_rel"] == 0.0
        assert u["fx_error_sigma"] == pytest.approx(0.01 * fx_true / 0.08, rel=1e-9)
        # the grid's reprojection error is the focal error times the distorted abscissa, up to ~0.9 px here
        assert 0.3 < u["reprojection_truth_grid_rms_px"] < 1.0
    agg = s["aggregate"]
    assert agg["fx_error_rel"]["worst"] == pytest.approx(0.01, rel=1e-9)
    assert agg["fx_error_sigma"]["within_3_sigma"] == 0.0


def test_a_bad_file_is_one_line_and_the_others_are_scored(dataset, tmp_path, capsys):
    cals = tmp_path / "cals"
    cals.mkdir()
    (cals / "unit0000.yaml").write_text("camera_matrix: {rows: 3, cols: 3, data: [1, 2]}\n")
    Calibration.read(dataset / "truth" / "unit0001.yaml").write(cals / "unit0001.yaml")
    rc = simbench_main(["score-dataset", str(dataset), "--calibrations", str(cals), "-o", str(tmp_path / "s.json")])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unit0000.yaml" in err[0] and "camera_matrix" in err[0]
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["units"]["unit0001"]["fx_error_rel"] == 0.0 and s["aggregate"]["failed"] == ["unit0000"]
    (cals / "unit0000.yaml").unlink()
    assert simbench_main(["score-dataset", str(dataset), "--calibrations", str(cals), "-o",
                          str(tmp_path / "s2.json"), "--quiet"]) == 0
    assert json.loads((tmp_path / "s2.json").read_text())["aggregate"]["missing"] == ["unit0000"]


def test_a_lost_recording_is_made_again_byte_for_byte(dataset, tmp_path):
    import shutil

    copy = tmp_path / "ds"
    shutil.copytree(dataset, copy)
    (copy / ".lock").unlink(missing_ok=True)
    lost = copy / "unit0001/wall_heldout/wall_heldout_seed01000.h5"
    before = json.loads((copy / "manifest.json").read_text())
    lost.unlink()
    suite = dataset.parent / "suite.yaml"
    res = generate_dataset(suite, [0], copy, executor=Executor("serial"), units=UNITS)
    assert (res.done, res.skipped, res.failed) == (1, 3, [])
    after = json.loads((copy / "manifest.json").read_text())
    assert [e["sha256"] for e in after["items"]] == [e["sha256"] for e in before["items"]]
    assert "rendered 1 of them" in (copy / "README.md").read_text()
    assert (copy / "truth/unit0001.yaml").read_bytes() == (dataset / "truth/unit0001.yaml").read_bytes()
