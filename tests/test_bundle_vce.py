"""Variance components of the image observations, against synthetic networks of known noise."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rimproc.calib.bundle import BundleOptions, bundle_adjust
from rimproc.calib.bundle.opencv_peer import calibrate_opencv
from tests.support.bundle_synth import synthetic_network
from rimproc.errors import InputError

VCE = BundleOptions(image_weights="components")
KEYS = ("fx", "fy", "cx", "cy", "k1", "k2")
# the truth of the noise: sigma_n^2 = OWN^2 s_n^2 + FLOOR^2 where the detector reports s_n,
# UNESTIMATED for the rest
OWN, FLOOR, UNESTIMATED = 1.5, 0.01, 0.08


def _heteroscedastic(seed: int, num_stations: int = 20):
    """A network whose centres have the detector's own sigma s_n (log-uniform 0.005 - 0.08 px) for
    85 % of the observations and none for the rest; the true noise follows the components above."""
    rng = np.random.default_rng(seed)
    net = synthetic_network(rng, num_stations, centroid_sigma_px=0.0, max_tilt_rad=np.deg2rad(60))
    obs = net.observations
    n = obs.num_observations
    s = np.exp(rng.uniform(np.log(0.005), np.log(0.08), n))
    own = rng.uniform(size=n) < 0.85
    true_sigma = np.where(own, np.sqrt((OWN * s) ** 2 + FLOOR ** 2), UNESTIMATED)
    uv = net.uv_true_px + rng.normal(size=(n, 2)) * true_sigma[:, None]
    obs = dataclasses.replace(obs, uv_px=uv, uv_sigma_px=np.where(own, s, np.nan))
    return net, obs, true_sigma


def _truth(net):
    return {"fx": net.intrinsics.fx, "fy": net.intrinsics.fy, "cx": net.intrinsics.cx, "cy": net.intrinsics.cy,
            "k1": net.distortion.k1, "k2": net.distortion.k2}


def test_components_are_recovered_and_the_weights_match_the_true_noise():
    net, obs, true_sigma = _heteroscedastic(3, 25)
    sol = bundle_adjust(obs, VCE)
    vc = sol.variance_components
    assert vc["converged"]
    n_own, n_un = vc["estimated_observations"], vc["unestimated_observations"]
    assert n_own + n_un == obs.num_observations
    # a variance estimated from r residual coordinates has a relative sd of sqrt(2 / r); the
    # unestimated group has ~2 * 0.15 * 625 coordinates (sd of its sigma ~4 %), OWN shares its
    # group with FLOOR (the two are correlated, so a wider band)
    assert vc["unestimated_px"] == pytest.approx(UNESTIMATED, rel=4 * np.sqrt(0.5 / (2 * n_un)))
    assert vc["own"] == pytest.approx(OWN, rel=0.15)
    assert vc["floor_px"] == pytest.approx(FLOOR, rel=0.5)
    # the weights are the true noise to within those errors; the variance factor is then ~1
    ratio = sol.image_sigma_px / true_sigma
    assert np.median(ratio) == pytest.approx(1.0, abs=0.15)
    assert sol.sigma0 == pytest.approx(1.0, abs=4 * np.sqrt(0.5 / sol.redundancy))


def test_redundancy_numbers_sum_to_the_redundancy():
    _, obs, _ = _heteroscedastic(4, 12)
    sol = bundle_adjust(obs.with_uv_sigma(None), BundleOptions(huber_k=None, redundancy_numbers=True))
    r = sol.image_redundancy
    assert np.all((r > 0) & (r < 2))
    # all redundancy numbers sum to n - u: 2N + 3K (priors) - (9 + 6S + 3K) = redundancy - 7 + 3K; the weak
    # point priors are redundant but for the datum (7 of their 3K are not), so the images hold the redundancy
    assert r.sum() == pytest.approx(sol.redundancy, abs=0.5)


def test_weighting_by_components_is_more_precise_than_equal_weights_and_opencv():
    # over 6 networks the RMS of the errors (in units of the true-weight sigma): the
    # weighted adjustment is the best linear estimate, equal weights and OpenCV are not
    err = {"vce": [], "equal": [], "opencv": []}
    for seed in range(20, 26):
        net, obs, _ = _heteroscedastic(seed, 20)
        t = _truth(net)
        w = bundle_adjust(obs, VCE)
        e = bundle_adjust(obs.with_uv_sigma(None))
        cv = calibrate_opencv(obs)
        for name, sol in (("vce", w), ("equal", e), ("opencv", cv)):
            err[name].append([(sol.params[k] - t[k]) / w.std[k] for k in KEYS])
    rms = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in err.items()}
    # the weighted errors are calibrated: RMS of error / its sigma ~1 (36 values: sd ~12 %, 3 sd band)
    assert rms["vce"] == pytest.approx(1.0, abs=0.36)
    # and smaller than the others' (pooled over the parameters: one parameter over 6 networks
    # varies by ~30 %; measured 0.87 against 1.73 and 1.85)
    assert rms["vce"] < 0.75 * rms["equal"], rms
    assert rms["vce"] < 0.75 * rms["opencv"], rms


def test_bad_sigmas_are_an_input_error():
    _, obs, _ = _heteroscedastic(5, 8)
    with pytest.raises(InputError, match="image sigmas"):
        obs.with_uv_sigma(np.full(obs.num_observations, -1.0)).validate()
    with pytest.raises(InputError, match="image sigmas"):
        obs.with_uv_sigma(np.full(obs.num_observations, np.nan)).validate()
