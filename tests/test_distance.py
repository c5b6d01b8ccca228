"""Distance calibration: cyclic-error models, the joint fit, FPN, scores on a held-out track line."""

import numpy as np
import pytest

from rimproc.calib.distance import (CYCLIC_KINDS, LUT_BIN_M, CyclicModel, DistanceCalibration, StepData,
                                    choose_median_size, fit_cyclic, fit_from_steps, wrap_residual_m)
from rimproc.calib.trackline import aggregate_trackline, ray_z, step_slices
from rimproc.io import open_recording
from rimproc.model import SPEED_OF_LIGHT_M_S
from rimproc.score.distance import score_distance
from tests.support.distance_synth import F_MOD, U_M, SynthSensor, write_trackline


def test_harmonic_demodulation_gives_the_physics_amplitude():
    # PHYSICS.md: a3 = 0.05 gives ~ a3 * lambda / (4 pi) = 5.96 cm, period a quarter of the unambiguous range
    s = SynthSensor(a3=0.05, a5=0.0)
    x = np.linspace(0, U_M, 20001)
    g = s.cyclic_m(x)
    assert abs(np.max(np.abs(g)) - 0.05 * SPEED_OF_LIGHT_M_S / F_MOD / (4 * np.pi)) < 0.002
    shifted = s.cyclic_m(x + U_M / 4)
    np.testing.assert_allclose(shifted, g, atol=1e-9)


def test_wrap_residual():
    r = wrap_residual_m(np.array([0.01, U_M - 0.01, -U_M + 0.02]), F_MOD)
    np.testing.assert_allclose(r, [0.01, -0.01, 0.02], atol=1e-12)


@pytest.mark.parametrize("kind", CYCLIC_KINDS)
def test_cyclic_models_recover_a_known_error(kind):
    rng = np.random.default_rng(11)
    s = SynthSensor(a3=0.05, a5=0.01)
    x = rng.uniform(0.5, 7.4, 200_000)
    sigma = 0.01
    e = s.cyclic_m(x) + sigma * rng.standard_normal(x.size)
    model = fit_cyclic(kind, x, e, np.full(x.size, 1 / sigma ** 2), F_MOD)
    grid = np.linspace(0.55, 7.35, 3000)
    err = model(grid) - s.cyclic_m(grid)
    # noise of a bin mean (LUT: ~LUT_BIN_M wide, n points) and linear-interpolation error b^2/8 max|g''|
    n_bin = x.size * LUT_BIN_M / 6.9
    gpp = np.max(np.abs(np.gradient(np.gradient(s.cyclic_m(grid), grid), grid)))
    tol = 5 * sigma / np.sqrt(n_bin) + LUT_BIN_M ** 2 / 8 * gpp
    assert np.sqrt(np.mean(err ** 2)) < tol, (kind, np.sqrt(np.mean(err ** 2)), tol)


def test_harmonic_model_is_exact_on_its_own_family():
    x = np.linspace(0.5, 7.0, 5000)
    phi = 4 * np.pi * F_MOD * x / SPEED_OF_LIGHT_M_S
    e = 0.003 + 0.001 * x + 0.02 * np.cos(4 * phi) - 0.01 * np.sin(8 * phi) + 0.004 * np.cos(12 * phi)
    m = fit_cyclic("harmonic", x, e, np.ones_like(x), F_MOD)
    np.testing.assert_allclose(m(x), e, atol=1e-10)
    back = CyclicModel.from_dict(m.as_dict())
    np.testing.assert_allclose(back(x), e, atol=1e-10)


def test_model_round_trips_through_a_section():
    rng = np.random.default_rng(2)
    x = rng.uniform(0.5, 7, 5000)
    e = 0.02 * np.sin(3 * x)
    for kind in CYCLIC_KINDS:
        g = fit_cyclic(kind, x, e, np.ones_like(x), F_MOD)
        cal = DistanceCalibration(g, rng.normal(size=(3, 4)) * 0.01, None, F_MOD, {"fpn": {"source": "x"}})
        sec, arrays = cal.to_section()
        back = DistanceCalibration.from_section(sec, arrays)
        np.testing.assert_allclose(back.cyclic(x), g(x), atol=1e-12)
        np.testing.assert_allclose(back.fpn_m, cal.fpn_m, atol=1e-8)


def test_median_size_choice_follows_the_structure():
    rng = np.random.default_rng(4)
    v, u = np.mgrid[0:40, 0:50]
    smooth = 0.01 * np.sin(u / 7.0) * np.cos(v / 9.0)
    noise = 0.004
    a = smooth + noise * rng.standard_normal(smooth.shape)
    b = smooth + noise * rng.standard_normal(smooth.shape)
    assert choose_median_size(a, b)[0] > 1          # smooth truth + noise: filtering wins
    rough = 0.01 * rng.standard_normal(smooth.shape)   # per-pixel truth, little noise: no filter
    a = rough + 0.0005 * rng.standard_normal(smooth.shape)
    b = rough + 0.0005 * rng.standard_normal(smooth.shape)
    assert choose_median_size(a, b)[0] == 1


def _pure_steps(sensor, distances, rng, sigma_mean):
    """StepData drawn from the synthetic model (no recording): mean error per step and pixel."""
    z = sensor.rays_z()
    fpn = sensor.fpn_m()
    rows = {k: [] for k in ("step", "pixel", "distance_m", "error_m")}
    for s, d in enumerate(distances):
        r = d / z
        u = r + fpn
        meas = u + sensor.cyclic_m(u) + sigma_mean * rng.standard_normal(r.shape)
        rows["step"].append(np.full(r.size, s))
        rows["pixel"].append(np.arange(r.size))
        rows["distance_m"].append(meas.ravel())
        rows["error_m"].append((meas - r).ravel())
    c = {k: np.concatenate(v) for k, v in rows.items()}
    return StepData(c["step"], c["pixel"], c["distance_m"], c["error_m"],
                    np.full(c["step"].size, 1 / sigma_mean ** 2), None, np.asarray(distances), z.shape)


def test_joint_fit_separates_fpn_and_cyclic_error():
    rng = np.random.default_rng(8)
    s = SynthSensor(refl_k_m=0.0, fpn_random_m=0.003)
    sigma_mean = 0.002
    data = _pure_steps(s, np.round(np.arange(0.5, 7.01, 0.1), 3), rng, sigma_mean)
    cal = fit_from_steps(data, F_MOD, reflectivity=False)
    fpn = s.fpn_m()
    n_steps = len(data.reference_m)
    # the FPN of a pixel is the mean of n_steps points of noise sigma_mean; allow for the model's share
    err = cal.fpn_m - (fpn - fpn.mean())
    assert np.sqrt(np.mean(err ** 2)) < 1.5 * sigma_mean / np.sqrt(n_steps) + 2e-4
    from rimproc.calib.distance import CYCLIC_VARIANTS
    assert cal.info["selected"] in CYCLIC_VARIANTS
    assert set(cal.info["selection_held_out_rms_m"]) == set(CYCLIC_VARIANTS)


def test_step_slices():
    ref = np.array([1.0, 1.0, 1.0, 1.5, 1.5, 2.0])
    assert step_slices(ref) == [slice(0, 3), slice(3, 5), slice(5, 6)]


@pytest.fixture(scope="module")
def reduced_trackline(tmp_path_factory):
    """A reduced SR-3000-like track line (32x24 px, 0.5-7.4 m every 0.2 m, 4 frames) and a held-out seed."""
    d = tmp_path_factory.mktemp("trackline")
    s = SynthSensor(width=32, height=24)
    steps = np.round(np.arange(0.5, 7.41, 0.2), 3)
    fit = write_trackline(d / "fit.h5", s, steps, 4, seed=1)
    held = write_trackline(d / "held.h5", s, steps, 4, seed=2)
    return s, fit, held, d


def _fit_to_file(path, out):
    from rimproc.calibration import write_calibration_sections
    with open_recording(path) as rec:
        data = aggregate_trackline(rec, rec.read("truth/reference_distance_m"),
                                   ray_z(rec.width, rec.height, rec.sensor.intrinsics, rec.sensor.distortion))
    cal = fit_from_steps(data, F_MOD, kinds=("lut", "harmonic"))
    sec, arrays = cal.to_section()
    write_calibration_sections(out, {"distance": sec}, arrays)
    return cal, data


def _noise_floor(path):
    """Per-step standard error of the mean error and per-pixel standard error of the all-frame mean."""
    with open_recording(path) as rec:
        dist = rec.read("distance").astype(float)
        truth = rec.read("truth/range_m").astype(float)
        ref = rec.read("truth/reference_distance_m")
    e = wrap_residual_m(dist - truth, F_MOD)
    step_se, pix_var = [], np.zeros(truth.shape[1:])
    sl_all = [sl for sl in step_slices(ref) if 0.5 <= ref[sl.start] <= 7.0]
    for sl in sl_all:
        es = e[sl]
        v = np.var(es, axis=0, ddof=1)                       # per-pixel single-frame variance
        step_se.append(np.sqrt(np.mean(v) / es[..., 0].size / es.shape[0] * 1.0))
        pix_var += v * es.shape[0]
    n = sum(sl.stop - sl.start for sl in sl_all)
    return np.asarray(step_se), np.sqrt(np.mean(pix_var / n ** 2))


@pytest.mark.slow
def test_held_out_trackline_scores(reduced_trackline):
    """The independent synthetic sensor (the simulator's own model is tested in test_distance_sensor.py)."""
    s, fit, held, d = reduced_trackline
    cal, _ = _fit_to_file(fit, d / "cal.yaml")
    sc = score_distance(held, d / "cal.yaml")
    step_se, pix_se = _noise_floor(held)
    # the calibration's own estimate is as noisy as the held-out recording: sqrt(2) times the floor
    assert sc["rms_raw_m"] > 0.02                                     # raw is centimetres
    assert sc["rms_corrected_m"] <= 0.002 + 2 * np.sqrt(2) * np.sqrt(np.mean(step_se ** 2))
    assert sc["max_abs_corrected_m"] <= 0.006 + 3 * np.sqrt(2) * step_se.max()
    assert sc["fpn_residual_rms_m"] <= np.hypot(0.002, 1.2 * np.sqrt(2) * pix_se)
    assert len(sc["per_distance"]) == sc["steps"]
    assert all(0.5 <= p[0] <= 7.0 for p in sc["per_distance"])


def test_score_is_none_without_truth_or_distance_section(reduced_trackline, tmp_path):
    from rimproc.calibration import write_calibration_sections
    s, fit, held, d = reduced_trackline
    write_calibration_sections(tmp_path / "w.yaml", {"intrinsics": {"fx": 1.0, "fy": 1.0, "cx": 0.0, "cy": 0.0}})
    assert score_distance(held, tmp_path / "w.yaml") is None


def test_range_edges_flag_both_sides_of_a_jump_and_holes():
    from rimproc.calib.trackline import range_edges
    v, u = np.mgrid[0:8, 0:12]
    r = 3.0 + 0.01 * u + 0.004 * v                       # a tilted plane: no edge
    assert not range_edges(r).any()
    r = r.copy()
    r[:, 6:] += 2.0
    r[2, 2] = np.nan
    e = range_edges(r)
    assert e[:, 5].all() and e[:, 6].all() and not e[:, 8].any()
    assert e[2, 1] and e[2, 3] and e[1, 2] and e[3, 2] and not e[5, 2]


def test_score_command_with_calibration_writes_the_distance_section(reduced_trackline, tmp_path, capsys):
    import json

    from rimproc.cli import main
    s, fit, held, d = reduced_trackline
    _fit_to_file(fit, tmp_path / "cal.yaml")
    out = tmp_path / "scores.json"
    assert main(["score", str(held), "--calibration", str(tmp_path / "cal.yaml"), "-o", str(out)]) == 0
    scores = json.loads(out.read_text())
    assert scores["distance"] == json.loads(json.dumps(score_distance(held, tmp_path / "cal.yaml")))
    assert "warmup" not in scores and "geometry" not in scores
    # a calibration with nothing that applies to this recording is refused in one line
    from rimproc.calibration import write_calibration_sections
    write_calibration_sections(tmp_path / "g.yaml", {"intrinsics": {"fx": 1.0, "fy": 1.0, "cx": 0.0, "cy": 0.0}})
    capsys.readouterr()
    assert main(["score", str(held), "--calibration", str(tmp_path / "g.yaml"), "-o", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nothing to score" in err[0]
