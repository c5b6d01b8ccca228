"""`rimproc calibrate distance`: truth path, real-data path (depth only + reference CSV), wall, bad inputs, plots."""

import numpy as np
import pytest

from rimproc.calibration import read_calibration
from rimproc.cli import build_parser, run_cli
from tests.support.distance_synth import SynthSensor, write_trackline, write_wall

COMMANDS = {"calibrate": ("rimproc.commands.calibrate", "calibrate"),
            "correct": ("rimproc.commands.correct", "correct")}
STEPS = np.round(np.arange(0.5, 7.41, 0.3), 3)
MODELS = ["--models", "lut,harmonic"]


def _cli(argv):
    return run_cli(argv, build_parser(COMMANDS))


@pytest.fixture(scope="module")
def recs(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    s = SynthSensor(width=32, height=24)
    sim = write_trackline(d / "sim.h5", s, STEPS, 3, seed=1)
    real = write_trackline(d / "real.h5", s, STEPS, 3, seed=1, with_truth=False)   # same numbers, no truth
    csv = d / "ref.csv"
    csv.write_text("frame,reference_distance_m\n" + "".join(f"{i},{STEPS[i // 3]}\n" for i in range(3 * STEPS.size)))
    wall = write_wall(d / "wall.h5", s, 2.463, 12, seed=3)
    other = write_wall(d / "other.h5", SynthSensor(width=16, height=12), 2.463, 4, seed=3)
    return d, sim, real, csv, wall, other


def test_truth_and_real_data_paths_agree(recs, tmp_path):
    d, sim, real, csv, wall, other = recs
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    assert _cli(["calibrate", "distance", str(sim), "-o", str(a), "--plots", str(tmp_path / "p"), "--quiet"]
                + MODELS) == 0
    assert _cli(["calibrate", "distance", str(real), "--reference", str(csv), "-o", str(b), "--quiet"] + MODELS) == 0
    ca, cb = read_calibration(a), read_calibration(b)
    sa, sb = ca.section("distance"), cb.section("distance")
    assert sa["selected"] == sb["selected"]
    assert sa["reference_source"] == "meta/reference_distance_m" and sb["reference_source"] == str(csv)
    np.testing.assert_allclose(cb.arrays["distance_fpn_m"], ca.arrays["distance_fpn_m"], atol=1e-5)
    assert ca.data["image_size"] == [32, 24] and ca.data["provenance"][-1]["stage"] == "calibrate distance"
    for name in ("distance_error.png", "fpn_map.png"):
        assert (tmp_path / "p" / name).stat().st_size > 10_000


def test_wall_gives_the_fpn(recs, tmp_path):
    d, sim, real, csv, wall, other = recs
    c = tmp_path / "c.yaml"
    assert _cli(["calibrate", "distance", str(sim), "--wall", str(wall), "-o", str(c), "--quiet"] + MODELS) == 0
    sec = read_calibration(c).section("distance")
    assert sec["fpn"]["source"] == "wall" and sec["wall_distance_m"] == pytest.approx(2.463)
    c2 = tmp_path / "c2.yaml"
    assert _cli(["calibrate", "distance", str(sim), "--wall", str(wall), "--wall-mode", "joint", "-o", str(c2),
                 "--quiet"] + MODELS) == 0
    assert read_calibration(c2).section("distance")["fpn"]["source"] == "trackline+wall"


def _one_line_exit_2(capsys, argv, *needles):
    assert _cli(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for n in needles:
        assert n in err[0], err[0]


def test_bad_inputs(recs, tmp_path, capsys):
    d, sim, real, csv, wall, other = recs
    out = tmp_path / "c.yaml"
    n = 3 * STEPS.size
    bad = tmp_path / "bad.csv"
    bad.write_text("frame,reference_distance_m\n" + "".join(f"{i},1.0\n" for i in range(n - 1)))
    _one_line_exit_2(capsys, ["calibrate", "distance", str(real), "--reference", str(bad), "-o", str(out)],
                     "bad.csv", f"{n - 1} of the recording's {n}")
    bad.write_text("frame,reference_distance_m\n0,1.0\n0,1.0\n")
    _one_line_exit_2(capsys, ["calibrate", "distance", str(real), "--reference", str(bad), "-o", str(out)],
                     "listed twice")
    bad.write_text(f"frame,reference_distance_m\n{n},1.0\n")
    _one_line_exit_2(capsys, ["calibrate", "distance", str(real), "--reference", str(bad), "-o", str(out)],
                     f"frame {n} outside")
    bad.write_text("frame;distance\n0;1\n")
    _one_line_exit_2(capsys, ["calibrate", "distance", str(real), "--reference", str(bad), "-o", str(out)],
                     "header")
    bad.write_text("frame,reference_distance_m\n0,far\n")
    _one_line_exit_2(capsys, ["calibrate", "distance", str(real), "--reference", str(bad), "-o", str(out)],
                     "line 2")
    _one_line_exit_2(capsys, ["calibrate", "distance", str(real), "-o", str(out)], "real.h5", "--reference")
    _one_line_exit_2(capsys, ["calibrate", "distance", str(sim), "--wall", str(other), "-o", str(out)],
                     "other.h5", "16x12", "32x24")
    _one_line_exit_2(capsys, ["calibrate", "distance", str(tmp_path / "nope.h5"), "-o", str(out)], "nope.h5")
    _one_line_exit_2(capsys, ["calibrate", "distance", str(sim), "-o", str(out), "--models", "lut,spline"],
                     "unknown variant(s) spline")
    assert not out.exists()


def test_calibrated_intrinsics_give_the_ranges(recs, tmp_path):
    from rimproc.calibration import write_calibration_sections
    d, sim, real, csv, wall, other = recs
    s = SynthSensor(width=32, height=24)
    c = tmp_path / "c.yaml"
    write_calibration_sections(c, {"image_size": [32, 24], "intrinsics": s.intrinsics.as_dict(),
                                   "distortion": {"k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0, "k3": 0.0}})
    assert _cli(["calibrate", "distance", str(sim), "-o", str(c), "--quiet"] + MODELS) == 0
    cal = read_calibration(c)
    assert cal.section("distance")["range_source"] == "plane d/z, calibration intrinsics"
    assert cal.section("intrinsics")["fx"] == s.intrinsics.fx          # other sections kept
    b = tmp_path / "b.yaml"    # the recording's own /camera holds the same model here: the same fit
    assert _cli(["calibrate", "distance", str(sim), "-o", str(b), "--quiet"] + MODELS) == 0
    assert read_calibration(b).section("distance")["range_source"] == "plane d/z, recording /camera intrinsics"
    np.testing.assert_allclose(cal.arrays["distance_fpn_m"], read_calibration(b).arrays["distance_fpn_m"], atol=1e-5)
