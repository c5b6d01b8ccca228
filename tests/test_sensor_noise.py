"""Noise statistics of the sensor model against the analytic prediction (photon statistics
propagated through the decoder), and the seed's precision figures (section 3.1, Fig. 2)."""

from __future__ import annotations

import numpy as np
import pytest

from rimproc.decode import decode
from simbench.sensor import SR2, SR3000, decode_params, expected_distance_sigma_m, simulate_taps_batch, wall_samples
from simbench.sensor_kernel import normal_table

N_FRAMES = 500


def _block(a, cy, cx, half=4):
    return a[..., cy - half:cy + half, cx - half:cx + half]


def _per_pixel_std(sensor, distance_m, n, seed, noise="fast"):
    s = wall_samples(sensor, distance_m, 0.8)
    taps = simulate_taps_batch([s] * n, np.full(n, np.inf), sensor, np.random.default_rng(seed), noise=noise)
    d = decode(taps, decode_params(sensor)).distance_m
    return d.std(axis=0, ddof=1), expected_distance_sigma_m(s, sensor)


def _check_against_prediction(measured, predicted, n):
    """Sample standard deviations of n Gaussian draws have relative standard error 1/sqrt(2 (n - 1))."""
    se = 1.0 / np.sqrt(2.0 * (n - 1))
    ratio = measured / predicted
    # the block mean of 64 ratios: 4 standard errors, plus 1 % for the first-order propagation
    assert abs(ratio.mean() - 1.0) < 4 * se / np.sqrt(ratio.size) + 0.01, ratio.mean()
    assert abs(np.median(ratio) - 1.0) < 0.10
    assert np.all(np.abs(ratio - 1.0) < 5 * se + 0.01), np.abs(ratio - 1).max()


def test_sr3000_wall_precision_matches_prediction_and_seed():
    sensor = SR3000
    std, pred = _per_pixel_std(sensor, 2.463, N_FRAMES, seed=11)
    cy, cx = int(round(sensor.intrinsics.cy)), int(round(sensor.intrinsics.cx))
    _check_against_prediction(_block(std, cy, cx), _block(pred, cy, cx), N_FRAMES)
    centre = np.median(_block(std, cy, cx))
    assert 0.005 <= centre <= 0.010, centre                     # seed: 5-10 mm for centre pixels
    corners = np.median([std[:8, :8], std[:8, -8:], std[-8:, :8], std[-8:, -8:]])
    assert corners > 1.5 * centre                                # seed Fig. 2: worse towards the edges
    # the prediction holds over the whole frame, not only at the centre
    assert abs(np.median(std / pred) - 1.0) < 0.02


def test_sr2_centre_precision_in_seed_range():
    std, pred = _per_pixel_std(SR2, 2.453, 200, seed=12)
    cy, cx = int(round(SR2.intrinsics.cy)), int(round(SR2.intrinsics.cx))
    _check_against_prediction(_block(std, cy, cx), _block(pred, cy, cx), 200)
    assert 0.005 <= np.median(_block(std, cy, cx)) <= 0.010


def test_fast_noise_agrees_with_exact_poisson_noise():
    """The table-Gaussian noise and numpy's exact Poisson + Gaussian give the predicted spread."""
    n = 150
    for noise in ("exact", "fast"):
        std, pred = _per_pixel_std(SR3000, 2.463, n, seed=13, noise=noise)
        ratio = std / pred
        se = 1.0 / np.sqrt(2.0 * (n - 1))
        assert abs(np.mean(ratio) - 1.0) < 4 * se / np.sqrt(ratio.size) + 0.01, (noise, np.mean(ratio))


def test_normal_table_has_unit_moments():
    t = normal_table()
    assert t.shape == (65536,)
    assert abs(t.mean()) < 1e-12 and abs(np.mean(t ** 2) - 1.0) < 1e-12
    assert abs(np.mean(t ** 4) - 3.0) < 0.01                     # Gaussian kurtosis
    assert np.all(np.diff(t) > 0)


@pytest.mark.slow
def test_ambient_light_noise_matches_prediction():
    """Ambient light costs precision without adding signal; the prediction follows (2000 frames)."""
    n = 2000
    s = wall_samples(SR3000, 2.463, 0.8, ambient_w_m2=0.3)
    taps = simulate_taps_batch([s] * n, np.full(n, np.inf), SR3000, np.random.default_rng(14))
    std = decode(taps, decode_params(SR3000)).distance_m.std(axis=0, ddof=1)
    ratio = std / expected_distance_sigma_m(s, SR3000)
    assert abs(np.median(ratio) - 1.0) < 0.01
