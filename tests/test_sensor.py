"""Sensor model: ideal sampling, phase wrap, cyclic error, FPN, warm-up, amplitude offset,
saturation, mixed pixels, determinism, truth -- each against an independent prediction."""

from __future__ import annotations

import numpy as np
import pytest

from rimproc.decode import decode, decode_reference
from simbench.sensor import (EFFECTS, PRESETS, SR2, SR3000, PixelSamples, amplitude_offset_m, cyclic_error_m,
                             decode_params, expected_distance_sigma_m, fpn_map_m, point_source_electrons,
                             sensor_truth, simulate_taps, simulate_taps_batch, tap_means, wall_samples,
                             warmup_intensity_factor, warmup_offset_m, warmup_stable_after_s)
from simbench.sensor_model import electrons_to_dn

WARM = np.inf


def assert_phase_close(a_m, b_m, period_m, atol_m):
    """Distances equal modulo the unambiguous range (insensitive to the wrap)."""
    d = (np.asarray(a_m) - np.asarray(b_m) + period_m / 2) % period_m - period_m / 2
    assert np.nanmax(np.abs(d)) < atol_m, f"max |difference| {np.nanmax(np.abs(d)):.3g} m >= {atol_m} m"


def ramp_samples(sensor, d_min, d_max, reflectance=1.0):
    """Every pixel a different true distance (one flat-on sample each)."""
    r = np.linspace(d_min, d_max, sensor.height * sensor.width).reshape(sensor.height, sensor.width, 1)
    return PixelSamples(r.astype(np.float64), np.broadcast_to(np.asarray(reflectance, float).reshape(
        np.shape(reflectance) + (1,) * (3 - np.ndim(reflectance))), r.shape).copy(), np.ones_like(r))


def constant_signal(sensor, samples, target_offset_dn=30000.0):
    """Reflectance scaled so that every pixel has the same offset B (black-box: one probe run).

    The probe has reflectance ~ r^2 (no pixel near the ADC's top), then each pixel is rescaled."""
    r = np.where(np.isfinite(samples.range_m), samples.range_m, 0.0)
    probe = PixelSamples(samples.range_m, samples.reflectance * (r / r.max()) ** 2, samples.cos_incidence)
    taps = simulate_taps(probe, WARM, sensor, np.random.default_rng(0))
    b = decode_reference(taps, decode_params(sensor)).offset
    rho = target_offset_dn / b[..., None] * probe.reflectance
    return PixelSamples(samples.range_m, rho, samples.cos_incidence)


def rounding_bound_m(amplitude_dn, sensor):
    """Largest distance error from rounding the taps to whole ADC steps: I and Q are each off
    by at most one step, so |delta phi| <= sqrt(2) * step / (2 A) [rad]."""
    return np.sqrt(2.0) * sensor.quantisation_step_dn / (2.0 * np.asarray(amplitude_dn)) / sensor.phase_per_m


def decoded_distance(taps, sensor):
    return decode(taps, decode_params(sensor)).distance_m


@pytest.mark.parametrize("sensor", [SR2, SR3000], ids=["SR2", "SR3000"])
def test_ideal_sampling_recovers_distance_within_0p1_mm(sensor):
    ideal = sensor.with_effects_off()
    s = constant_signal(ideal, ramp_samples(ideal, 0.2, 7.4))
    d = decoded_distance(simulate_taps(s, WARM, ideal, np.random.default_rng(1)), ideal)
    assert np.all(np.isfinite(d))
    np.testing.assert_allclose(d, s.range_m[..., 0], atol=1e-4, rtol=0)


@pytest.mark.parametrize("sensor", [SR2, SR3000], ids=["SR2", "SR3000"])
def test_distances_wrap_beyond_the_unambiguous_range(sensor):
    ideal = sensor.with_effects_off()
    u = ideal.unambiguous_range_m
    assert abs(u - 7.4948) < 1e-3
    s = constant_signal(ideal, ramp_samples(ideal, u + 0.05, 2 * u - 0.1))
    d = decoded_distance(simulate_taps(s, WARM, ideal, np.random.default_rng(1)), ideal)
    np.testing.assert_allclose(d, s.range_m[..., 0] - u, atol=1e-4, rtol=0)


@pytest.mark.parametrize("sensor", [SR2, SR3000], ids=["SR2", "SR3000"])
def test_cyclic_error_emerges_from_harmonics_as_predicted(sensor):
    model = sensor.with_effects_off().replace(cyclic=True)
    u = model.unambiguous_range_m
    s = constant_signal(model, ramp_samples(model, 0.01, u + 0.01))
    true = s.range_m[..., 0]
    d = decoded_distance(simulate_taps(s, WARM, model, np.random.default_rng(1)), model)
    bias = (d - true + u / 2) % u - u / 2
    assert_phase_close(d, true + cyclic_error_m(true, model), u, 1e-4)
    amplitude = 0.5 * (bias.max() - bias.min())
    assert 0.05 <= amplitude <= 0.07, amplitude          # seed Fig. 4: ~6 cm
    # period = a quarter of the unambiguous range: the bias over one range is 4 cycles
    spectrum = np.abs(np.fft.rfft(bias.ravel() - bias.mean()))
    assert np.argmax(spectrum) == 4
    np.testing.assert_allclose(cyclic_error_m(true + u / 4, model), cyclic_error_m(true, model), atol=1e-9)


def test_pure_cosine_and_even_harmonics_give_no_cyclic_error():
    for harmonics in [(), ((2, 0.1, 0.3), (4, 0.05, -1.0))]:
        model = SR3000.with_effects_off().replace(cyclic=True, harmonics=harmonics)
        s = constant_signal(model, ramp_samples(model, 0.2, 7.4))
        d = decoded_distance(simulate_taps(s, WARM, model, np.random.default_rng(1)), model)
        np.testing.assert_allclose(d, s.range_m[..., 0], atol=1e-4, rtol=0)


def test_harmonics_3_and_5_partly_cancel():
    """PHYSICS.md: a3 = 0.05 alone gives ~1.19 m * a3; with a5 = 0.02 of the same sign ~3.6 cm."""
    d = np.linspace(0, 7.49, 3001)
    one = SR3000.replace(harmonics=((3, 0.05, 0.0),))
    two = SR3000.replace(harmonics=((3, 0.05, 0.0), (5, 0.02, 0.0)))
    amp = lambda m: 0.5 * np.ptp(cyclic_error_m(d, m))  # noqa: E731
    assert abs(amp(one) - 0.05 * one.wavelength_mod_m / (4 * np.pi)) < 1e-3
    assert abs(amp(two) - 0.036) < 1e-3


@pytest.mark.parametrize("sensor", [SR3000, SR2], ids=["SR3000", "SR2"])
def test_kernel_matches_numpy_reference_chain(sensor):
    """Noise-free taps of the compiled kernel = the numpy reference of the chain, within one ADC step."""
    rng = np.random.default_rng(5)
    plain = sensor.replace(shot_noise=False, read_noise=False)
    even = plain.replace(harmonics=((2, 0.04, 0.3), (3, 0.05, -0.2), (4, 0.02, 1.0)))   # no tap symmetry
    for model, k in ((plain, 1), (plain, 2), (even, 1), (even, 3)):
        s = wall_samples(model, 2.0, 0.6, subsamples=k, ambient_w_m2=0.3)
        s.range_m = s.range_m * rng.uniform(0.5, 2.5, s.range_m.shape).astype(np.float32)
        s.emitter_e = rng.uniform(0, 2000, (model.height, model.width))
        for t in (0.0, 200.0, WARM):
            taps = simulate_taps(s, t, model, rng)
            mean, removed = tap_means(s, t, model)
            ref = electrons_to_dn(mean - removed[None], model)
            assert np.abs(taps.astype(int) - ref.astype(int)).max() <= model.quantisation_step_dn


def test_mixed_pixel_sums_complex_returns():
    ideal = SR3000.with_effects_off()
    h, w = ideal.height, ideal.width
    d1, d2 = 2.0, 3.1
    r = np.empty((h, w, 4))
    r[..., :2], r[..., 2:] = d1, d2
    frac = np.linspace(0.0, 1.0, h * w).reshape(h, w)       # weight of the far surface
    rho = np.empty_like(r)
    rho[..., :2] = 0.5 * (1 - frac[..., None]) * d1 ** 2
    rho[..., 2:] = 0.5 * frac[..., None] * d2 ** 2
    s = PixelSamples(r, rho, np.ones_like(r))
    dec = decode(simulate_taps(s, WARM, ideal, np.random.default_rng(0)), decode_params(ideal))
    d = dec.distance_m
    k = ideal.phase_per_m
    z = (1 - frac) * np.exp(1j * k * d1) + frac * np.exp(1j * k * d2)
    expect = np.angle(z) % (2 * np.pi) / k
    valid = np.abs(z) > 0.05
    err = np.abs(d - expect)
    assert np.all(err[valid] <= rounding_bound_m(dec.amplitude[valid], ideal) + 1e-5)
    assert np.all((d[valid] >= d1 - 1e-4) & (d[valid] <= d2 + 1e-4))


@pytest.mark.parametrize("sensor", [SR2, SR3000], ids=["SR2", "SR3000"])
def test_warmup_drift_reproduces_the_preset_curve(sensor):
    model = sensor.with_effects_off().replace(warmup=True)
    s = wall_samples(model, 1.8, 0.8)
    cy, cx = model.height // 2, model.width // 2
    times = np.arange(0.0, 3600.0 + 1, 15.0)
    taps = simulate_taps_batch([s] * len(times), times, model, np.random.default_rng(0))
    dec = decode(taps, decode_params(model))
    warm = decode(simulate_taps(s, WARM, model, np.random.default_rng(0)), decode_params(model))
    offset = dec.distance_m[:, cy, cx] - warm.distance_m[cy, cx]
    np.testing.assert_allclose(offset, warmup_offset_m(times, model), atol=2e-4)
    intensity = dec.offset[:, cy, cx] / warm.offset[cy, cx]
    np.testing.assert_allclose(intensity, warmup_intensity_factor(times, model), atol=2e-3)
    truth = sensor_truth(model)[1]["drift_m"]
    np.testing.assert_allclose(truth[:, 1], warmup_offset_m(truth[:, 0], model))


def test_presets_show_the_seed_sr2_vs_sr3000_warmup_difference():
    """Seed Fig. 3: SR-2 12-20 min to stability over ~10 cm, SR-3000 ~6 min over ~5 cm."""
    result = {}
    for sensor in (SR2, SR3000):
        model = sensor.with_effects_off().replace(warmup=True)
        s = wall_samples(model, 1.8, 0.8)
        cy, cx = model.height // 2, model.width // 2
        times = np.arange(0.0, 3600.0, 10.0)
        d = decode(simulate_taps_batch([s] * len(times), times, model, np.random.default_rng(0)),
                   decode_params(model)).distance_m[:, cy, cx]
        drift = d - d[-1]
        unstable = np.nonzero(np.abs(drift) >= model.warmup_stability_m)[0]
        stable_after_s = times[unstable[-1] + 1] if unstable.size else 0.0
        result[sensor.name] = (stable_after_s, np.ptp(drift))
        assert abs(stable_after_s - warmup_stable_after_s(model)) <= 20.0
    (t2, r2), (t3, r3) = result["SR-2"], result["SR-3000"]
    assert 12 * 60 <= t2 <= 20 * 60 and 0.08 <= r2 <= 0.12
    assert 5 * 60 <= t3 <= 7 * 60 and 0.04 <= r3 <= 0.06


def test_amplitude_offset_makes_dark_surfaces_read_long_as_modelled():
    model = SR3000.with_effects_off().replace(amplitude_offset=True)
    dp = decode_params(model)
    out = {}
    for rho in (0.1, 0.8):
        dec = decode(simulate_taps(wall_samples(model, 2.0, rho), WARM, model, np.random.default_rng(0)), dp)
        out[rho] = dec
    ideal = decode(simulate_taps(wall_samples(model, 2.0, 0.8), WARM, model.with_effects_off(),
                                 np.random.default_rng(0)), dp)
    amp_e = {rho: d.amplitude * model.adc_gain_e_per_dn for rho, d in out.items()}   # cyclic off: |I+iQ|/2 = A
    for rho, dec in out.items():
        err = np.abs(dec.distance_m - ideal.distance_m - amplitude_offset_m(amp_e[rho], model))
        assert np.all(err <= rounding_bound_m(dec.amplitude, model) + rounding_bound_m(ideal.amplitude, model))
    assert np.all(out[0.1].distance_m > out[0.8].distance_m + 0.01)


def test_fpn_truth_map_shape_and_sr2_spread():
    fpn = fpn_map_m(SR2)
    assert fpn.shape == (124, 160)
    assert 0.25 <= np.ptp(fpn) <= 0.35                    # seed Fig. 4 right: ~30 cm towards the edges
    h, w = fpn.shape
    centre = fpn[h // 2 - 5:h // 2 + 5, w // 2 - 5:w // 2 + 5].mean()
    corners = np.mean([fpn[:8, :8].mean(), fpn[:8, -8:].mean(), fpn[-8:, :8].mean(), fpn[-8:, -8:].mean()])
    assert corners - centre > 0.2
    np.testing.assert_array_equal(fpn, fpn_map_m(SR2))    # a property of the unit, not of a run
    assert not np.array_equal(fpn, fpn_map_m(SR2.replace(device_seed=7)))
    assert np.ptp(fpn_map_m(SR3000)) < np.ptp(fpn)
    assert np.all(fpn_map_m(SR2.replace(fpn=False)) == 0)


def test_fpn_map_recovered_from_wall_average_within_noise():
    """Frame-averaged wall distance minus truth equals the FPN truth within sigma / sqrt(N)."""
    for cyclic in (False, True):
        model = SR2.replace(amplitude_offset=False, warmup=False, cyclic=cyclic)
        s = wall_samples(model, 2.453, 0.8)
        n = 100
        d = decode(simulate_taps_batch([s] * n, np.full(n, WARM), model, np.random.default_rng(42)),
                   decode_params(model)).distance_m
        true = s.range_m[..., 0].astype(float)
        fpn = sensor_truth(model)[1]["fpn_m"].astype(float)
        predicted = true + fpn + cyclic_error_m(true + fpn, model)
        z = (d.mean(axis=0) - predicted) / (expected_distance_sigma_m(s, model) / np.sqrt(n))
        assert abs(np.mean(z)) < 0.1 and 0.85 < np.std(z) < 1.15, (np.mean(z), np.std(z))
        assert np.max(np.abs(z)) < 5.5


def test_saturation_is_masked_by_decode():
    s_near = wall_samples(SR3000, 0.35, 0.9)
    taps = simulate_taps(s_near, WARM, SR3000, np.random.default_rng(0))
    dec = decode(taps, decode_params(SR3000))
    centre = (slice(60, 84), slice(76, 100))
    assert np.all(taps[(slice(None),) + centre].max(axis=0) == 65535)
    assert np.all(dec.saturated[centre]) and not np.any(dec.valid[centre])
    assert np.all(np.isnan(dec.distance_m[centre]))
    far = decode(simulate_taps(wall_samples(SR3000, 2.463, 0.8), WARM, SR3000, np.random.default_rng(0)),
                 decode_params(SR3000))
    assert not far.saturated.any() and far.valid.all()
    assert np.isnan(expected_distance_sigma_m(s_near, SR3000)[centre]).all()


def test_background_suppression_keeps_the_sr3000_out_of_saturation():
    s = wall_samples(SR3000, 2.463, 0.8, ambient_w_m2=2.0)
    with_sbi = decode(simulate_taps(s, WARM, SR3000, np.random.default_rng(0)), decode_params(SR3000))
    without = SR3000.replace(background_suppression=0.0)
    no_sbi = decode(simulate_taps(s, WARM, without, np.random.default_rng(0)), decode_params(without))
    assert with_sbi.valid.mean() > 0.99 and no_sbi.saturated.mean() > 0.5
    # its shot noise stays: ambient light still costs precision
    dark = wall_samples(SR3000, 2.463, 0.8)
    assert np.all(expected_distance_sigma_m(s, SR3000) > 1.2 * expected_distance_sigma_m(dark, SR3000))


def test_emitter_electrons_raise_the_offset_only():
    ideal = SR2.with_effects_off()
    s = wall_samples(ideal, 2.0, 0.8)
    dp = decode_params(ideal)
    base = decode(simulate_taps(s, WARM, ideal, np.random.default_rng(0)), dp)
    s.emitter_e = np.full((ideal.height, ideal.width), 40000.0)
    lit = decode(simulate_taps(s, WARM, ideal, np.random.default_rng(0)), dp)
    err = np.abs(lit.distance_m - base.distance_m)
    assert np.all(err <= rounding_bound_m(lit.amplitude, ideal) + rounding_bound_m(base.amplitude, ideal))
    np.testing.assert_allclose(lit.offset - base.offset, 40000.0 / ideal.adc_gain_e_per_dn, atol=0.6)
    e = point_source_electrons(np.array([1e-3, 1e-3]), np.array([1.0, 2.0]), SR2)
    assert e[0] / e[1] == pytest.approx(4.0)


def test_same_seed_same_bytes_and_batch_equals_sequence():
    s = wall_samples(SR3000, 2.463, 0.8, ambient_w_m2=0.1)
    a = simulate_taps_batch([s] * 3, [0.0, 1.0, 2.0], SR3000, np.random.default_rng(123))
    b = simulate_taps_batch([s] * 3, [0.0, 1.0, 2.0], SR3000, np.random.default_rng(123))
    assert a.dtype == np.uint16 and a.shape == (3, 4, 144, 176)
    assert a.tobytes() == b.tobytes()
    rng = np.random.default_rng(123)
    seq = np.stack([simulate_taps(s, t, SR3000, rng) for t in (0.0, 1.0, 2.0)])
    assert seq.tobytes() == a.tobytes()
    c = simulate_taps_batch([s] * 3, [0.0, 1.0, 2.0], SR3000, np.random.default_rng(124))
    assert c.tobytes() != a.tobytes()
    stacked = PixelSamples(np.stack([s.range_m] * 3), np.stack([s.reflectance] * 3),
                           np.stack([s.cos_incidence] * 3), 0.1)
    assert simulate_taps_batch(stacked, [0.0, 1.0, 2.0], SR3000,
                               np.random.default_rng(123)).tobytes() == a.tobytes()
    # the fixed pattern does not depend on the scene's generator
    m = SR3000.replace(shot_noise=False, read_noise=False)
    assert (simulate_taps(s, 5.0, m, np.random.default_rng(1)).tobytes()
            == simulate_taps(s, 5.0, m, np.random.default_rng(2)).tobytes())


def test_low_counts_get_exact_poisson_statistics():
    """Tap means of a few electrons: mean and variance of a Poisson law (1 e-/DN, no read noise)."""
    model = SR3000.with_effects_off().replace(shot_noise=True, full_well_e=65535.0, adc_bits=16)
    s = wall_samples(model, 2.0, 0.8)
    mean_e = tap_means(s, WARM, model)[0]
    s.reflectance = s.reflectance * (6.0 / mean_e.mean(axis=0))[..., None]     # ~6 e- a tap
    mean_e = tap_means(s, WARM, model)[0]
    taps = simulate_taps_batch([s] * 40, np.full(40, WARM), model, np.random.default_rng(3)).astype(float)
    x, mu = taps[:, 0].ravel(), np.broadcast_to(mean_e[0], taps[:, 0].shape).ravel()
    n = x.size
    assert abs(x.mean() - mu.mean()) < 5 * np.sqrt(mu.mean() / n)
    resid_var = np.mean((x - mu) ** 2)
    assert abs(resid_var / mu.mean() - 1) < 5 * np.sqrt(2.0 / n) + 0.01 + 1 / 12 / mu.mean()


def test_switches_and_replace():
    off = SR3000.with_effects_off()
    assert not any(getattr(off, k) for k in EFFECTS) and all(getattr(SR3000, k) for k in EFFECTS)
    assert off.replace(fpn=True).fpn and off.replace(fpn=True).width == 176
    assert set(PRESETS) == {"SR2", "SR3000"}
    assert (SR2.width, SR2.height, SR3000.width, SR3000.height) == (160, 124, 176, 144)
    info = SR3000.sensor_info(frame_rate_hz=25.0)
    assert info.frame_rate_hz == 25.0 and info.wavelength_m == pytest.approx(SR3000.wavelength_mod_m)
    assert info.intrinsics == SR3000.nominal_intrinsics and info.distortion.is_zero
    with pytest.raises(ValueError):
        simulate_taps(PixelSamples(np.ones((10, 10, 1)), np.ones((10, 10, 1)), np.ones((10, 10, 1))),
                      WARM, SR3000, np.random.default_rng(0))


def test_sensor_truth_contents_and_recording_round_trip(tmp_path):
    from rimproc.io import RecordingWriter, open_recording

    attrs, data = sensor_truth(SR2)
    for k in ("fx", "fy", "cx", "cy", "skew", "k1", "k2", "p1", "p2", "k3"):
        assert k in attrs
    assert attrs["fx"] == SR2.intrinsics.fx and attrs["k1"] == SR2.distortion.k1
    assert attrs["warmup_stable_after_s"] == pytest.approx(warmup_stable_after_s(SR2))
    assert data["fpn_m"].shape == (124, 160) and data["prnu"].shape == (124, 160)
    np.testing.assert_allclose(data["fpn_m"], fpn_map_m(SR2), atol=1e-6)
    c = data["cyclic_error_m"]
    assert c.shape[1] == 2 and np.allclose(c[:, 1], cyclic_error_m(c[:, 0], SR2))
    s = wall_samples(SR2, 2.453, 0.8)
    taps = simulate_taps(s, 10.0, SR2, np.random.default_rng(0))
    with RecordingWriter(tmp_path / "w.h5", SR2.sensor_info(), attrs={"seed": 0}) as w:
        w.append(time_s=[10.0], frames={"raw": taps[None], "truth/range_m": s.range_m[None, ..., 0]})
        for name, arr in data.items():
            w.write(f"truth/sensor/{name}", arr)
        w.set_attrs("truth/sensor", attrs)
    with open_recording(tmp_path / "w.h5") as rec:
        assert rec.raw.shape == (1, 4, 124, 160)
        np.testing.assert_array_equal(rec.raw[0], taps)
        assert rec.truth["sensor"].attrs["k2"] == SR2.distortion.k2
        np.testing.assert_array_equal(rec.truth["sensor/fpn_m"][()], data["fpn_m"])


def test_prnu_and_vignetting_scale_the_signal_as_in_the_truth():
    """Offset B of an ideal wall with PRNU (or vignetting) on, over the same with it off = the truth map."""
    base = SR3000.with_effects_off()
    s = wall_samples(base, 2.0, 0.8)
    dp = decode_params(base)
    off = decode(simulate_taps(s, WARM, base, np.random.default_rng(0)), dp).offset
    for switch in ("prnu", "vignetting"):
        model = base.replace(**{switch: True})
        on = decode(simulate_taps(s, WARM, model, np.random.default_rng(0)), dp).offset
        ratio = on / off
        if switch == "prnu":
            expect = sensor_truth(model)[1]["prnu"]
            assert abs(np.std(expect) - SR3000.prnu_sigma) < 0.1 * SR3000.prnu_sigma
        else:
            cz = s.cos_incidence[..., 0].astype(float)            # cos of the field angle (wall face-on)
            expect = cz ** SR3000.vignetting_cos_power
        np.testing.assert_allclose(ratio, expect, atol=2.0 / off.min())
    rel = sensor_truth(SR3000)[1]["relative_illumination"]
    assert rel.max() <= 1.1 and rel[0, 0] < 0.5 * rel[72, 88]


def test_taps_at_four_instants_give_motion_artefacts():
    """Tap i from the scene at instant i; a static scene gives the single-instant bytes."""
    s = wall_samples(SR3000, 2.463, 0.8, ambient_w_m2=0.1)
    one = simulate_taps(s, WARM, SR3000, np.random.default_rng(9))
    four = simulate_taps([s] * 4, WARM, SR3000, np.random.default_rng(9))
    assert one.tobytes() == four.tobytes()
    model = SR3000.replace(shot_noise=False, read_noise=False)
    moving = [wall_samples(model, 2.0 + 0.05 * i, 0.8) for i in range(4)]
    taps = simulate_taps(moving, WARM, model, np.random.default_rng(0))
    means = [tap_means(m, WARM, model) for m in moving]                 # (mean [4,H,W], removed [H,W]) each
    ref = np.stack([electrons_to_dn(mean[i] - removed, model) for i, (mean, removed) in enumerate(means)])
    assert np.abs(taps.astype(int) - ref.astype(int)).max() <= model.quantisation_step_dn
    d_moving = decode(taps, decode_params(model)).distance_m
    d_static = [decode(simulate_taps(m, WARM, model, np.random.default_rng(0)), decode_params(model)).distance_m
                for m in moving]
    assert np.nanmax(np.abs(d_moving - d_static[0])) > 0.02      # the motion shows in the decoded distance


def test_module_examples_run():
    import doctest

    import simbench.sensor

    result = doctest.testmod(simbench.sensor, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
