"""Per-pixel flags: the bits against analytic taps and the sensor model's noise; format version 2 and 1."""

import json

import h5py
import numpy as np
import pytest

from rimproc.cli import main
from rimproc.decode import DecodeParams, decode
from rimproc.flags import (FLAG_BITS, INVALID, LOW_AMPLITUDE, NEAR_WRAP, SATURATED, TAP_INCONSISTENT, FlagParams,
                           NoiseModel, pixel_flags, skip_flagged)
from rimproc.io import open_recording
from tests.support.helpers import small_sensor

NOISE = NoiseModel(gain_e_per_dn=4.5, read_noise_e=60.0, quantisation_step_dn=4.0)


def _taps(offset, amplitude, phase):
    """Noise-free taps c_i = B + A cos(phi + i pi/2) [DN] (DESIGN tap model), uint16 [4, ...]."""
    i = np.arange(4).reshape((4,) + (1,) * np.ndim(phase))
    c = np.asarray(offset) + np.asarray(amplitude) * np.cos(np.asarray(phase) + i * np.pi / 2)
    return np.clip(np.rint(c), 0, 65535).astype(np.uint16)


def _flags(taps, noise=NOISE, params=FlagParams()):
    return pixel_flags(taps, decode(taps, DecodeParams()), noise, params)


def test_consistent_taps_are_not_flagged_and_a_changed_offset_is_beyond_its_noise():
    # taps (0, 2) see offset B1, taps (1, 3) B2: residual 2 (B1 - B2), threshold z sqrt(sum v_i)
    b1 = np.full((1, 9), 10000.0)
    delta = np.linspace(0.0, 800.0, 9)[None]
    ph = np.full((1, 9), 1.0)
    first, second = _taps(b1, 4000.0, ph), _taps(b1 + delta, 4000.0, ph)
    taps = np.stack([first[0], second[1], first[2], second[3]])
    f = _flags(taps)
    c = taps.astype(float)
    sigma = np.sqrt(NOISE.tap_variance_dn2(c).sum(axis=0))
    want = np.abs((c[0] + c[2]) - (c[1] + c[3])) > FlagParams().tap_z * sigma
    assert want[0, 0] == False and want[0, -1] == True      # noqa: E712  (the sweep crosses the threshold)
    np.testing.assert_array_equal((f & TAP_INCONSISTENT) != 0, want)
    assert not np.any(f & (SATURATED | LOW_AMPLITUDE | INVALID))


def test_flat_wall_false_flag_rate_is_the_nominal_level():
    """SR-3000 wall at the seed's 2.463 m through the full sensor model: the test's level holds."""
    from simbench.sensor import SR3000, decode_params, noise_model, simulate_taps, wall_samples

    wall = wall_samples(SR3000, 2.463, reflectance=0.6)
    rng = np.random.default_rng(2463)
    taps = np.stack([simulate_taps(wall, np.inf, SR3000, rng) for _ in range(12)])
    dec = decode(taps, decode_params(SR3000))
    n = taps.shape[0] * taps.shape[2] * taps.shape[3]
    for alpha in (1e-2, 1e-3):
        f = pixel_flags(taps, dec, noise_model(SR3000), FlagParams(tap_alpha=alpha))
        rate = np.count_nonzero(f & TAP_INCONSISTENT) / n
        binomial_sd = np.sqrt(alpha * (1 - alpha) / n)
        assert abs(rate - alpha) < 4 * binomial_sd + 0.02 * alpha, (alpha, rate)


def test_saturated_bit_is_exactly_the_pixels_with_a_tap_at_the_top_code():
    rng = np.random.default_rng(7)
    taps = rng.integers(20000, 60000, size=(3, 4, 16, 16), dtype=np.uint16)
    hit = rng.random((3, 4, 16, 16)) < 0.03
    taps[hit] = 65535
    f = _flags(taps)
    sat = np.any(taps == 65535, axis=1)
    assert sat.any()
    np.testing.assert_array_equal((f & SATURATED) != 0, sat)
    assert np.all(f[sat] & INVALID)


def test_low_amplitude_is_noise_level_signal():
    rng = np.random.default_rng(3)
    offset = 5000.0
    sigma = np.sqrt(NOISE.tap_variance_dn2(offset))
    quiet = rng.normal(offset, sigma, size=(4, 200, 200))                         # no modulated signal
    bright = _taps(np.full((200, 200), offset), 1000.0, rng.uniform(0.5, 5.5, (200, 200))).astype(float)
    bright += rng.normal(0.0, sigma, bright.shape)
    fq = _flags(np.rint(quiet).astype(np.uint16))
    fb = _flags(np.rint(bright).astype(np.uint16))
    # Rayleigh: pure noise reaches the SNR of 5 with probability exp(-12.5) = 4e-6
    assert np.mean((fq & LOW_AMPLITUDE) != 0) > 1 - 1e-4
    assert not np.any(fb & LOW_AMPLITUDE)


def test_near_wrap_marks_phases_within_noise_of_two_pi():
    phase = np.array([[0.001, 0.02, 1.0, 3.0, 2 * np.pi - 0.02, 2 * np.pi - 0.3]])
    taps = _taps(np.full(phase.shape, 10000.0), 3000.0, phase)
    f = _flags(taps)
    dec = decode(taps, DecodeParams())
    # margin: 3 phase sigmas, sigma_phi = sqrt(sum v / 2) / (2 A)
    sigma_phi = np.sqrt(NOISE.tap_variance_dn2(taps.astype(float)).sum(axis=0) / 2) / (2 * dec.amplitude)
    margin = 3 * sigma_phi
    want = (dec.phase_rad < margin) | (dec.phase_rad > 2 * np.pi - margin)
    np.testing.assert_array_equal((f & NEAR_WRAP) != 0, want)
    assert want.tolist() == [[True, True, False, False, True, False]]


def test_skip_flagged_nans_only_the_chosen_bits():
    d = np.arange(4, dtype=np.float32)
    f = np.array([0, SATURATED, NEAR_WRAP, TAP_INCONSISTENT], np.uint8)
    np.testing.assert_array_equal(skip_flagged(d, f), [0, np.nan, 2, np.nan])
    np.testing.assert_array_equal(skip_flagged(d, f, skip=0), d)
    np.testing.assert_array_equal(skip_flagged(d, None), d)


def _write_version1(path, taps):
    """A version-1 recording as DESIGN's first round specified it, written with h5py alone."""
    t, _, h, w = taps.shape
    with h5py.File(path, "w") as f:
        f.attrs.update({"format": "rim-recording", "format_version": 1, "sensor": "test", "width": w,
                        "height": h, "modulation_hz": 20e6, "integration_time_s": 0.02, "frame_rate_hz": 10.0,
                        "source": "simbench", "created": "2020-01-01T00:00:00+00:00"})
        f["raw"] = taps
        f["time_s"] = np.arange(t) * 0.1
        f["truth/range_m"] = np.ones((t, h, w), np.float32)


def test_a_version1_recording_reads_and_decodes_to_version2_with_flags(tmp_path, capsys):
    rng = np.random.default_rng(11)
    taps = rng.integers(20000, 40000, size=(3, 4, 6, 8), dtype=np.uint16)
    taps[1, 2, 3, 4] = 65535
    v1, out = tmp_path / "v1.h5", tmp_path / "out.h5"
    _write_version1(v1, taps)
    with open_recording(v1) as rec:
        assert rec.attrs["format_version"] == 1 and rec.flags is None and rec.flag_counts() is None
        np.testing.assert_array_equal(rec.raw[:], taps)
    assert main(["decode", str(v1), "-o", str(out), "--quiet"]) == 0
    with open_recording(out) as rec:
        assert rec.attrs["format_version"] == 2
        assert rec.flag_bits() == FLAG_BITS and rec.flag_bits()["tap_inconsistent"] == 4
        flags = rec.flags[:]
        assert flags.dtype == np.uint8 and flags.shape == (3, 6, 8)
        np.testing.assert_array_equal((flags & SATURATED) != 0, np.any(taps == 65535, axis=1))
        counts = rec.flag_counts()
        assert json.loads(rec.attrs["flags_params"])["noise_model"] is None   # no noise model in the file
    assert counts["saturated"] == 1 and counts["tap_inconsistent"] == 0
    assert counts == {name: int(np.count_nonzero(flags & bit)) for name, bit in FLAG_BITS.items()} | \
        {"any": int(np.count_nonzero(flags))}
    assert main(["info", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["flags"] == counts
    assert main(["info", str(out)]) == 0
    assert "saturated 1 " in capsys.readouterr().out


def test_flags_in_a_version1_file_or_of_a_wrong_type_are_refused(tmp_path, capsys):
    from rimproc.io import RecordingWriter

    p = tmp_path / "v1flags.h5"
    _write_version1(p, np.full((2, 4, 3, 3), 100, np.uint16))
    with h5py.File(p, "a") as f:
        f["flags"] = np.zeros((2, 3, 3), np.uint8)
    assert main(["info", str(p)]) == 2
    assert "flags came with version 2" in capsys.readouterr().err
    q = tmp_path / "wrongtype.h5"
    with RecordingWriter(q, small_sensor()) as w:
        w.append([0.0], {"distance": np.ones((1, 6, 8), np.float32), "flags": np.zeros((1, 6, 8), np.int16)})
    assert main(["info", str(q)]) == 2
    assert "/flags must hold uint8" in capsys.readouterr().err


@pytest.mark.parametrize("bits", [{"saturated": 1, "per_frame": True, "note": "x", "tap_inconsistent": 4}])
def test_flag_bits_are_read_from_the_attributes(bits):
    from rimproc.flags import flag_bits_of

    assert flag_bits_of(bits) == {"saturated": 1, "tap_inconsistent": 4}


def test_noise_scale_from_the_recording_restores_the_nominal_rate_under_ambient_light():
    """SR-3000 under ambient light: the removed charge's shot noise is not in the model, so the
    residual's variance is ~4x the model's; the per-pixel scale, fitted on 32 frames, brings the
    false-flag rate on 16 other frames back to the nominal level (the scale's own estimation noise,
    ~4 % in variance from 9 x 32 samples a pixel, fattens the tails by some per cent)."""
    from rimproc.flags import variance_scale_map
    from simbench.sensor import SR3000, decode_params, noise_model, simulate_taps, wall_samples

    wall = wall_samples(SR3000, 2.463, reflectance=0.6, ambient_w_m2=0.5)
    rng = np.random.default_rng(55)
    taps = np.stack([simulate_taps(wall, np.inf, SR3000, rng) for _ in range(48)])
    fit, test = taps[:32], taps[32:]
    scale = variance_scale_map(fit, noise_model(SR3000))
    dec = decode(test, decode_params(SR3000))
    params = FlagParams(tap_alpha=1e-2)
    plain = np.mean(pixel_flags(test, dec, noise_model(SR3000), params) & TAP_INCONSISTENT > 0)
    scaled = np.mean(pixel_flags(test, dec, noise_model(SR3000), params, scale) & TAP_INCONSISTENT > 0)
    assert plain > 10 * params.tap_alpha
    assert 3.0 < np.median(scale) < 5.0
    assert abs(scaled - params.tap_alpha) < 0.25 * params.tap_alpha, scaled
