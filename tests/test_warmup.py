"""Warm-up model: exponential fit with checked uncertainty, "stable after", command and score."""

import numpy as np
import pytest

from rimproc.calib.warmup import (STABLE_THRESHOLD_M, ExpDrift, drift_series, fit_exponential,
                                  stable_after_from_curve)
from rimproc.cli import build_parser, run_cli
from rimproc.score.warmup import score_warmup
from tests.support.distance_synth import SynthSensor, write_wall

COMMANDS = {"calibrate": ("rimproc.commands.calibrate", "calibrate")}


def _cli(argv):
    return run_cli(argv, build_parser(COMMANDS))


def test_exponential_fit_reports_its_own_spread():
    # the covariance's standard deviations must match the spread of estimates over seeds (within ~25 %)
    t = np.arange(0, 1800, 10.0)
    truth = ExpDrift(2.5, 0.05, 120.0)
    sigma = 0.001
    est = []
    for seed in range(60):
        rng = np.random.default_rng(seed)
        est.append(fit_exponential(t, truth(t) + sigma * rng.standard_normal(t.size)))
    taus = np.array([e.tau_s for e in est])
    amps = np.array([e.amplitude for e in est])
    assert abs(taus.mean() - 120.0) < 4 * taus.std() / np.sqrt(len(taus))
    assert abs(amps.mean() - 0.05) < 4 * amps.std() / np.sqrt(len(amps))
    reported = np.median([e.tau_s_std for e in est])
    assert 0.75 < taus.std() / reported < 1.33
    assert 0.75 < np.median([e.rms for e in est]) / sigma < 1.05


def test_stable_after_formula_matches_the_curve():
    m = ExpDrift(0.0, -0.045, 95.0)
    t = np.linspace(0, 1800, 180001)
    assert m.stable_after_s(0.002) == pytest.approx(95.0 * np.log(0.045 / 0.002))
    assert stable_after_from_curve(t, m(t), 0.002, final_m=0.0) == pytest.approx(m.stable_after_s(0.002), abs=0.02)
    assert ExpDrift(0.0, 0.001, 50.0).stable_after_s(0.002) == 0.0


def test_drift_series_ignores_pixels_invalid_in_any_frame():
    rng = np.random.default_rng(1)
    base = rng.uniform(2, 3, size=(6, 7))
    drift = np.linspace(0.05, 0.0, 20)
    d = base[None] + drift[:, None, None]
    d[3, 2, 2] = np.nan
    s, _ = drift_series(d)
    np.testing.assert_allclose(s - s[-1], drift - drift[-1], atol=1e-12)


@pytest.fixture(scope="module")
def warmups(tmp_path_factory):
    d = tmp_path_factory.mktemp("warm")
    s = SynthSensor(width=32, height=24)
    a = write_wall(d / "a.h5", s, 2.463, 180, seed=4, time0_s=0.0, dt_s=10.0, kind="warmup")
    b = write_wall(d / "b.h5", s, 2.463, 180, seed=5, time0_s=0.0, dt_s=10.0, kind="warmup")
    return s, a, b, d


def test_warmup_command_and_held_out_score(warmups, tmp_path):
    s, a, b, d = warmups
    cal = tmp_path / "cal.yaml"
    assert _cli(["calibrate", "warmup", str(a), "-o", str(cal), "--plots", str(tmp_path / "plots"), "--quiet"]) == 0
    assert (tmp_path / "plots" / "warmup.png").stat().st_size > 10_000
    sc = score_warmup(b, cal)
    true = s.drift_tau_s * np.log(s.drift_b_m / STABLE_THRESHOLD_M)
    assert sc["stable_after_s_true"] == pytest.approx(true, rel=0.01)
    assert abs(sc["stable_after_s_est"] - sc["stable_after_s_true"]) <= 0.10 * sc["stable_after_s_true"]
    assert sc["drift_residual_rms_m"] <= 0.002
    from rimproc.calibration import read_calibration
    sec = read_calibration(cal).section("warmup")
    assert sec["time_source"] == "meta/time_since_power_on_s"
    assert sec["intensity"]["tau_s"] == pytest.approx(s.drift_tau_s, rel=0.05)


def test_warmup_adds_to_an_existing_calibration(warmups, tmp_path):
    from rimproc.calibration import read_calibration, write_calibration_sections
    s, a, b, d = warmups
    cal = tmp_path / "cal.yaml"
    write_calibration_sections(cal, {"intrinsics": {"fx": 1.0, "fy": 1.0, "cx": 0.0, "cy": 0.0, "skew": 0.0}})
    assert _cli(["calibrate", "warmup", str(a), "-o", str(cal), "--quiet"]) == 0
    data = read_calibration(cal).data
    assert data["intrinsics"]["fx"] == 1.0 and "warmup" in data and data["provenance"][-1]["stage"] == "calibrate warmup"


def test_warmup_bad_input_is_one_line_exit_2(tmp_path, capsys):
    s = SynthSensor(width=8, height=6)
    short = write_wall(tmp_path / "short.h5", s, 2.0, 5, seed=1, kind="warmup")
    assert _cli(["calibrate", "warmup", str(short), "-o", str(tmp_path / "c.yaml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "short.h5" in err[0] and "at least 8" in err[0]
    assert not (tmp_path / "c.yaml").exists()
    assert _cli(["calibrate", "warmup", str(tmp_path / "missing.h5"), "-o", str(tmp_path / "c.yaml")]) == 2
