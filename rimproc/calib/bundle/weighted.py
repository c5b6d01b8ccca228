"""Self-calibrating bundle adjustment in GTSAM with the precision and significance of every parameter.

One shared ``Cal3DS2`` (fx, fy, s, u0, v0, k1, k2, p1, p2) through
``GeneralSFMFactor2Cal3DS2``, a ``Pose3`` per station (``T_board_cam``), a
``Point3`` per target held by weak priors at its nominal board coordinates
(free network, datum by the priors), Huber kernel, Levenberg-Marquardt;
``Marginals`` scaled by the a-posteriori variance factor. Optionally each
target's ToF range with an unknown offset and scale (range-augmented).

This module adjusts with a-priori weights (equal, or the detector's own
standard deviations); :mod:`rimproc.calib.bundle.vce` estimates the weights
as variance components on top of it, and
:func:`rimproc.calib.bundle.adjust.bundle_adjust` chooses between the two.

References
----------
Kahlmann, Remondino, Guillaume, sec. 3.2: self-calibrating bundle adjustment
of the SR-2 on 25 NIR LEDs from 35 stations; object-point precision
1.4 / 1.3 / 1.8 mm (x, y, depth), relative accuracy ~1:270 in plane and 1:120
in depth; only k1, k2 significant among the additional parameters.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from rimproc.calib.bundle.observations import Observations
from rimproc.calib.bundle.opencv_peer import OpenCVSolution, calibrate_opencv
from rimproc.calib.bundle.solution import (ADDITIONAL_PARAMETERS, CAL_NAMES, BundleOptions, BundleSolution,
                                           inner_constraint_covariance, robust_residual_sigma)
from rimproc.errors import InputError

__all__ = ["IMAGE_WEIGHTS", "adjust_with_fixed_weights"]

#: The accepted values of ``BundleOptions.image_weights``.
IMAGE_WEIGHTS = ("equal", "given", "components")


def _pose(T):
    import gtsam
    return gtsam.Pose3(gtsam.Rot3(T[:3, :3]), T[:3, 3])


def _Xk(j):
    import gtsam
    return gtsam.symbol("l", j)


def _Pk(i):
    import gtsam
    return gtsam.symbol("x", i)


def _Kk():
    import gtsam
    return gtsam.symbol("K", 0)


def _Rk():
    import gtsam
    return gtsam.symbol("r", 0)


@dataclass
class _Network:
    """The factor graph of one adjustment and what its evaluation needs."""

    graph: object
    values: object
    reproj: list
    seen: np.ndarray
    range_idx: np.ndarray


@dataclass
class _Estimate:
    """The optimised values and their unscaled marginal covariances."""

    result: object
    iterations: int
    cov_k: np.ndarray
    cov_x: np.ndarray
    cov_r: np.ndarray | None
    cov_all: np.ndarray | None
    red_num: np.ndarray | None


def adjust_with_fixed_weights(obs: Observations, options: BundleOptions = BundleOptions(),
                              initial: OpenCVSolution | None = None) -> BundleSolution:
    """Self-calibrating bundle adjustment with a-priori image weights ("equal" or "given").

    Parameters
    ----------
    obs : Observations
        Validated observations (``obs.validate()``), N image points on S stations.
    options : BundleOptions
        ``image_weights="components"`` is treated as "given" here.
    initial : OpenCVSolution, optional
        Initial values; default :func:`calibrate_opencv` on ``obs``.

    Returns
    -------
    BundleSolution

    Raises
    ------
    InputError
        Under-determined network (singular normal equations), or no ranges
        with ``use_ranges``.

    Notes
    -----
    Observation equations ``u_ij = pi(K, T_board_cam_i^-1 X_j) + v_ij`` with
    ``pi`` the Cal3DS2 projection (Brown-Conrady, OpenCV's k1, k2, p1, p2) and
    weights ``1 / sigma_c^2``; priors ``X_j ~ N(X_j^0, sigma_X^2 I)``.
    A-posteriori variance factor ``sigma0^2 = v'Pv / r`` over image (and range)
    residuals, Huber weights included, with ``r = n - u + 7`` (the priors act
    as the datum of the free network); every covariance from GTSAM's
    ``Marginals`` is multiplied by ``sigma0^2``. Significance of an additional
    parameter p: ``|p| / sigma_p > t_{1 - alpha/2, r}``.

    Range-augmented: ``d_ij = (1 + s) |X_j - C_i| + o + e_ij``; with
    ``estimate_range_sigma`` the ranges are re-weighted (variance components)
    until their group factor ``v_r'P_r v_r / r_r`` (``r_r`` = sum of their
    redundancy numbers) equals the images'. The scale s is confounded with
    the network scale, which only the point priors (the board's nominal size)
    fix, so its standard deviation reflects ``point_prior_sigma_m``.
    """
    if options.image_weights not in IMAGE_WEIGHTS:
        raise ValueError(f"unknown image_weights {options.image_weights!r}")
    weighted = obs.uv_sigma_px is not None and options.image_weights != "equal"
    if options.use_ranges and options.estimate_range_sigma:
        return _with_estimated_range_sigma(obs, options, initial)
    for name in options.fixed:
        if name not in ADDITIONAL_PARAMETERS:
            raise ValueError(f"only additional parameters can be fixed, not {name!r}")
    if options.use_ranges and (obs.range_m is None or not np.any(np.isfinite(obs.range_m))):
        raise InputError("range-augmented adjustment asked for, but the observations carry no ranges")
    import gtsam  # noqa: F401  (loaded before the clock starts: ``seconds`` times the adjustment only)

    t_start = time.perf_counter()
    init = initial if initial is not None else calibrate_opencv(obs)
    # relative standard deviation of each observation (1: the reference observation)
    # (observations without an estimate of their own get the median's)
    rel = np.ones(obs.num_observations)
    if weighted:
        given = np.asarray(obs.uv_sigma_px, float)
        ref = float(np.median(given[np.isfinite(given)]))
        rel = np.where(np.isfinite(given), given, ref) / ref
    sigma_c = options.centroid_sigma_px
    if sigma_c is None:
        sigma_c = robust_residual_sigma(obs, init, rel)
    net = _build_network(obs, options, init, sigma_c * rel if weighted else None, sigma_c)
    est = _optimize(obs, options, net)
    sol = _evaluate(obs, options, net, est, sigma_c, rel)
    return dataclasses.replace(sol, seconds=time.perf_counter() - t_start, initial=init,
                               image_sigma_px=sigma_c * rel if weighted else None)


def _with_estimated_range_sigma(obs: Observations, options: BundleOptions,
                                initial: OpenCVSolution | None) -> BundleSolution:
    """Re-adjust with the ranges re-weighted by their own variance component until it settles."""
    t0 = time.perf_counter()
    opts = dataclasses.replace(options, estimate_range_sigma=False)
    init = initial
    for _ in range(3):
        sol = adjust_with_fixed_weights(obs, opts, init)
        init = sol.initial
        res = sol.range_residuals_m[np.isfinite(sol.range_residuals_m)]
        # variance components: each group's v'Pv over its share of the redundancy
        s0_img = np.sqrt(max(sol.vpv_image, 1e-300) / max(sol.redundancy - sol.range_redundancy, 1e-9))
        sigma_r = float(np.sqrt(np.sum(res ** 2) / max(sol.range_redundancy, 1e-9)) / s0_img)
        sigma_r = max(sigma_r, 1e-6)
        if abs(sigma_r / opts.range_sigma_m - 1.0) < 0.02:
            break
        opts = dataclasses.replace(opts, range_sigma_m=sigma_r)
    return dataclasses.replace(sol, seconds=time.perf_counter() - t0)


def _pixel_noise(sigma_px: float, huber_k: float | None):
    import gtsam

    base = gtsam.noiseModel.Isotropic.Sigma(2, sigma_px)
    return (gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(huber_k), base)
            if huber_k else base)


def _build_network(obs: Observations, options: BundleOptions, init: OpenCVSolution,
                   sigma_px: np.ndarray | None, sigma_c: float) -> _Network:
    """Factors and initial values: image points, point priors, calibration (fixed parameters), ranges.

    ``sigma_px`` is each observation's standard deviation (None: ``sigma_c`` for all).
    """
    import gtsam

    graph = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()
    Kk, Rk = _Kk(), _Rk()
    shared_noise = _pixel_noise(sigma_c, options.huber_k)
    reproj = []
    for n in range(obs.num_observations):
        noise = _pixel_noise(sigma_px[n], options.huber_k) if sigma_px is not None else shared_noise
        f = gtsam.GeneralSFMFactor2Cal3DS2(obs.uv_px[n], noise, _Pk(int(obs.station_index[n])),
                                           _Xk(int(obs.target_index[n])), Kk)
        graph.add(f)
        reproj.append(f)
    seen = np.unique(obs.target_index)
    prior_noise = gtsam.noiseModel.Isotropic.Sigma(3, options.point_prior_sigma_m)
    for j in seen:
        graph.add(gtsam.PriorFactorPoint3(_Xk(int(j)), obs.object_points_m[j], prior_noise))
        values.insert(_Xk(int(j)), obs.object_points_m[j].astype(float))
    for i in range(obs.num_stations):
        values.insert(_Pk(i), _pose(init.T_board_cam[i]))
    p0 = init.params
    cal0 = {"fx": p0["fx"], "fy": p0["fy"], "skew": 0.0, "cx": p0["cx"], "cy": p0["cy"],
            "k1": p0["k1"], "k2": p0["k2"], "p1": p0["p1"], "p2": p0["p2"]}
    for name in options.fixed:
        cal0[name] = 0.0
    values.insert(Kk, gtsam.Cal3DS2(np.array([cal0[n] for n in CAL_NAMES], float)))
    if options.fixed:
        prec = np.array([options.fixed_sigma ** -2 if n in options.fixed else 0.0 for n in CAL_NAMES])
        graph.add(gtsam.PriorFactorCal3DS2(Kk, gtsam.Cal3DS2(np.array([cal0[n] for n in CAL_NAMES], float)),
                                           gtsam.noiseModel.Diagonal.Precisions(prec)))
    range_idx = np.zeros(0, dtype=int)
    if options.use_ranges:
        from rimproc.calib.bundle.range_factors import make_range_factor
        rnoise = gtsam.noiseModel.Isotropic.Sigma(1, options.range_sigma_m)
        if options.huber_k:
            rnoise = gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(options.huber_k),
                                                    rnoise)
        range_idx = np.flatnonzero(np.isfinite(obs.range_m))
        for n in range_idx:
            graph.add(make_range_factor(rnoise, _Pk(int(obs.station_index[n])), _Xk(int(obs.target_index[n])), Rk,
                                        float(obs.range_m[n])))
        values.insert(Rk, np.zeros(2))
    return _Network(graph=graph, values=values, reproj=reproj, seen=seen, range_idx=range_idx)


def _optimize(obs: Observations, options: BundleOptions, net: _Network) -> _Estimate:
    """Levenberg-Marquardt and the marginal covariances the solution reports (unscaled)."""
    import gtsam

    Kk, Rk = _Kk(), _Rk()
    seen = net.seen
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(options.max_iterations)
    params.setRelativeErrorTol(options.relative_error_tol)
    params.setlambdaInitial(options.lambda_initial)
    params.setLinearSolverType(options.linear_solver)
    params.setAbsoluteErrorTol(1e-20)
    params.setVerbosityLM("SILENT")
    optimizer = gtsam.LevenbergMarquardtOptimizer(net.graph, net.values, params)
    try:
        result = optimizer.optimize()
        marginals = gtsam.Marginals(net.graph, result)
        cov_k = np.array(marginals.marginalCovariance(Kk))
        keys = gtsam.KeyVector([_Xk(int(j)) for j in seen])
        cov_x = np.array(marginals.jointMarginalCovariance(keys).fullMatrix())
        cov_r = np.array(marginals.marginalCovariance(Rk)) if options.use_ranges else None
        cov_all = None
        red_num = _image_redundancy(obs, net.reproj, result, marginals, seen) \
            if options.redundancy_numbers else None
        if options.use_ranges:
            all_keys = gtsam.KeyVector([_Pk(i) for i in range(obs.num_stations)] + [_Xk(int(j)) for j in seen]
                                       + [Rk])
            cov_all = np.array(marginals.jointMarginalCovariance(all_keys).fullMatrix())
    except RuntimeError:
        raise InputError("under-determined network: the adjustment's normal equations are singular") from None
    if not (np.all(np.isfinite(cov_k)) and np.all(np.linalg.eigvalsh(cov_k) > 0)):
        raise InputError("under-determined network: the calibration's covariance is not positive definite")
    return _Estimate(result=result, iterations=int(optimizer.iterations()), cov_k=cov_k, cov_x=cov_x,
                     cov_r=cov_r, cov_all=cov_all, red_num=red_num)


def _huber_weights(e: np.ndarray, k: float | None) -> np.ndarray:
    return np.ones_like(e) if not k else np.where(e <= k, 1.0, k / np.maximum(e, 1e-300))


def _evaluate(obs: Observations, options: BundleOptions, net: _Network, est: _Estimate,
              sigma_c: float, rel: np.ndarray) -> BundleSolution:
    """Residuals, the a-posteriori variance factor (Huber weights included), scaled precisions and tests.

    The solution's ``seconds``, ``initial`` and ``image_sigma_px`` are left for the caller to set.
    """
    from scipy import stats

    result, seen, range_idx = est.result, net.seen, net.range_idx
    Pk, Xk, Rk = _Pk, _Xk, _Rk()
    resid = np.array([f.unwhitenedError(result) for f in net.reproj])  # projected - measured [px]
    e_norm = np.linalg.norm(resid, axis=1) / (sigma_c * rel)
    k = options.huber_k
    w = _huber_weights(e_norm, k)
    vpv = float(np.sum(w * e_norm ** 2))
    vpv_image = vpv
    range_res = None
    range_redundancy = 0.0
    if options.use_ranges:
        range_res = np.full(obs.num_observations, np.nan)
        os_est = result.atVector(Rk)
        for n in range_idx:
            T = result.atPose3(Pk(int(obs.station_index[n]))).matrix()
            X = result.atPoint3(Xk(int(obs.target_index[n])))
            range_res[n] = float(np.linalg.norm(X - T[:3, 3]) * (1 + os_est[1]) + os_est[0] - obs.range_m[n])
        er = np.abs(range_res[range_idx]) / options.range_sigma_m
        wr = _huber_weights(er, k)
        vpv += float(np.sum(wr * er ** 2))
        range_redundancy = _range_redundancy(obs, range_idx, result, est.cov_all, seen,
                                             wr / options.range_sigma_m ** 2)
    n_obs = 2 * obs.num_observations + len(range_idx) + len(options.fixed)
    n_unk = 9 + 6 * obs.num_stations + 3 * len(seen) + (2 if options.use_ranges else 0)
    redundancy = n_obs - n_unk + 7
    if redundancy <= 0:
        raise InputError(f"under-determined network: redundancy {redundancy}")
    s0sq = vpv / redundancy
    cal = result.atCal3DS2(_Kk()).vector()
    cov = est.cov_k * s0sq
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    free = np.array([n not in options.fixed for n in CAL_NAMES])
    std = np.where(free, std, 0.0)
    estimate = np.where(free, cal, 0.0)
    corr = np.zeros((9, 9))
    fi = np.flatnonzero(free)
    corr[np.ix_(fi, fi)] = cov[np.ix_(fi, fi)] / np.outer(std[fi], std[fi])
    t_crit = float(stats.t.ppf(1.0 - options.significance_level / 2.0, redundancy))
    names = list(CAL_NAMES)
    tstat, significant = {}, []
    for name in ADDITIONAL_PARAMETERS:
        i = names.index(name)
        if name in options.fixed:
            tstat[name] = float("nan")
            continue
        tstat[name] = float(abs(estimate[i]) / std[i])
        if tstat[name] > t_crit:
            significant.append(name)

    points = np.array(obs.object_points_m, float).copy()
    for j in seen:
        points[j] = result.atPoint3(Xk(int(j)))
    cov_inner = inner_constraint_covariance(points[seen], est.cov_x * s0sq)
    pstd = np.full((obs.num_targets, 3), np.nan)
    pstd[seen] = np.sqrt(np.clip(np.diag(cov_inner), 0.0, None)).reshape(-1, 3)
    op_std = np.sqrt(np.nanmean(pstd[seen] ** 2, axis=0))
    extent = float(np.max(np.ptp(points[seen], axis=0)))
    poses = np.array([result.atPose3(Pk(i)).matrix() for i in range(obs.num_stations)])
    ros = ros_std = None
    if options.use_ranges:
        ros = np.array(result.atVector(Rk), float)
        ros_std = np.sqrt(np.clip(np.diag(est.cov_r * s0sq), 0.0, None))
    return BundleSolution(
        params={n: float(v) for n, v in zip(CAL_NAMES, estimate)},
        std={n: float(v) for n, v in zip(CAL_NAMES, std)},
        covariance=cov, correlation=corr, t_statistic=tstat, t_critical=t_crit,
        significant=tuple(significant), fixed=tuple(options.fixed),
        sigma0=float(np.sqrt(s0sq)), sigma0_px=float(np.sqrt(s0sq) * sigma_c), redundancy=int(redundancy),
        residuals_px=resid, reprojection_rms_px=float(np.sqrt(np.mean(resid ** 2))),
        station_rms_px=np.sqrt(np.bincount(obs.station_index, np.sum(resid ** 2, axis=1), obs.num_stations)
                               / np.maximum(2 * np.bincount(obs.station_index, minlength=obs.num_stations), 1)),
        T_board_cam=poses, points_m=points, point_std_m=pstd, object_point_std_m=op_std,
        relative_accuracy=extent / op_std, range_offset_scale=ros, range_offset_scale_std=ros_std,
        range_residuals_m=range_res, range_sigma_m=options.range_sigma_m if options.use_ranges else None,
        range_redundancy=float(range_redundancy), vpv_image=vpv_image,
        iterations=est.iterations, seconds=0.0, initial=None, image_redundancy=est.red_num)


def _image_redundancy(obs, reproj, result, marginals, seen) -> np.ndarray:
    """Redundancy number of each image observation, ``2 - tr(A_n C A_n^T)``.

    ``A_n`` is the factor's whitened (robust-weighted) Jacobian with respect
    to its pose, point and calibration at the solution, ``C`` the unscaled
    joint covariance of those variables.
    """
    import gtsam

    Pk, Xk, Kk = _Pk, _Xk, _Kk()
    S = obs.num_stations
    keys = [Pk(i) for i in range(S)] + [Xk(int(j)) for j in seen] + [Kk]
    C = np.array(marginals.jointMarginalCovariance(gtsam.KeyVector(keys)).fullMatrix())
    point_at = {int(j): 6 * S + 3 * k for k, j in enumerate(seen)}
    k_at = 6 * S + 3 * len(seen)
    out = np.empty(len(reproj))
    for n, f in enumerate(reproj):
        A, _ = f.linearize(result).jacobian()
        i, j = int(obs.station_index[n]), int(obs.target_index[n])
        idx = np.r_[6 * i:6 * i + 6, point_at[j]:point_at[j] + 3, k_at:k_at + 9]
        out[n] = 2.0 - float(np.trace(A @ C[np.ix_(idx, idx)] @ A.T))
    return out


def _range_redundancy(obs, range_idx, result, cov_all, seen, weights) -> float:
    """Sum over the ranges of the redundancy numbers ``r_i = 1 - p_i J_i C J_i^T``.

    ``C`` is the (a-priori, unscaled) joint covariance of poses, points and
    the range offset/scale; ``J_i`` the range's Jacobian; ``p_i`` its weight.
    """
    from rimproc.calib.bundle.range_factors import range_error

    Pk, Xk, Rk = _Pk, _Xk, _Rk()
    S = obs.num_stations
    pos = {int(j): 6 * S + 3 * k for k, j in enumerate(seen)}
    o = 6 * S + 3 * len(seen)
    os_ = result.atVector(Rk)
    total = 0.0
    for n, p in zip(range_idx, weights):
        i, j = int(obs.station_index[n]), int(obs.target_index[n])
        T = result.atPose3(Pk(i)).matrix()
        X = result.atPoint3(Xk(j))
        _, jp, jx, jo = range_error(T, X, os_, float(obs.range_m[n]), want_jacobians=True)
        idx = np.r_[6 * i:6 * i + 6, pos[j]:pos[j] + 3, o:o + 2]
        J = np.hstack([jp, jx, jo])[0]
        total += 1.0 - p * float(J @ cov_all[np.ix_(idx, idx)] @ J)
    return total
