"""Every command refuses an output that is (or resolves to) one of its inputs: exit 2, one line, input intact."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rimproc.cli import main
from simbench.cli import main as simbench_main
from tests.support.refusal import assert_refused
from tests.support.sample_files import valid_calibration, valid_points, write_valid_recording

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def files(tmp_path):
    rec = write_valid_recording(tmp_path / "rec.h5")
    cal = valid_calibration(tmp_path / "cal.yaml")
    pts = tmp_path / "points.json"
    pts.write_text(json.dumps(valid_points()))
    mot = tmp_path / "gt.txt"
    mot.write_text("1,1,10,10,20,40,1,-1,-1,-1\n")
    npz = tmp_path / "taps.npz"
    np.savez(npz, taps=np.zeros((2, 4, 6, 8), np.uint16), modulation_hz=20e6, time_s=np.arange(2) * 0.1)
    pipe = tmp_path / "pipe.yaml"
    pipe.write_text("stages:\n  - decode\n")
    suite = tmp_path / "suite.yaml"
    suite.write_text("name: s\nscenes:\n  - {name: w, scene: scenes/wall_sr3000.yaml}\n")
    link = tmp_path / "link.h5"
    link.symlink_to(rec)
    return {"rec": rec, "cal": cal, "pts": pts, "mot": mot, "npz": npz, "pipe": pipe, "suite": suite, "link": link,
            "npz_side": cal.with_suffix(".npz")}


RIMPROC = {
    "correct": (["correct", "{rec}", "--calibration", "{cal}", "-o", "{rec}", "--quiet"], "rec"),
    "correct_over_calibration": (["correct", "{rec}", "--calibration", "{cal}", "-o", "{cal}", "--quiet"], "cal"),
    "correct_over_sidecar": (["correct", "{rec}", "--calibration", "{cal}", "-o", "{npz_side}", "--quiet"], "cal"),
    "decode": (["decode", "{rec}", "-o", "{rec}", "--quiet"], "rec"),
    "decode_through_symlink": (["decode", "{rec}", "-o", "{link}", "--quiet"], "rec"),
    "export": (["export", "{cal}", "--format", "opencv", "-o", "{cal}"], "cal"),
    "calibrate_geometry_points": (["calibrate", "geometry", "--points", "{pts}", "-o", "{pts}", "--quiet"], "pts"),
    "calibrate_warmup": (["calibrate", "warmup", "{rec}", "-o", "{rec}", "--quiet"], "rec"),
    "calibrate_distance": (["calibrate", "distance", "{rec}", "-o", "{rec}", "--quiet"], "rec"),
    "track": (["track", "{rec}", "-o", "{rec}", "--quiet"], "rec"),
    "track_into_the_input_folder": (["track", "{rec}", "-o", "{tmp}", "--quiet"], "rec"),
    "score_mot": (["score", "--mot-gt", "{mot}", "--mot-tracks", "{mot}", "-o", "{mot}"], "mot"),
    "score_calibration": (["score", "{rec}", "--calibration", "{cal}", "-o", "{cal}"], "cal"),
    "import": (["import", "npz", "{npz}", "-o", "{npz}", "--quiet"], "npz"),
    "batch": (["batch", "{rec}", "--pipeline", "{pipe}", "-o", "{rec}", "--quiet"], "rec"),
    "batch_over_pipeline": (["batch", "{rec}", "--pipeline", "{pipe}", "-o", "{pipe}", "--quiet"], "pipe"),
}
SIMBENCH = {
    "render": (["render", "{suite}", "-o", "{suite}", "--quiet"], "suite"),
    "preview": (["preview", "{rec}", "-o", "{rec}"], "rec"),
    "generate": (["generate", "{suite}", "--seeds", "0", "-o", "{suite}", "--quiet"], "suite"),
    "bench": (["bench", "{suite}", "-o", "{suite}", "--quiet"], "suite"),
}


def _argv(template, files, tmp_path):
    return [a.format(tmp=tmp_path, **files) for a in template]


@pytest.mark.parametrize("case", sorted(RIMPROC))
def test_rimproc_refuses_writing_over_an_input(tmp_path, capsys, files, case):
    template, victim = RIMPROC[case]
    assert_refused(main, _argv(template, files, tmp_path), capsys, names="", problem="would",
                   inputs=[tmp_path], folder=tmp_path)


@pytest.mark.parametrize("case", sorted(SIMBENCH))
def test_simbench_refuses_writing_over_an_input(tmp_path, capsys, files, case):
    template, victim = SIMBENCH[case]
    argv = _argv(template, files, tmp_path)
    if case == "preview":     # preview wants an image name: the input is a .png here
        png = tmp_path / "in.png"
        png.write_bytes(b"\x89PNG")
        argv = ["preview", str(png), "-o", str(png)]
    assert_refused(simbench_main, argv, capsys, names="", problem="would", inputs=[tmp_path], folder=tmp_path)


def test_the_line_names_the_output_and_the_input(tmp_path, capsys, files):
    line = assert_refused(main, ["correct", files["rec"], "--calibration", files["cal"], "-o", files["rec"],
                                 "--quiet"], capsys, names=files["rec"], problem="output would overwrite the input",
                          inputs=[tmp_path], folder=tmp_path)
    assert line.count(str(files["rec"])) == 2


@pytest.mark.parametrize("command", ["decode", "correct"])
def test_derived_recordings_are_byte_reproducible_without_created(tmp_path, files, command):
    import time

    outs = []
    for k in range(2):
        out = tmp_path / f"o{k}.h5"
        extra = ["--calibration", str(files["cal"])] if command == "correct" else []
        assert main([command, str(files["rec"]), *extra, "-o", str(out), "--quiet"]) == 0
        outs.append(out.read_bytes())
        time.sleep(1.1)     # a clock-made `created` would differ
    assert outs[0] == outs[1]
