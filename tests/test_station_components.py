"""Known-target adjustment with each station's own precision (variance components per station), against
synthetic networks whose stations have known, different noise; and the adjustment's convergence."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rimproc.calib.bundle import BundleOptions
from rimproc.calib.bundle.known import adjust_known_targets
from rimproc.calib.bundle.opencv_peer import calibrate_opencv
from rimproc.calib.bundle.station_components import adjust_known_with_station_components
from tests.support.bundle_synth import synthetic_network

KEYS = ("fx", "fy", "cx", "cy")
PLAIN = BundleOptions(huber_k=None, fixed=("skew",))


def _network(seed: int, num_stations: int = 16):
    """Stations whose corners err with a station's own sigma, log-uniform 0.02 - 0.3 px."""
    rng = np.random.default_rng(seed)
    net = synthetic_network(rng, num_stations, centroid_sigma_px=0.0, max_tilt_rad=np.deg2rad(55))
    obs = net.observations
    station_sigma = np.exp(rng.uniform(np.log(0.02), np.log(0.3), num_stations))
    sigma = station_sigma[obs.station_index]
    uv = net.uv_true_px + rng.normal(size=sigma.shape + (2,)) * sigma[:, None]
    return net, dataclasses.replace(obs, uv_px=uv), station_sigma


def _truth(net):
    i = net.intrinsics
    return np.array([i.fx, i.fy, i.cx, i.cy])


def test_each_stations_sigma_is_recovered():
    net, obs, station_sigma = _network(5)
    sol = adjust_known_with_station_components(obs, PLAIN, calibrate_opencv(obs, fixed=("skew",)))
    vc = sol.variance_components
    assert vc["converged"] and vc["groups"] == "stations"
    got = np.array([vc["station_sigma_px"][n] for n in obs.station_names])
    # a variance from r residual coordinates has a relative sd of sqrt(2 / r), a sigma half that:
    # each station has 50 coordinates less its 6 pose unknowns and a share of the intrinsics'
    rel = got / station_sigma - 1.0
    assert np.all(np.abs(rel) < 4 * np.sqrt(0.5 / 43)), np.round(rel, 3)
    assert sol.sigma0 == pytest.approx(1.0, abs=4 * np.sqrt(0.5 / sol.redundancy))
    assert np.allclose(sol.image_sigma_px, got[obs.station_index])


def test_station_weights_are_more_precise_and_their_sigmas_hold():
    """Over 12 networks: the errors of the weighted estimate are smaller than those of equal weights
    (OpenCV's estimator), and its sigmas hold (RMS of error / sigma in the band 10 x 4 draws allow)."""
    err_w, err_e, z_w = [], [], []
    for seed in range(30, 42):
        net, obs, _ = _network(seed)
        init = calibrate_opencv(obs, fixed=("skew",))
        w = adjust_known_with_station_components(obs, PLAIN, init)
        e = adjust_known_targets(obs, PLAIN, init)
        t = _truth(net)
        ew = np.array([w.params[k] for k in KEYS]) - t
        err_w.append(ew)
        err_e.append(np.array([e.params[k] for k in KEYS]) - t)
        z_w.append(ew / np.array([w.std[k] for k in KEYS]))
    rms_w, rms_e = (np.sqrt(np.mean(np.square(a), axis=0)) for a in (err_w, err_e))
    assert np.all(rms_w < 0.8 * rms_e), (rms_w, rms_e)
    # 48 normalised errors: their RMS is within 1 +- 0.3 unless the sigmas are wrong
    assert 0.7 < float(np.sqrt(np.mean(np.square(z_w)))) < 1.3


def test_equal_noise_costs_little_precision():
    """Stations all alike: the estimated components scatter (each from ~45 coordinates), so the
    weights do too; over 12 networks that costs under 10 % in the RMS error against equal weights."""
    err_w, err_e = [], []
    for seed in range(50, 62):
        rng = np.random.default_rng(seed)
        net = synthetic_network(rng, 14, centroid_sigma_px=0.1, max_tilt_rad=np.deg2rad(55))
        obs = net.observations
        init = calibrate_opencv(obs, fixed=("skew",))
        t = _truth(net)
        err_w.append(np.array([adjust_known_with_station_components(obs, PLAIN, init).params[k] for k in KEYS]) - t)
        err_e.append(np.array([adjust_known_targets(obs, PLAIN, init).params[k] for k in KEYS]) - t)
    rms_w, rms_e = (float(np.sqrt(np.mean(np.square(a)))) for a in (err_w, err_e))
    assert rms_w < 1.1 * rms_e, (rms_w, rms_e)


def test_converges_from_a_perturbed_start_to_the_least_squares_answer():
    """The update of the poses is the one the Jacobian describes: from a start 1 % off in focal length,
    3 px off in the principal point and off in every pose, a few Gauss-Newton steps reach the solution."""
    rng = np.random.default_rng(9)
    net = synthetic_network(rng, 14, centroid_sigma_px=0.1, max_tilt_rad=np.deg2rad(55))
    obs = net.observations
    init = calibrate_opencv(obs, fixed=("skew",))
    ref = adjust_known_targets(obs, PLAIN, init)
    params = dict(init.params, fx=init.params["fx"] * 1.01, fy=init.params["fy"] * 0.99,
                  cx=init.params["cx"] + 3.0, cy=init.params["cy"] - 3.0)
    T = init.T_board_cam.copy()
    T[:, :3, 3] += rng.normal(0.0, 0.01, (len(T), 3))
    start = dataclasses.replace(init, params=params, T_board_cam=T)
    sol = adjust_known_targets(obs, PLAIN, start)
    assert sol.iterations <= 10
    for k in KEYS:
        assert sol.params[k] == pytest.approx(ref.params[k], abs=1e-4 * ref.std[k])
