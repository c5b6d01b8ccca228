"""Self-calibrating bundle adjustment against synthetic truth, OpenCV and its own statistics."""

from __future__ import annotations

import numpy as np
import pytest

from rimproc.calib.bundle import ADDITIONAL_PARAMETERS, CAL_NAMES, BundleOptions, bundle_adjust, \
    inner_constraint_covariance
from rimproc.calib.bundle.observations import observations_from_mapping, observations_to_mapping
from rimproc.calib.bundle.range_factors import range_error
from tests.support.bundle_synth import synthetic_network
from rimproc.errors import InputError

TRUTH_KEYS = ("fx", "fy", "cx", "cy", "k1", "k2")


def truth_vector(net) -> dict:
    i, d = net.intrinsics, net.distortion
    return {"fx": i.fx, "fy": i.fy, "skew": i.skew, "cx": i.cx, "cy": i.cy,
            "k1": d.k1, "k2": d.k2, "p1": d.p1, "p2": d.p2}


def test_cal3ds2_is_opencvs_brown_conrady():
    import cv2
    import gtsam

    from rimproc.camera import project
    from rimproc.model import Distortion, Intrinsics

    rng = np.random.default_rng(0)
    intr = Intrinsics(201.3, 200.6, 80.7, 61.2)
    dist = Distortion(k1=-0.33, k2=0.12, p1=0.004, p2=-0.003)
    p_cam = np.column_stack([rng.uniform(-0.4, 0.4, (50, 2)), np.ones(50)]) * rng.uniform(0.8, 2.5, (50, 1))
    cal = gtsam.Cal3DS2(intr.fx, intr.fy, 0.0, intr.cx, intr.cy, dist.k1, dist.k2, dist.p1, dist.p2)
    cam = gtsam.PinholeCameraCal3DS2(gtsam.Pose3(), cal)
    uv_gtsam = np.array([cam.project(p) for p in p_cam])
    uv_cv, _ = cv2.projectPoints(p_cam, np.zeros(3), np.zeros(3), intr.matrix(), dist.opencv())
    np.testing.assert_allclose(uv_gtsam, uv_cv.reshape(-1, 2), atol=1e-9)
    np.testing.assert_allclose(uv_gtsam, project(p_cam, intr, dist), atol=1e-9)


def test_zero_noise_recovers_every_parameter():
    net = synthetic_network(np.random.default_rng(1), 20, centroid_sigma_px=0.0)
    sol = bundle_adjust(net.observations, BundleOptions(centroid_sigma_px=0.05))
    truth = truth_vector(net)
    for name in CAL_NAMES:
        scale = abs(truth[name]) if truth[name] != 0 else (truth["fx"] if name == "skew" else 1.0)
        assert abs(sol.params[name] - truth[name]) <= 1e-6 * scale, name
    np.testing.assert_allclose(sol.points_m, net.points_m, atol=1e-9)
    np.testing.assert_allclose(sol.T_board_cam, net.T_board_cam, atol=1e-8)
    assert sol.reprojection_rms_px < 1e-8


def _normalised_errors(seeds, num_stations, sigma_px):
    z = []
    for seed in seeds:
        net = synthetic_network(np.random.default_rng(seed), num_stations, centroid_sigma_px=sigma_px,
                                max_tilt_rad=np.deg2rad(60))
        sol = bundle_adjust(net.observations, BundleOptions(centroid_sigma_px=sigma_px))
        t = truth_vector(net)
        z.append([(sol.params[n] - t[n]) / sol.std[n] for n in TRUTH_KEYS])
    return np.array(z)


def _check_calibrated(z, spread_tol):
    spread = float(np.sqrt(np.mean(z ** 2)))  # truth is known: RMS of error / sigma
    assert abs(spread - 1.0) <= spread_tol, (spread, z)
    assert np.mean(np.abs(z) <= 3.0) >= 0.95


def test_reported_sigma_is_honest_fast():
    # 8 seeds x 6 parameters: the RMS of error/sigma has a relative sd of ~1/sqrt(2*48) = 10 %,
    # so 0.3 is a 3-sigma band.
    _check_calibrated(_normalised_errors(range(100, 108), 20, 0.1), 0.3)


@pytest.mark.slow
def test_reported_sigma_is_honest_20_seeds():
    # 20 seeds x 6 parameters: relative sd of the RMS ~6.5 %, the 20 % band is 3 sigma.
    _check_calibrated(_normalised_errors(range(200, 220), 35, 0.1), 0.2)


@pytest.fixture(scope="module")
def sr2_field():
    # SR-2 LED field: 35 stations, 0.8-2.5 m, 25 LEDs. 0.01 px is the centroid noise of a station
    # that averages 9 frames of 0.03 px each.
    net = synthetic_network(np.random.default_rng(35), 35, centroid_sigma_px=0.01,
                            max_tilt_rad=np.deg2rad(60))
    sol = bundle_adjust(net.observations, BundleOptions(centroid_sigma_px=0.01))
    return net, sol


def test_synthetic_sr2_is_the_simulators_sr2():
    from simbench.sensor import SR2

    from tests.support.bundle_synth import SR2_DISTORTION, SR2_IMAGE_SIZE, SR2_INTRINSICS

    assert (SR2.width, SR2.height) == SR2_IMAGE_SIZE
    assert SR2.intrinsics == SR2_INTRINSICS and SR2.distortion == SR2_DISTORTION


def test_sr2_field_meets_the_seed_targets(sr2_field):
    net, sol = sr2_field
    t = truth_vector(net)
    for name in ("fx", "fy"):
        err = sol.params[name] - t[name]
        assert abs(err) <= 1e-3 * t[name], name
        assert abs(err) <= 3 * sol.std[name], name
    for name in ("cx", "cy"):
        assert abs(sol.params[name] - t[name]) <= 3 * sol.std[name], name
    assert {"k1", "k2"} <= set(sol.significant)
    assert "p1" not in sol.significant and "p2" not in sol.significant
    assert sol.reprojection_rms_px <= 1.2 * 0.01
    assert np.sqrt(np.mean(sol.station_rms_px ** 2)) == pytest.approx(sol.reprojection_rms_px, rel=1e-12)
    assert np.all(sol.object_point_std_m > 0) and np.all(np.isfinite(sol.relative_accuracy))


def test_sr2_field_no_worse_than_opencv(sr2_field):
    # OpenCV holds the board at its (here exact) nominal coordinates, we adjust it: compare the
    # errors normalised by OpenCV's own sigma; ours may exceed OpenCV's by one sigma at most.
    net, sol = sr2_field
    t = truth_vector(net)
    cv = sol.initial
    ours = np.array([(sol.params[n] - t[n]) / cv.std[n] for n in TRUTH_KEYS])
    theirs = np.array([(cv.params[n] - t[n]) / cv.std[n] for n in TRUTH_KEYS])
    assert np.sqrt(np.mean(ours ** 2)) <= np.sqrt(np.mean(theirs ** 2)) + 1.0
    assert sol.reprojection_rms_px <= cv.reprojection_rms_px * 1.0001


def test_fixing_insignificant_parameters(sr2_field):
    net, free = sr2_field
    fixed = tuple(n for n in ADDITIONAL_PARAMETERS if n not in free.significant)
    sol = bundle_adjust(net.observations, BundleOptions(centroid_sigma_px=0.01, fixed=fixed),
                        initial=free.initial)
    for n in fixed:
        assert sol.params[n] == 0.0 and sol.std[n] == 0.0
    assert sol.redundancy == free.redundancy + len(fixed)
    t = truth_vector(net)
    for n in TRUTH_KEYS:  # the reduced model is still right, and not less precise
        assert abs(sol.params[n] - t[n]) <= 3 * sol.std[n], n
        assert sol.std[n] <= free.std[n] * 1.01, n


def test_range_factor_jacobians_match_numerical():
    import gtsam

    T = gtsam.Pose3(gtsam.Rot3.RzRyRx(0.3, -0.2, 0.9), np.array([0.1, -0.3, 1.7]))
    X = np.array([0.2, 0.1, -0.05])
    os_ = np.array([0.03, 0.01])
    d = 1.9
    _, jp, jx, jo = range_error(T.matrix(), X, os_, d, want_jacobians=True)
    h = 1e-6
    num_p = np.zeros((1, 6))
    for k in range(6):
        xi = np.zeros(6)
        xi[k] = h
        num_p[0, k] = (range_error(T.retract(xi).matrix(), X, os_, d)[0]
                       - range_error(T.retract(-xi).matrix(), X, os_, d)[0]) / (2 * h)
    num_x = np.array([[(range_error(T.matrix(), X + h * e, os_, d)[0]
                        - range_error(T.matrix(), X - h * e, os_, d)[0]) / (2 * h) for e in np.eye(3)]])
    num_o = np.array([[(range_error(T.matrix(), X, os_ + h * e, d)[0]
                        - range_error(T.matrix(), X, os_ - h * e, d)[0]) / (2 * h) for e in np.eye(2)]])
    np.testing.assert_allclose(jp, num_p, atol=1e-8)
    np.testing.assert_allclose(jx, num_x, atol=1e-8)
    np.testing.assert_allclose(jo, num_o, atol=1e-8)


def test_range_augmented_estimates_offset_and_scale():
    net = synthetic_network(np.random.default_rng(7), 20, centroid_sigma_px=0.05, max_tilt_rad=np.deg2rad(60),
                            range_sigma_m=0.005, range_offset_m=0.04, range_scale=0.01)
    sol = bundle_adjust(net.observations, BundleOptions(centroid_sigma_px=0.05, use_ranges=True,
                                                        range_sigma_m=0.005))
    o, s = sol.range_offset_scale
    so, ss = sol.range_offset_scale_std
    assert abs(o - 0.04) <= 3 * so and abs(s - 0.01) <= 3 * ss
    assert np.nanstd(sol.range_residuals_m) == pytest.approx(0.005, rel=0.15)
    t = truth_vector(net)
    for n in TRUTH_KEYS:
        assert abs(sol.params[n] - t[n]) <= 3 * sol.std[n], n


def test_inner_constraint_covariance_removes_the_datum():
    from rimproc.calib.targets import LedBoard

    pts = LedBoard.default().points_m + np.random.default_rng(2).normal(0, 1e-3, (25, 3))
    rng = np.random.default_rng(3)
    a = rng.normal(size=(75, 75))
    cov = a @ a.T
    ci = inner_constraint_covariance(pts, cov)
    # a datum shift (translation) of all points has no variance left
    for axis in range(3):
        g = np.zeros(75)
        g[axis::3] = 1.0
        assert abs(g @ ci @ g) < 1e-8 * np.trace(cov)
    assert np.trace(ci) < np.trace(cov)


def test_points_json_roundtrip_and_bad_inputs():
    net = synthetic_network(np.random.default_rng(9), 6, centroid_sigma_px=0.05)
    doc = observations_to_mapping(net.observations)
    obs = observations_from_mapping(doc)
    np.testing.assert_array_equal(obs.uv_px, net.observations.uv_px)
    few = dict(doc, stations=doc["stations"][:3])
    with pytest.raises(InputError, match="at least 4"):
        observations_from_mapping(few, "p.json")
    bad = dict(doc, stations=[dict(doc["stations"][0], points={"99": [1, 2], **doc["stations"][0]["points"]})]
               + doc["stations"][1:])
    with pytest.raises(InputError, match="unknown target id '99'"):
        observations_from_mapping(bad, "p.json")
    # each station sees 6 other targets: 48 image coordinates for 9 + 24 + 72 - 7 unknowns
    thin = dict(doc, stations=[{"name": s["name"], "points": dict(list(s["points"].items())[6 * i:6 * i + 6])}
                               for i, s in enumerate(doc["stations"][:4])])
    with pytest.raises(InputError, match="under-determined"):
        observations_from_mapping(thin, "p.json")


def test_degenerate_network_is_an_input_error():
    from rimproc.calib.bundle.observations import Observations

    net = synthetic_network(np.random.default_rng(9), 6, centroid_sigma_px=0.05)
    o = net.observations
    m = o.station_index == 0
    same = Observations(o.image_size, o.target_ids, o.object_points_m, tuple(f"s{i}" for i in range(5)),
                        np.repeat(np.arange(5), m.sum()), np.tile(o.target_index[m], 5), np.tile(o.uv_px[m], (5, 1)))
    same.validate()
    with pytest.raises(InputError, match="under-determined|degenerate"):
        bundle_adjust(same)


def _similarity_residuals(a, b):
    """b - (s R a + t) after the least-squares similarity (Umeyama) that maps a onto b."""
    ma, mb = a.mean(axis=0), b.mean(axis=0)
    A, B = a - ma, b - mb
    U, S, Vt = np.linalg.svd(B.T @ A)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    s = np.trace(np.diag(S) @ D) / np.sum(A ** 2)
    return B - s * A @ R.T


def test_imperfect_board_is_adjusted_where_opencv_holds_it_fixed():
    # LEDs placed with 1 mm errors (x, y, z) about the nominal layout: the free network estimates
    # them, OpenCV keeps the nominal board and leaves the errors in its residuals.
    sigma = 0.02
    net = synthetic_network(np.random.default_rng(2), 35, centroid_sigma_px=sigma, max_tilt_rad=np.deg2rad(60),
                            point_error_m=0.001)
    sol = bundle_adjust(net.observations, BundleOptions(centroid_sigma_px=sigma))
    t = truth_vector(net)
    for n in TRUTH_KEYS:
        assert abs(sol.params[n] - t[n]) <= 3 * sol.std[n], n
    assert sol.reprojection_rms_px <= 1.2 * sigma
    assert sol.initial.reprojection_rms_px > 3 * sigma
    # adjusted points agree with the true board up to the datum, at their reported precision
    res = _similarity_residuals(sol.points_m, net.points_m)
    ratio = np.sqrt(np.mean(res ** 2)) / np.sqrt(np.mean(sol.point_std_m ** 2))
    assert 0.5 <= ratio <= 1.5, ratio


def test_range_custom_factor_linearisation_matches_numerical():
    import gtsam

    from rimproc.calib.bundle.range_factors import make_range_factor

    kp, kx, ko = gtsam.symbol("x", 0), gtsam.symbol("l", 0), gtsam.symbol("r", 0)
    sigma = 0.01
    f = make_range_factor(gtsam.noiseModel.Isotropic.Sigma(1, sigma), kp, kx, ko, 1.9)
    v = gtsam.Values()
    v.insert(kp, gtsam.Pose3(gtsam.Rot3.RzRyRx(-0.4, 0.3, 2.1), np.array([0.3, 0.2, 1.5])))
    v.insert(kx, np.array([-0.1, 0.2, 0.01]))
    v.insert(ko, np.array([0.02, -0.003]))
    A, b = f.linearize(v).jacobian()  # whitened [J_pose | J_point | J_os], b = -e / sigma
    assert b[0] == pytest.approx(-f.unwhitenedError(v)[0] / sigma)
    h = 1e-6
    num = []
    for key, dim in ((kp, 6), (kx, 3), (ko, 2)):
        for k in range(dim):
            d = np.zeros(dim)
            d[k] = h
            vp, vm = gtsam.Values(v), gtsam.Values(v)
            if key == kp:
                vp.update(key, v.atPose3(key).retract(d))
                vm.update(key, v.atPose3(key).retract(-d))
            elif key == kx:
                vp.update(key, v.atPoint3(key) + d)
                vm.update(key, v.atPoint3(key) - d)
            else:
                vp.update(key, v.atVector(key) + d)
                vm.update(key, v.atVector(key) - d)
            num.append((f.unwhitenedError(vp)[0] - f.unwhitenedError(vm)[0]) / (2 * h) / sigma)
    np.testing.assert_allclose(A.ravel(), num, atol=1e-6)


def test_non_planar_targets_from_points():
    # 3-D targets (3 cm out of plane) given with their true coordinates: OpenCV needs an
    # intrinsic guess there; the adjustment still recovers the camera exactly.
    from rimproc.calib.bundle.observations import Observations

    net = synthetic_network(np.random.default_rng(41), 20, centroid_sigma_px=0.0, max_tilt_rad=np.deg2rad(50),
                            point_error_m=0.03)
    o = net.observations
    obs = Observations(o.image_size, o.target_ids, net.points_m, o.station_names, o.station_index,
                       o.target_index, o.uv_px)
    sol = bundle_adjust(obs, BundleOptions(centroid_sigma_px=0.05))
    t = truth_vector(net)
    for n in TRUTH_KEYS:
        assert abs(sol.params[n] - t[n]) <= 1e-6 * abs(t[n]), n


def test_huber_kernel_bounds_gross_errors():
    # 6 centroids off by 1.5 px (30 sigma), as from a reflection next to an LED
    from rimproc.calib.bundle.observations import Observations

    sigma = 0.05
    net = synthetic_network(np.random.default_rng(13), 25, centroid_sigma_px=sigma, max_tilt_rad=np.deg2rad(60))
    o = net.observations
    uv = o.uv_px.copy()
    bad = np.random.default_rng(14).choice(len(uv), 6, replace=False)
    uv[bad] += [1.5, -1.0]
    obs = Observations(o.image_size, o.target_ids, o.object_points_m, o.station_names, o.station_index,
                       o.target_index, uv)
    robust = bundle_adjust(obs, BundleOptions(centroid_sigma_px=sigma))
    plain = bundle_adjust(obs, BundleOptions(centroid_sigma_px=sigma, huber_k=None))
    t = truth_vector(net)
    for n in TRUTH_KEYS:
        assert abs(robust.params[n] - t[n]) <= 3 * robust.std[n], n
    assert robust.sigma0 < 0.6 * plain.sigma0  # outliers weigh k|e| instead of e^2
    worst = np.argsort(np.linalg.norm(robust.residuals_px, axis=1))[-6:]
    assert set(worst) == set(bad)
