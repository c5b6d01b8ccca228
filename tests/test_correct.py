"""Correction: fused kernel against the numpy reference, documented order, command, no added noise."""

import numpy as np
import pytest

from rimproc.calib.distance import CYCLIC_KINDS, DistanceCalibration, ReflectivityModel, fit_cyclic
from rimproc.calib.warmup import ExpDrift, WarmupModel
from rimproc.cli import build_parser, run_cli
from rimproc.correct import CorrectionTables, correct_distance, correct_distance_reference
from rimproc.io import open_recording
from tests.support.distance_synth import F_MOD, SynthSensor, write_wall

COMMANDS = {"correct": ("rimproc.commands.correct", "correct"),
            "calibrate": ("rimproc.commands.calibrate", "calibrate")}


def _cli(argv):
    return run_cli(argv, build_parser(COMMANDS))


def _calibration(kind, rng, shape=(6, 8)):
    x = np.linspace(0.4, 7.4, 4000)
    g = fit_cyclic(kind, x, 0.03 * np.sin(2 * np.pi * x / 1.87) + 0.002 * x, np.ones_like(x), F_MOD)
    return DistanceCalibration(g, 0.01 * rng.standard_normal(shape), ReflectivityModel(3.0, (0.004, -0.0005)),
                               F_MOD, {})


@pytest.mark.parametrize("kind", CYCLIC_KINDS)
def test_kernel_matches_reference(kind):
    rng = np.random.default_rng(3)
    cal = _calibration(kind, rng)
    warm = WarmupModel(ExpDrift(2.0, 0.04, 100.0), None)
    tables = CorrectionTables.build(cal, warm)
    d = rng.uniform(0.2, 7.6, size=(5, 6, 8)).astype(np.float32)     # also outside the fitted domain
    d[1, 2, 3] = np.nan
    amp = rng.uniform(5, 3000, size=d.shape).astype(np.float32)
    t = np.array([0.0, 30.0, 100.0, 600.0, 2000.0])
    fast = correct_distance(d, amp, t, tables)
    ref = correct_distance_reference(d, amp, t, tables)
    assert np.isnan(fast[1, 2, 3]) and np.isnan(ref[1, 2, 3])
    np.testing.assert_allclose(fast, ref, atol=2e-6, equal_nan=True)   # float32 output, 1 mm table


def test_order_is_warmup_cyclic_fpn_reflectivity():
    rng = np.random.default_rng(5)
    cal = _calibration("lut", rng)
    warm = WarmupModel(ExpDrift(2.0, 0.04, 100.0), None)
    d = np.full((1, 6, 8), 3.0, np.float32)
    amp = np.full(d.shape, 50.0, np.float32)
    t = np.array([50.0])
    # warm-up as a phase offset inside the cyclic distortion: D1 = f(f^-1(D) - w), D2 = D1 - g(D1) = D - g(D) - w
    w = 0.04 * np.exp(-0.5)
    u = 3.0 - cal.cyclic(3.0)                       # f^-1(D)
    d1 = u - w
    for _ in range(30):                             # f(u - w): solve D1 = (u - w) + g(D1) by fixed point
        d1 = (u - w) + cal.cyclic(d1)
    d2 = d1 - cal.cyclic(d1)
    np.testing.assert_allclose(d2, 3.0 - cal.cyclic(3.0) - w, atol=1e-12)
    expect = d2 - cal.fpn_m - cal.reflectivity(50.0)
    out = correct_distance(d, amp, t, CorrectionTables.build(cal, warm))
    np.testing.assert_allclose(out[0], expect, atol=2e-6)
    # without amplitude the reflectivity step is skipped, without a warm-up model the first step
    out = correct_distance(d, None, None, CorrectionTables.build(cal, None))
    np.testing.assert_allclose(out[0], 3.0 - cal.cyclic(3.0) - cal.fpn_m, atol=2e-6)


@pytest.fixture(scope="module")
def walls(tmp_path_factory):
    d = tmp_path_factory.mktemp("wall")
    s = SynthSensor(width=32, height=24)
    a = write_wall(d / "a.h5", s, 2.463, 40, seed=3)
    return s, a, d


def test_correct_command_and_no_added_noise(walls, tmp_path):
    from rimproc.calibration import write_calibration_sections
    s, wall, d = walls
    rng = np.random.default_rng(9)
    cal = _calibration("bspline", rng, shape=(24, 32))
    sec, arrays = cal.to_section()
    calf = tmp_path / "c.yaml"
    write_calibration_sections(calf, {"distance": sec}, arrays)
    out = tmp_path / "out.h5"
    assert _cli(["correct", str(wall), "--calibration", str(calf), "-o", str(out), "--quiet"]) == 0
    assert _cli(["correct", str(out), "--calibration", str(calf), "-o", str(tmp_path / "twice.h5")]) == 2
    with open_recording(wall) as a, open_recording(out) as b:
        raw, amp = a.read("distance"), a.read("amplitude")
        corr = b.read("distance")
        assert b.raw is None and b.has_truth and b.attrs["corrected_with"] == str(calf)
        np.testing.assert_array_equal(b.read("truth/range_m"), a.read("truth/range_m"))
        np.testing.assert_allclose(corr, correct_distance_reference(raw, amp, None,
                                                                    CorrectionTables.build(cal, None)), atol=2e-6)
    # the per-pixel single-frame spread changes only by the cyclic model's slope: |1 - g'(D)|
    sd_raw = np.std(raw, axis=0, ddof=1)
    sd_cor = np.std(corr, axis=0, ddof=1)
    mean_d = np.mean(raw, axis=0)
    slope = (cal.cyclic(mean_d + 1e-4) - cal.cyclic(mean_d - 1e-4)) / 2e-4
    ratio = np.median(sd_cor / sd_raw)
    assert abs(ratio - np.median(np.abs(1 - slope))) < 0.02
    assert abs(ratio - 1) <= 0.05 + np.max(np.abs(slope))


def test_correct_bad_inputs(walls, tmp_path, capsys):
    from rimproc.calibration import write_calibration_sections
    s, wall, d = walls
    cal = _calibration("lut", np.random.default_rng(1), shape=(10, 10))
    sec, arrays = cal.to_section()
    calf = tmp_path / "c.yaml"
    write_calibration_sections(calf, {"distance": sec}, arrays)
    assert _cli(["correct", str(wall), "--calibration", str(calf), "-o", str(tmp_path / "o.h5")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "10x10" in err[0] and "32x24" in err[0]
    empty = tmp_path / "e.yaml"
    write_calibration_sections(empty, {"intrinsics": {"fx": 1.0, "fy": 1.0, "cx": 0.0, "cy": 0.0}})
    assert _cli(["correct", str(wall), "--calibration", str(empty), "-o", str(tmp_path / "o.h5")]) == 2
    assert "neither a distance nor a warmup" in capsys.readouterr().err
    assert not (tmp_path / "o.h5").exists()


def test_wrapped_readings_are_unwrapped_inside_the_calibrated_window():
    from rimproc.calib.distance import unambiguous_range_m
    u = unambiguous_range_m(F_MOD)
    x = np.linspace(0.5, u + 0.2, 4000)             # a domain reaching past the unambiguous range
    g = fit_cyclic("lut", x, 0.02 * np.sin(2 * np.pi * x / 1.87), np.ones_like(x), F_MOD)
    cal = DistanceCalibration(g, np.zeros((1, 2)), None, F_MOD, {})
    tables = CorrectionTables.build(cal, None)
    assert tables.unwrap_below_m == pytest.approx(g.domain_m[1] - u)
    d = np.array([[[0.05, 3.0]]], np.float32)       # 0.05 m is a wrapped reading of u + 0.05
    for fn in (correct_distance, correct_distance_reference):
        out = fn(d, None, None, tables)
        np.testing.assert_allclose(out[0, 0], [u + 0.05 - g(u + 0.05), 3.0 - g(3.0)], atol=2e-6)
