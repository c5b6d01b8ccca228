"""Condensation pieces: motion model, systematic resampling invariants, the filter on a moving synthetic person."""

from __future__ import annotations

import numpy as np
import pytest

from rimproc.track.background import background_from_frames, foreground_mask
from rimproc.track.condensation import CondensationParams, initialise, iterate, weights_from_rho
from rimproc.track.motion import MotionNoise, propagate, transition_matrix
from rimproc.track.resampling import normalise_weights, systematic_resample
from tests.support.synthetic import SyntheticPerson, SyntheticRoom, render_sequence, straight_walk


def test_transition_is_constant_acceleration():
    dt = 0.2
    s = np.array([[10.0, 20.0, 3.0, -4.0, 5.0, 6.0, 0.3, 0.9]])
    out = s @ transition_matrix(dt).T
    x, y, vx, vy, ax, ay = s[0, :6]
    np.testing.assert_allclose(out[0], [x + vx * dt + ax * dt ** 2 / 2, y + vy * dt + ay * dt ** 2 / 2,
                                        vx + ax * dt, vy + ay * dt, ax, ay, 0.3, 0.9])


def test_process_noise_is_independent_with_the_given_spread():
    noise = MotionNoise()
    dt = 0.04
    s = np.zeros((20000, 8))
    s[:, 6:] = 1.0  # far above the minimum half size
    out = propagate(s, dt, noise, np.random.default_rng(0))
    sd = out.std(axis=0)
    want = noise.sigmas() * np.sqrt(dt)
    # the standard error of a standard deviation from n samples is sd / sqrt(2 n): 5 of them
    np.testing.assert_allclose(sd, want, rtol=5 / np.sqrt(2 * len(s)))
    corr = np.corrcoef(out[:, [0, 1, 2, 4, 6]].T)
    assert np.all(np.abs(corr - np.eye(5)) < 5 / np.sqrt(len(s)))


def test_systematic_resampling_keeps_alignment_and_bounds():
    rng = np.random.default_rng(1)
    for n in (1, 2, 7, 1028):
        w = rng.random(n) ** 4
        idx = systematic_resample(w, rng)
        assert idx.shape == (n,) and idx.min() >= 0 and idx.max() < n and np.all(np.diff(idx) >= 0)
        # each particle is copied floor(n w) or ceil(n w) times (the systematic scheme's guarantee)
        counts = np.bincount(idx, minlength=n)
        nw = n * w / w.sum()
        assert np.all(counts >= np.floor(nw) - 1e-9) and np.all(counts <= np.ceil(nw) + 1e-9)
    # particles travel with their own states: resample a set whose state encodes its index
    states = np.arange(50)[:, None] * np.ones((1, 8))
    w = np.zeros(50)
    w[[3, 17, 42]] = [0.2, 0.5, 0.3]
    idx = systematic_resample(w, rng)
    assert set(states[idx, 0].astype(int)) <= {3, 17, 42} and np.all(states[idx, 0] == idx)


def test_resampling_never_indexes_past_the_end_with_round_off():
    rng = np.random.default_rng(2)
    w = np.full(1028, 1.0 / 1028) * (1 - 1e-12)  # cumulative sum ends just below 1
    w[-1] = 0.0
    for _ in range(200):
        idx = systematic_resample(w, rng)
        assert idx.max() < 1027  # the zero-weight last particle is never picked, nothing beyond it either


def test_resampling_recovers_from_all_zero_and_non_finite_weights():
    rng = np.random.default_rng(3)
    for w in (np.zeros(100), np.full(100, np.nan), np.array([np.inf] * 3 + [0.0] * 97)):
        idx = systematic_resample(w, rng)
        assert idx.shape == (100,) and idx.max() < 100
        if np.all(~np.isfinite(w) | (w == 0)):
            # uniform: every particle exactly once
            np.testing.assert_array_equal(np.sort(idx), np.arange(100))
    np.testing.assert_allclose(normalise_weights(np.zeros(4)), 0.25)


def test_weights_follow_the_gaussian_of_the_bhattacharyya_distance():
    rho = np.array([1.0, 0.9, 0.5])
    sigma = 0.2
    w = weights_from_rho(rho, sigma)
    raw = np.exp(-(1 - rho) / (2 * sigma ** 2))
    np.testing.assert_allclose(w, raw / raw.sum())
    # far-off particles alone (all tiny weights) still give a valid distribution
    assert np.isclose(weights_from_rho(np.zeros(5), 0.01).sum(), 1.0)


def _predictive_sigma_px(noise: MotionNoise, dt: float) -> float:
    """One-step spread of a particle's position from the process noise alone.

    ``var = sx^2 dt + (sv^2 dt) dt^2 + (sa^2 dt) (dt^2 / 2)^2`` (the noise of x,
    of v carried over one step and of a carried over one step).
    """
    return float(np.sqrt(noise.x_px ** 2 * dt + noise.vx_px_s ** 2 * dt ** 3 + noise.ax_px_s2 ** 2 * dt ** 5 / 4))


@pytest.mark.parametrize("rate_hz", [5.0, 25.0])
def test_filter_follows_a_walking_person_within_the_predictive_spread(rate_hz):
    room = SyntheticRoom()
    n = int(3 * rate_hz)  # 3 s walk at 1.2 m/s, 4 m from the camera
    person = SyntheticPerson(1, straight_walk((-1.8, 4.0), (1.8, 4.5), n))
    data = render_sequence(room, [person], np.random.default_rng(0))
    bg = background_from_frames(data["distance"])
    params = CondensationParams()
    fx = room.intrinsics.fx
    frame0 = data["distance"][0].astype(float)
    filt, frac = initialise(frame0, ~foreground_mask(frame0, bg), data["box_px"][0, 0], fx, fx, params,
                            np.random.default_rng(5))
    assert filt is not None and frac > params.start_fraction
    time_s = np.arange(n) / rate_hz
    frames = ((t, d.astype(float), ~foreground_mask(d, bg)) for t, d in zip(time_s, data["distance"]))
    estimates = list(iterate(filt, frames))
    assert len(estimates) == n - 1
    b = data["box_px"][1:, 0]
    centre = np.column_stack([(b[:, 0] + b[:, 2]) / 2, (b[:, 1] + b[:, 3]) / 2])
    err = np.array([e.state[:2] for e in estimates]) - centre
    sigma = _predictive_sigma_px(params.noise, 1.0 / rate_hz)
    assert np.all(np.abs(err) <= 3 * sigma), (np.abs(err).max(axis=0), sigma)
    assert np.all(np.sqrt(np.mean(err ** 2, axis=0)) <= sigma), (np.sqrt(np.mean(err ** 2, axis=0)), sigma)
    # the velocity state has learned the motion: true image velocity from the box centres
    v_true = np.gradient(centre[:, 0], 1.0 / rate_hz)
    v_est = np.array([e.state[2] for e in estimates])
    assert np.mean(np.abs(v_est[n // 2:] - v_true[n // 2:])) < 0.5 * np.mean(np.abs(v_true))


def test_no_start_without_a_person():
    room = SyntheticRoom()
    data = render_sequence(room, [SyntheticPerson(1, straight_walk((-1, 4), (1, 4), 5))], np.random.default_rng(0))
    bg = background_from_frames(data["distance"])
    frame = data["distance"][0].astype(float)
    # a box on empty floor: no non-background pixel to draw the particles around, tracking may not start
    filt, frac = initialise(frame, ~foreground_mask(frame, bg), np.array([0, 0, 20, 20.0]), room.intrinsics.fx,
                            room.intrinsics.fy, CondensationParams(), np.random.default_rng(0))
    assert filt is None and frac == 0.0
