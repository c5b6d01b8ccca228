"""Distance and warm-up calibration against the simulator's sensor model (simbench.sensor), held-out seeds.

Reduced versions of issue 5's acceptance (fast); the full-size SR-3000 run is
``slow``. Tolerances: the issue's targets plus the noise floor of the data,
measured from the recordings themselves (standard error of the step means and
of the per-pixel means).
"""

import numpy as np
import pytest

from rimproc.calib.distance import wrap_residual_m
from rimproc.calib.trackline import read_frames, step_slices
from rimproc.calibration import read_calibration
from rimproc.cli import build_parser, run_cli
from rimproc.io import open_recording
from rimproc.score.distance import score_distance
from rimproc.score.warmup import score_warmup
from tests.support.sensor_recordings import reduced, write_plane_recording

sensor_mod = pytest.importorskip("simbench.sensor")
COMMANDS = {"calibrate": ("rimproc.commands.calibrate", "calibrate"),
            "correct": ("rimproc.commands.correct", "correct")}


def _cli(argv):
    return run_cli(argv, build_parser(COMMANDS))


def noise_floor(path, lo=0.5, hi=7.0):
    """(standard errors of the step means [S], standard error of the per-pixel all-frame mean) [m]."""
    with open_recording(path) as rec:
        ref = rec.read("truth/reference_distance_m")
        se, pix_var, n = [], 0.0, 0
        for sl in step_slices(ref):
            if not lo <= ref[sl.start] <= hi:
                continue
            dist, _, _ = read_frames(rec, sl.start, sl.stop)
            truth = rec.read("truth/range_m", sl)
            e = wrap_residual_m(dist - truth, rec.sensor.modulation_hz)
            e = np.where(np.all(np.isfinite(e), axis=0), e, np.nan)     # pixels valid in every frame
            v = np.var(e, axis=0, ddof=1)
            k = np.isfinite(v)
            if not k.any():
                continue
            se.append(np.sqrt(np.mean(v[k]) / k.sum() / e.shape[0]))
            pix_var = pix_var + np.where(k, v, 0) * e.shape[0]
            n += e.shape[0]
    return np.asarray(se), float(np.sqrt(np.mean(pix_var / n ** 2)))


@pytest.fixture(scope="module")
def sr3000_small(tmp_path_factory):
    d = tmp_path_factory.mktemp("sr3000")
    s = reduced(sensor_mod.SR3000, 4)
    steps = np.round(np.arange(0.5, 7.41, 0.2), 3)
    fit = write_plane_recording(d / "fit.h5", s, steps, 4, 1, 3600.0, 0.1, "trackline")
    held = write_plane_recording(d / "held.h5", s, steps, 4, 2, 3600.0, 0.1, "trackline")
    wall = write_plane_recording(d / "wall.h5", s, [2.463], 30, 3, 3600.0, 0.1, "wall", split=False)
    cal, cal_wall = d / "cal.yaml", d / "cal_wall.yaml"
    # the unit's true camera, as a perfect geometric calibration would give it: the plate's per-pixel
    # ranges are d / z of the true rays (processing never reads the recordings' truth)
    from rimproc.calibration import write_calibration_sections
    for c in (cal, cal_wall):
        write_calibration_sections(c, {"image_size": [s.width, s.height], "intrinsics": s.intrinsics.as_dict(),
                                       "distortion": s.distortion.as_dict()})
    assert _cli(["calibrate", "distance", str(fit), "-o", str(cal), "--quiet",
                 "--models", "lut,bspline-0.25m,harmonic"]) == 0
    assert _cli(["calibrate", "distance", str(fit), "--wall", str(wall), "-o", str(cal_wall), "--quiet",
                 "--models", "harmonic,bspline-0.25m"]) == 0
    return s, d, fit, held, wall, cal, cal_wall


def test_sr3000_reduced_trackline_held_out(sr3000_small):
    s, d, fit, held, wall, cal, cal_wall = sr3000_small
    sc = score_distance(held, cal)
    se, pix_se = noise_floor(held)
    # fit and held-out recordings carry the same noise: the residual floor is sqrt(2) of the held-out one
    assert sc["rms_raw_m"] > 0.02
    assert sc["rms_corrected_m"] <= 0.002 + 2 * np.sqrt(2) * np.sqrt(np.mean(se ** 2))
    assert sc["max_abs_corrected_m"] <= 0.006 + 3 * np.sqrt(2) * se.max()
    assert sc["fpn_residual_rms_m"] <= np.hypot(0.002, 1.2 * np.sqrt(2) * pix_se)


def test_sr3000_reduced_wall_fpn_and_no_added_noise(sr3000_small, tmp_path):
    s, d, fit, held, wall, cal, cal_wall = sr3000_small
    sc = score_distance(held, cal_wall)
    se, pix_se = noise_floor(held)
    assert read_calibration(cal_wall).section("distance")["fpn"]["source"] == "wall"
    assert sc["rms_corrected_m"] <= 0.002 + 2 * np.sqrt(2) * np.sqrt(np.mean(se ** 2))
    assert sc["fpn_residual_rms_m"] <= np.hypot(0.002, 1.2 * np.sqrt(2) * pix_se)
    # a held-out wall (another seed) corrected by the command: its single-frame precision equals the raw one
    # times |1 - g'(D)| (undoing the cyclic distortion rescales the noise; nothing is added)
    wall2 = write_plane_recording(tmp_path / "wall2.h5", s, [2.463], 30, 6, 3600.0, 0.1, "wall", split=False)
    out = tmp_path / "wall2_corr.h5"
    assert _cli(["correct", str(wall2), "--calibration", str(cal_wall), "-o", str(out), "--quiet"]) == 0
    sw = score_distance(wall2, cal_wall)
    _, wall_se = noise_floor(wall2, 2.4, 2.5)
    assert sw["fpn_residual_rms_m"] <= np.hypot(0.002, 1.2 * np.sqrt(2) * wall_se)   # one reflectance: FPN holds
    assert sw["precision_m"] == pytest.approx(sw["precision_raw_m"] * sw["precision_ratio_expected"], rel=0.05)
    with open_recording(out) as rec:
        corr = rec.read("distance")
    with open_recording(wall2) as rec:
        raw, _, _ = read_frames(rec, 0, rec.num_frames)
    every = np.all(np.isfinite(raw), axis=0)
    ratio = np.median(np.std(corr[:, every], axis=0, ddof=1) / np.std(raw[:, every], axis=0, ddof=1))
    assert ratio == pytest.approx(sw["precision_ratio_expected"], rel=0.05)


def test_sr3000_reduced_warmup(tmp_path):
    s = reduced(sensor_mod.SR3000, 4)
    fit = write_plane_recording(tmp_path / "w1.h5", s, [2.463], 181, 4, 0.0, 10.0, "warmup", split=False)
    held = write_plane_recording(tmp_path / "w2.h5", s, [2.463], 181, 5, 0.0, 10.0, "warmup", split=False)
    cal = tmp_path / "cal.yaml"
    assert _cli(["calibrate", "warmup", str(fit), "-o", str(cal), "--quiet"]) == 0
    sc = score_warmup(held, cal)
    true = sensor_mod.SR3000.warmup_time_constant_s * np.log(sensor_mod.SR3000.warmup_offset_m / 0.002)
    assert sc["stable_after_s_true"] == pytest.approx(true, rel=0.005)
    assert abs(sc["stable_after_s_est"] - sc["stable_after_s_true"]) <= 0.10 * sc["stable_after_s_true"]
    assert sc["drift_residual_rms_m"] <= 0.002


@pytest.mark.slow
def test_sr3000_full_size_acceptance(tmp_path):
    """Issue 5 at full size: 176x144, 0.5-7.4 m every 0.1 m, 20 frames a step, held-out seed; wall; warm-up."""
    s = sensor_mod.SR3000
    steps = np.round(np.arange(0.5, 7.41, 0.1), 3)
    fit = write_plane_recording(tmp_path / "fit.h5", s, steps, 20, 1, 3600.0, 0.1, "trackline")
    held = write_plane_recording(tmp_path / "held.h5", s, steps, 20, 2, 3600.0, 0.1, "trackline")
    cal = tmp_path / "cal.yaml"
    assert _cli(["calibrate", "distance", str(fit), "-o", str(cal), "--quiet"]) == 0
    sc = score_distance(held, cal)
    assert sc["rms_corrected_m"] <= 0.002
    assert sc["max_abs_corrected_m"] <= 0.006
    assert sc["fpn_residual_rms_m"] <= 0.002
    w1 = write_plane_recording(tmp_path / "w1.h5", s, [2.463], 181, 4, 0.0, 10.0, "warmup", split=False)
    w2 = write_plane_recording(tmp_path / "w2.h5", s, [2.463], 181, 5, 0.0, 10.0, "warmup", split=False)
    assert _cli(["calibrate", "warmup", str(w1), "-o", str(cal), "--quiet"]) == 0
    sw = score_warmup(w2, cal)
    assert abs(sw["stable_after_s_est"] - sw["stable_after_s_true"]) <= 0.10 * sw["stable_after_s_true"]
    assert sw["drift_residual_rms_m"] <= 0.002
