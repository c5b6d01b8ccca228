"""Calibrations, POINTS.json and MOTChallenge files with impossible contents: one line, exit 2, nothing written."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import yaml

from rimproc.calibration import Calibration, write_calibration_sections
from rimproc.cli import main
from tests.support.refusal import assert_refused
from tests.support.sample_files import valid_calibration, valid_points, write_valid_recording

ROOT = Path(__file__).resolve().parents[1]


def _edit(cal: Path, change) -> None:
    doc = yaml.safe_load(cal.read_text())
    change(doc)
    cal.write_text(yaml.safe_dump(doc))


def test_a_valid_calibration_corrects(tmp_path, capsys):
    rec = write_valid_recording(tmp_path / "rec.h5")
    cal = valid_calibration(tmp_path / "cal" / "cal.yaml")
    assert main(["correct", str(rec), "--calibration", str(cal), "-o", str(tmp_path / "o.h5"), "--quiet"]) == 0


def _set(keys, value):
    def change(doc):
        d = doc
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value
    return change


CAL_CASES = {
    "cyclic_nan": (_set(["distance", "cyclic", "cos_m"], [float("nan"), 0.0]), "cos_m must be finite"),
    "warmup_tau_nan": (_set(["warmup", "distance_m", "tau_s"], float("nan")), "tau_s must be a finite"),
    "warmup_tau_negative": (_set(["warmup", "distance_m", "tau_s"], -5.0), "tau_s must be positive"),
    "cyclic_kind_unknown": (_set(["distance", "cyclic", "kind"], "wavelet"), "unknown cyclic kind 'wavelet'"),
    "orders_not_numbers": (_set(["distance", "cyclic", "orders"], ["one"]), "orders must be"),
    "modulation_zero": (_set(["distance", "modulation_hz"], 0.0), "modulation_hz must be positive"),
    "arrays_npy": (_set(["arrays_file"], "cal.npy"), "arrays_file must be the name of an .npz"),
    "arrays_outside": (_set(["arrays_file"], "../../../../etc/passwd"), "arrays_file must be the name of an .npz"),
    "arrays_absolute": (None, "arrays_file must be the name of an .npz"),
    "arrays_missing": (_set(["arrays_file"], "other.npz"), "arrays_file other.npz is missing"),
    "intrinsics_text": (_set(["intrinsics", "fx"], "wide"), "bad intrinsics"),
}


@pytest.mark.parametrize("case", sorted(CAL_CASES))
def test_impossible_calibration_is_refused(tmp_path, capsys, case):
    rec = write_valid_recording(tmp_path / "rec.h5")
    cal = valid_calibration(tmp_path / "cal" / "cal.yaml")
    change, problem = CAL_CASES[case]
    if case == "arrays_absolute":   # another calibration's arrays, by absolute path
        other = valid_calibration(tmp_path / "other" / "other.yaml")
        change = _set(["arrays_file"], str(other.with_suffix(".npz")))
    _edit(cal, change)
    out = tmp_path / "out" / "o.h5"
    (tmp_path / "out").mkdir()
    line = assert_refused(main, ["correct", rec, "--calibration", cal, "-o", out, "--quiet"], capsys, names=cal,
                          problem=problem, inputs=[rec, cal.parent], output=out, folder=tmp_path / "out")
    assert "Traceback" not in line


def test_sidecar_is_never_opened_outside_the_folder(tmp_path, monkeypatch):
    cal = valid_calibration(tmp_path / "cal" / "cal.yaml")
    _edit(cal, _set(["arrays_file"], "../../../../etc/passwd"))
    opened = []
    real = np.load
    monkeypatch.setattr(np, "load", lambda f, *a, **k: opened.append(f) or real(f, *a, **k))
    with pytest.raises(Exception, match="arrays_file must be"):
        Calibration.read(cal)
    assert opened == []


def test_concurrent_calibration_updates_are_all_kept(tmp_path):
    """Read-modify-write under the file lock: writers in several threads and processes lose no section."""
    cal = tmp_path / "cal.yaml"
    code = ("import sys; from rimproc.calibration import write_calibration_sections as w\n"
            "for i in range(15): w(sys.argv[1], {f'p{sys.argv[2]}_{i}': {'v': i}})\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([sys.executable, "-c", code, str(cal), str(k)], env=env) for k in range(3)]

    def here():
        for i in range(15):
            write_calibration_sections(cal, {f"t_{i}": {"v": i}})
    threads = [threading.Thread(target=here)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(p.wait(120) == 0 for p in procs)
    keys = set(yaml.safe_load(cal.read_text()))
    want = {f"p{k}_{i}" for k in range(3) for i in range(15)} | {f"t_{i}" for i in range(15)}
    assert want <= keys


# -- POINTS.json ---------------------------------------------------------------------------------
def _points_text(tmp_path: Path, edit) -> Path:
    doc = valid_points()
    text = edit(doc, json.dumps(doc))
    path = tmp_path / "points.json"
    path.write_text(text)
    return path


def _dup_object_point(doc, text):
    first = next(iter(doc["object_points"]))
    return text.replace('"object_points": {', f'"object_points": {{"{first}": [9.0, 9.0, 9.0], ', 1)


def _dup_station_point(doc, text):
    st = doc["stations"][0]
    first = next(iter(st["points"]))
    return text.replace('"points": {', f'"points": {{"{first}": [1.0, 1.0], ', 1)


def _dup_station_name(doc, text):
    doc["stations"][1]["name"] = doc["stations"][0]["name"]
    return json.dumps(doc)


def _nan_point(doc, text):
    first = next(iter(doc["object_points"]))
    return text.replace(f'"{first}": [', f'"{first}": [NaN, ', 1).replace("NaN, ", "NaN, ", 1)


def _text_range(doc, text):
    st = doc["stations"][0]
    st["ranges"] = {next(iter(st["points"])): "far"}
    return json.dumps(doc)


def _degenerate(doc, text):          # every station sees the board from the same place
    for st in doc["stations"]:
        st["points"] = dict(doc["stations"][0]["points"])
    return json.dumps(doc)


POINTS_CASES = {"duplicate_object_id": (_dup_object_point, "given twice"),
                "duplicate_station_id": (_dup_station_point, "given twice"),
                "duplicate_station_name": (_dup_station_name, "appears twice"),
                "nan": (_nan_point, "NaN is not a number"),
                "range_text": (_text_range, "range must be a positive finite distance")}


@pytest.mark.parametrize("case", sorted(POINTS_CASES))
def test_bad_points_are_refused(tmp_path, capsys, case):
    edit, problem = POINTS_CASES[case]
    pts = _points_text(tmp_path, edit)
    (tmp_path / "out").mkdir()
    out = tmp_path / "out" / "cal.yaml"
    assert_refused(main, ["calibrate", "geometry", "--points", pts, "-o", out, "--quiet"], capsys, names=pts,
                   problem=problem, inputs=[pts], output=out, folder=tmp_path / "out")


# -- MOTChallenge ----------------------------------------------------------------------------------
MOT_CASES = {"nan_frame": ("nan,1,10,10,20,40,1,-1,-1,-1\n", "frame nan is not a whole number"),
             "inf_frame": ("inf,1,10,10,20,40,1,-1,-1,-1\n", "frame inf is not a whole number"),
             "frame_zero": ("0,1,10,10,20,40,1,-1,-1,-1\n", "not a whole number from 1"),
             "frame_fraction": ("1.5,1,10,10,20,40,1,-1,-1,-1\n", "not a whole number"),
             "huge_frame": ("1e300,1,10,10,20,40,1,-1,-1,-1\n", "not a whole number from 1"),
             "duplicate_id": ("1,1,10,10,20,40,1\n1,1,30,30,20,40,1\n", "id 1 occurs twice in frame 1"),
             "nan_box": ("1,1,nan,10,20,40,1\n", "box and confidence must be finite"),
             "negative_size": ("1,1,10,10,-20,40,1\n", "negative box width"),
             "text": ("1,one,10,10,20,40\n", "not a MOTChallenge row"),
             "binary": (b"\xff\xfe\x00\x01", "not a MOTChallenge text file")}


@pytest.mark.parametrize("case", sorted(MOT_CASES))
def test_bad_mot_files_are_refused(tmp_path, capsys, case):
    text, problem = MOT_CASES[case]
    good = tmp_path / "gt.txt"
    good.write_text("1,1,10,10,20,40,1,-1,-1,-1\n")
    bad = tmp_path / "bad.txt"
    bad.write_bytes(text if isinstance(text, bytes) else text.encode())
    (tmp_path / "out").mkdir()
    out = tmp_path / "out" / "s.json"
    assert_refused(main, ["score", "--mot-gt", good, "--mot-tracks", bad, "-o", out], capsys, names=bad,
                   problem=problem, inputs=[good, bad], output=out, folder=tmp_path / "out")


_MEMORY_PROBE = """
import resource, sys
import rimproc.score.tracking, motmetrics, trackeval.metrics, pandas  # what scoring imports anyway
from rimproc.cli import main
used = int(open('/proc/self/statm').read().split()[0]) * resource.getpagesize()
limit = used + 100 * 2**20
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))   # 100 MB more than the libraries take
sys.exit(main(sys.argv[1:]))
"""


def test_one_line_with_a_huge_frame_number_scores_in_bounded_memory(tmp_path):
    mot = tmp_path / "t.txt"
    mot.write_text("1000000000,1,10,10,20,40,1,-1,-1,-1\n")
    out = tmp_path / "s.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    p = subprocess.run([sys.executable, "-c", _MEMORY_PROBE, "score", "--mot-gt", str(mot), "--mot-tracks", str(mot),
                        "-o", str(out)], env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    scores = json.loads(out.read_text())["tracking"]
    assert scores["mota"] == 1.0 and scores["idf1"] == 1.0 and scores["num_frames"] == 1_000_000_000


def test_scores_do_not_depend_on_empty_frames(tmp_path):
    from rimproc.score.tracking import score_frames, score_mot_files

    gt = tmp_path / "gt.txt"
    trk = tmp_path / "trk.txt"
    gt.write_text("1,1,10,10,20,40,1\n2,1,12,10,20,40,1\n5,1,20,10,20,40,1\n5,2,60,10,20,40,1\n")
    trk.write_text("1,7,10,10,20,40,1\n2,7,12,11,20,40,1\n5,8,21,10,20,40,1\n")
    got = score_mot_files(gt, trk)
    from rimproc.track.runner import read_mot
    from rimproc.score.tracking import mot_frames_from_array
    dense = score_frames(mot_frames_from_array(read_mot(gt), True), mot_frames_from_array(read_mot(trk), False),
                         frames=list(range(1, 6)))
    assert got == dense
