"""Four-tap decoding against taps synthesised from known phase, amplitude and offset."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from rimproc.decode import ADC_MAX, DecodeParams, decode, decode_reference
from tests.support.helpers import assert_phase_close

PARAMS = DecodeParams(modulation_hz=20e6, min_amplitude=5.0)


def _integer_taps(phase, amp, off):
    """uint16 taps whose decoded phase is known exactly.

    Returns taps with c0 - c2 = I and c3 - c1 = Q (even integers near
    2A cos(phase), 2A sin(phase)) and c0 + c2 = c1 + c3 = 2B, plus the exact
    phase atan2(Q, I), amplitude hypot(I, Q) / 2 and offset B of those taps.
    """
    half_i = np.round(amp * np.cos(phase))
    half_q = np.round(amp * np.sin(phase))
    off = np.round(off)
    taps = np.stack([off + half_i, off - half_q, off - half_i, off + half_q], axis=-3).astype(np.uint16)
    return taps, np.arctan2(half_q, half_i) % (2 * np.pi), np.hypot(half_i, half_q), off


def test_phase_over_full_circle_including_quadrant_boundaries():
    phase = np.linspace(0, 2 * np.pi, 8192, endpoint=False)
    boundaries = np.arange(8) * np.pi / 4
    phase = np.concatenate([phase, boundaries, boundaries + 1e-4, (boundaries - 1e-4) % (2 * np.pi)])
    taps, exact, _, _ = _integer_taps(phase.reshape(1, -1), 30000.0, 32768.0)
    out = decode(taps, PARAMS)
    assert_phase_close(out.phase_rad, exact, 1e-5)
    assert np.all((out.phase_rad >= 0) & (out.phase_rad < 2 * np.pi))
    assert_phase_close(decode_reference(taps, PARAMS).phase_rad, exact, 1e-5)


def test_exact_quadrant_boundaries_decode_exactly():
    # I, Q on the axes: phase exactly 0, pi/2, pi, 3pi/2
    c = np.array([[40000, 30000, 20000, 30000],   # I>0, Q=0 -> 0
                  [30000, 20000, 30000, 40000],   # I=0, Q>0 -> pi/2
                  [20000, 30000, 40000, 30000],   # I<0, Q=0 -> pi
                  [30000, 40000, 30000, 20000]],  # I=0, Q<0 -> 3pi/2
                 dtype=np.uint16).T.reshape(4, 1, 4)
    out = decode(c, PARAMS)
    np.testing.assert_allclose(out.phase_rad[0], [0, np.pi / 2, np.pi, 3 * np.pi / 2], atol=1e-6)
    np.testing.assert_allclose(out.amplitude[0], 10000.0)
    np.testing.assert_allclose(out.offset[0], 30000.0)


def test_distance_amplitude_offset_recovered():
    rng = np.random.default_rng(1)
    lam = 299_792_458.0 / 20e6
    shape = (3, 24, 32)
    amp = rng.uniform(200, 15000, size=shape)
    off = rng.uniform(16000, 40000, size=shape)
    taps, phase, amp_exact, off_exact = _integer_taps(rng.uniform(0, 2 * np.pi, size=shape), amp, off)
    out = decode(taps, PARAMS)
    assert_phase_close(out.phase_rad, phase, 1e-5)
    np.testing.assert_allclose(out.amplitude, amp_exact, rtol=1e-6)
    np.testing.assert_allclose(out.offset, off_exact, rtol=1e-6)
    distance = lam / (4 * np.pi) * phase
    err = np.abs(out.distance_m - distance)
    err = np.minimum(err, lam / 2 - err)  # a phase a hair below 2 pi may wrap to 0
    assert err.max() < 1e-5  # 0.01 mm
    assert out.distance_m.dtype == np.float32 and out.phase_rad.dtype == np.float32


def test_saturated_and_low_amplitude_pixels_are_masked():
    taps = np.full((4, 2, 3), 30000, np.uint16)
    taps[0] += 5000  # a good pixel everywhere: amplitude 2500
    taps[2, 0, 0] = ADC_MAX  # saturated
    taps[:, 0, 1] = [30002, 30000, 30000, 30000]  # amplitude 1 < 5
    out = decode(taps, PARAMS)
    assert out.saturated[0, 0] and not out.valid[0, 0] and np.isnan(out.distance_m[0, 0])
    assert not out.saturated[0, 1] and not out.valid[0, 1] and np.isnan(out.distance_m[0, 1])
    assert out.valid[1].all() and np.isfinite(out.distance_m[1]).all()


def test_batched_equals_single_frame_and_reference():
    rng = np.random.default_rng(2)
    taps = rng.integers(0, ADC_MAX + 1, size=(5, 4, 7, 9), dtype=np.uint16)
    batched = decode(taps, PARAMS)
    for t in range(5):
        single = decode(taps[t], PARAMS)
        np.testing.assert_array_equal(single.phase_rad, batched.phase_rad[t])
        np.testing.assert_array_equal(single.valid, batched.valid[t])
    ref = decode_reference(taps, PARAMS)
    assert_phase_close(batched.phase_rad, ref.phase_rad, 1e-5)
    np.testing.assert_allclose(batched.amplitude, ref.amplitude, rtol=1e-6, atol=1e-3)
    np.testing.assert_array_equal(batched.valid, ref.valid)
    np.testing.assert_array_equal(batched.saturated, ref.saturated)


def test_bad_shape_rejected():
    with pytest.raises(ValueError, match="taps must be"):
        decode(np.zeros((3, 4, 4), np.uint16))


@settings(max_examples=60, deadline=None)
@given(arrays(np.uint16, st.tuples(st.integers(1, 3), st.just(4), st.integers(1, 6), st.integers(1, 6))))
def test_property_matches_float64_definition(taps):
    out = decode(taps, PARAMS)
    c = taps.astype(np.float64)
    i_part, q_part = c[:, 0] - c[:, 2], c[:, 3] - c[:, 1]
    phase = np.arctan2(q_part, i_part) % (2 * np.pi)
    amp = 0.5 * np.hypot(i_part, q_part)
    assert_phase_close(out.phase_rad, phase, 1e-5)
    np.testing.assert_allclose(out.amplitude, amp, rtol=1e-6, atol=1e-3)
    np.testing.assert_allclose(out.offset, c.mean(axis=1), rtol=1e-6)
    sat = (taps == ADC_MAX).any(axis=1)
    np.testing.assert_array_equal(out.saturated, sat)
    np.testing.assert_array_equal(out.valid, ~sat & (amp >= PARAMS.min_amplitude))
    d = np.where(out.valid, phase * PARAMS.distance_per_rad_m, np.nan)
    err = np.abs(out.distance_m - d)
    wrap = PARAMS.distance_per_rad_m * 2 * np.pi
    err = np.minimum(err, np.abs(err - wrap))  # a phase a hair below 2 pi may decode as 0
    assert np.all(np.isnan(out.distance_m) == np.isnan(d))
    assert np.nanmax(err, initial=0) < 1e-4
