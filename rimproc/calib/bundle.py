"""Self-calibrating bundle adjustment in GTSAM with the precision and significance of every parameter.

One shared ``Cal3DS2`` (fx, fy, s, u0, v0, k1, k2, p1, p2) through
``GeneralSFMFactor2Cal3DS2``, a ``Pose3`` per station (``T_board_cam``), a
``Point3`` per target held by weak priors at its nominal board coordinates
(free network, datum by the priors), Huber kernel, Levenberg-Marquardt;
``Marginals`` scaled by the a-posteriori variance factor. Optionally each
target's ToF range with an unknown offset and scale (range-augmented).

References
----------
Kahlmann, Remondino, Guillaume, sec. 3.2: self-calibrating bundle adjustment
of the SR-2 on 25 NIR LEDs from 35 stations; object-point precision
1.4 / 1.3 / 1.8 mm (x, y, depth), relative accuracy ~1:270 in plane and 1:120
in depth; only k1, k2 significant among the additional parameters.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from rimproc.calib.bundle_obs import Observations
from rimproc.calib.bundle_opencv import OpenCVSolution, calibrate_opencv
from rimproc.errors import InputError
from rimproc.model import Distortion, Intrinsics

__all__ = ["BundleOptions", "BundleSolution", "bundle_adjust", "CAL_NAMES", "ADDITIONAL_PARAMETERS",
           "inner_constraint_covariance"]

#: Cal3DS2 vector order (tangent space is the plain parameter vector).
CAL_NAMES = ("fx", "fy", "skew", "cx", "cy", "k1", "k2", "p1", "p2")
#: The additional parameters whose significance is tested.
ADDITIONAL_PARAMETERS = ("k1", "k2", "p1", "p2", "skew")


@dataclass(frozen=True)
class BundleOptions:
    """Settings of the adjustment.

    Attributes
    ----------
    centroid_sigma_px : float or None
        A-priori standard deviation of a centroid coordinate [px]; only sets
        the weights' scale and so the Huber threshold (the covariances are
        rescaled by the a-posteriori variance factor). None: estimated robustly
        (1.4826 MAD) from the OpenCV initial solution's residuals.
    point_prior_sigma_m : float
        Weak prior on each target at its nominal coordinate [m] (datum).
        3 mm: with 10 mm GTSAM finds the normal equations of flat-fielded
        rendered fields (image sigmas of a few thousandths of a pixel)
        indeterminate; 1 and 3 mm give the same solution there, so the
        priors still fix no more than the datum.
    huber_k : float or None
        Huber threshold in units of sigma (of the 2-D whitened residual norm);
        None: plain least squares.
    fixed : tuple of str
        Additional parameters (of ADDITIONAL_PARAMETERS) held at zero by a
        strong prior.
    fixed_sigma : float
        Standard deviation of that strong prior (parameter units).
    use_ranges : bool
        Add the observations' ranges with an unknown offset and scale.
    range_sigma_m : float
        A-priori standard deviation of a range [m].
    estimate_range_sigma : bool
        Re-weight the ranges by their own a-posteriori precision (two
        variance-component iterations) so that one variance factor fits both
        observation groups.
    max_iterations : int
    relative_error_tol : float
        Levenberg-Marquardt stops when the error decreases by less than this fraction.
    lambda_initial : float
        Initial damping (small: the OpenCV initial values are close).
    linear_solver : str
        GTSAM linear solver type.
    significance_level : float
        Two-sided level of the t-test of each additional parameter.
    image_weights : {"equal", "given", "components"}
        How the image coordinates are weighted. "equal" (default): alike.
        "given": by the detector's own standard deviations
        (``Observations.uv_sigma_px``; their ratios only, the variance factor
        sets the scale; NaN entries get the median). "components": by the
        real precision those translate into, estimated as variance components
        (:mod:`rimproc.calib.bundle_vce`). Equal is the default: on six
        rendered SR-2 units (``benchmarks/geometry_units.py``) "components"
        errs less on every parameter but puts fx and fy 1.0-1.9 of its own
        sigmas low on all six, a common bias not yet understood.
    redundancy_numbers : bool
        Also compute each image observation's redundancy number
        (``BundleSolution.image_redundancy``; one joint marginal more).
    """

    centroid_sigma_px: float | None = None
    point_prior_sigma_m: float = 0.003
    huber_k: float | None = 3.0
    fixed: tuple[str, ...] = ()
    fixed_sigma: float = 1e-7
    use_ranges: bool = False
    range_sigma_m: float = 0.01
    estimate_range_sigma: bool = True
    max_iterations: int = 100
    relative_error_tol: float = 1e-10
    lambda_initial: float = 1e-5
    linear_solver: str = "MULTIFRONTAL_CHOLESKY"
    significance_level: float = 0.05
    image_weights: str = "equal"
    redundancy_numbers: bool = False


@dataclass(frozen=True)
class BundleSolution:
    """Result of :func:`bundle_adjust`.

    Attributes
    ----------
    params, std : dict name -> float
        Estimates and a-posteriori standard deviations of CAL_NAMES
        (fixed parameters: 0 and 0).
    covariance : (9, 9) float
        Scaled covariance of the calibration in CAL_NAMES order.
    correlation : (9, 9) float
        Correlation matrix of the same (0 for fixed parameters).
    t_statistic : dict name -> float
        |estimate| / std for ADDITIONAL_PARAMETERS (NaN when fixed).
    t_critical : float
        Two-sided Student-t quantile at ``significance_level``.
    significant, fixed : tuple of str
    sigma0 : float
        A-posteriori standard deviation of unit weight (sqrt(v'Pv / r)).
    sigma0_px : float
        The same in pixels (sigma0 * a-priori centroid sigma).
    redundancy : int
        r = observations - unknowns + 7 (datum defect of the free network).
    residuals_px : (N, 2) float
        Projected minus measured image coordinates.
    reprojection_rms_px : float
        RMS over all 2N image coordinates [px].
    station_rms_px : (S,) float
        The same per station (a station far above the rest points at a
        misidentified or disturbed image).
    T_board_cam : (S, 4, 4) float
    points_m : (K, 3) float
        Adjusted targets (board frame).
    point_std_m : (K, 3) float
        Their standard deviations in x, y (board plane) and z (board normal =
        depth), inner-constraint datum (S-transformation of the joint
        covariance onto the minimum-trace solution).
    object_point_std_m : (3,) float
        RMS over targets of ``point_std_m``.
    relative_accuracy : (3,) float
        N of 1:N = board extent / ``object_point_std_m``.
    range_offset_scale, range_offset_scale_std : (2,) float or None
        Range offset [m] and scale, with std (range-augmented only).
    range_residuals_m : (N,) float or None
    range_sigma_m : float or None
        Range precision the solution weighted the ranges with [m].
    range_redundancy : float
        Sum of the redundancy numbers ``1 - h_ii`` of the ranges (0 without ranges).
    vpv_image : float
        v'Pv of the image residuals (a-priori weights, Huber included).
    iterations : int
    seconds : float
        Wall time of optimisation and marginals.
    initial : OpenCVSolution
        The OpenCV solution used as initial values.
    image_redundancy : (N,) float or None
        Redundancy number of each image observation (its two coordinates'
        share of the redundancy, ``tr(I - A_n C A_n^T)`` with the whitened
        design block ``A_n`` and the unscaled covariance ``C``); only with
        ``redundancy_numbers``.
    image_sigma_px : (N,) float or None
        Standard deviation each observation was weighted with [px] (a-priori,
        before the variance factor); None with equal weights.
    variance_components : dict or None
        The image observations' variance components when they were
        estimated (:func:`rimproc.calib.bundle_vce.adjust_with_variance_components`).
    """

    params: dict
    std: dict
    covariance: np.ndarray
    correlation: np.ndarray
    t_statistic: dict
    t_critical: float
    significant: tuple[str, ...]
    fixed: tuple[str, ...]
    sigma0: float
    sigma0_px: float
    redundancy: int
    residuals_px: np.ndarray
    reprojection_rms_px: float
    station_rms_px: np.ndarray
    T_board_cam: np.ndarray
    points_m: np.ndarray
    point_std_m: np.ndarray
    object_point_std_m: np.ndarray
    relative_accuracy: np.ndarray
    range_offset_scale: np.ndarray | None
    range_offset_scale_std: np.ndarray | None
    range_residuals_m: np.ndarray | None
    range_sigma_m: float | None
    range_redundancy: float
    vpv_image: float
    iterations: int
    seconds: float
    initial: OpenCVSolution = field(repr=False)
    image_redundancy: np.ndarray | None = None
    image_sigma_px: np.ndarray | None = None
    variance_components: dict | None = None

    @property
    def intrinsics(self) -> Intrinsics:
        p = self.params
        return Intrinsics(p["fx"], p["fy"], p["cx"], p["cy"], p["skew"])

    @property
    def distortion(self) -> Distortion:
        p = self.params
        return Distortion(k1=p["k1"], k2=p["k2"], p1=p["p1"], p2=p["p2"])

    @property
    def vector(self) -> np.ndarray:
        """Estimates in CAL_NAMES order."""
        return np.array([self.params[n] for n in CAL_NAMES])


def inner_constraint_covariance(points_m: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """S-transform a point covariance onto the inner-constraint (minimum-trace) datum.

    Parameters
    ----------
    points_m : (K, 3) float
        Point coordinates [m] (the approximate values of the Helmert matrix).
    cov : (3K, 3K) float
        Their joint covariance in any datum.

    Returns
    -------
    (3K, 3K) float
        ``P cov P^T`` with ``P = I - G (G^T G)^-1 G^T`` and G the 3K x 7
        Helmert matrix (3 translations, 3 rotations, 1 scale) at the centred
        points: the covariance freed of the datum's 7 degrees of freedom.
    """
    pts = np.asarray(points_m, float)
    c = pts - pts.mean(axis=0)
    K = len(pts)
    G = np.zeros((3 * K, 7))
    for j, (x, y, z) in enumerate(c):
        G[3 * j:3 * j + 3, 0:3] = np.eye(3)
        G[3 * j:3 * j + 3, 3:6] = [[0, z, -y], [-z, 0, x], [y, -x, 0]]
        G[3 * j:3 * j + 3, 6] = (x, y, z)
    P = np.eye(3 * K) - G @ np.linalg.solve(G.T @ G, G.T)
    return P @ cov @ P.T


def _pose(T):
    import gtsam
    return gtsam.Pose3(gtsam.Rot3(T[:3, :3]), T[:3, 3])


def bundle_adjust(obs: Observations, options: BundleOptions = BundleOptions(),
                  initial: OpenCVSolution | None = None) -> BundleSolution:
    """Self-calibrating bundle adjustment of a network of stations on planar or 3-D targets.

    Parameters
    ----------
    obs : Observations
        Validated observations (``obs.validate()``), N image points on S stations.
    options : BundleOptions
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
    if options.image_weights not in ("equal", "given", "components"):
        raise ValueError(f"unknown image_weights {options.image_weights!r}")
    weighted = obs.uv_sigma_px is not None and options.image_weights != "equal"
    if weighted and options.image_weights == "components":
        from rimproc.calib.bundle_vce import adjust_with_variance_components
        return adjust_with_variance_components(obs, options, initial)
    if options.use_ranges and options.estimate_range_sigma:
        import dataclasses

        t0 = time.perf_counter()
        opts = dataclasses.replace(options, estimate_range_sigma=False)
        init = initial
        for _ in range(3):
            sol = bundle_adjust(obs, opts, init)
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
    import gtsam
    from scipy import stats

    for name in options.fixed:
        if name not in ADDITIONAL_PARAMETERS:
            raise ValueError(f"only additional parameters can be fixed, not {name!r}")
    if options.use_ranges and (obs.range_m is None or not np.any(np.isfinite(obs.range_m))):
        raise InputError("range-augmented adjustment asked for, but the observations carry no ranges")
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

    Xk = lambda j: gtsam.symbol("l", j)  # noqa: E731
    Pk = lambda i: gtsam.symbol("x", i)  # noqa: E731
    Kk = gtsam.symbol("K", 0)
    Rk = gtsam.symbol("r", 0)

    graph = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()

    def pixel_noise(sigma_px: float):
        base = gtsam.noiseModel.Isotropic.Sigma(2, sigma_px)
        return (gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(options.huber_k), base)
                if options.huber_k else base)

    shared_noise = pixel_noise(sigma_c)
    reproj = []
    for n in range(obs.num_observations):
        noise = pixel_noise(sigma_c * rel[n]) if weighted else shared_noise
        f = gtsam.GeneralSFMFactor2Cal3DS2(obs.uv_px[n], noise, Pk(int(obs.station_index[n])),
                                           Xk(int(obs.target_index[n])), Kk)
        graph.add(f)
        reproj.append(f)
    seen = np.unique(obs.target_index)
    prior_noise = gtsam.noiseModel.Isotropic.Sigma(3, options.point_prior_sigma_m)
    for j in seen:
        graph.add(gtsam.PriorFactorPoint3(Xk(int(j)), obs.object_points_m[j], prior_noise))
        values.insert(Xk(int(j)), obs.object_points_m[j].astype(float))
    for i in range(obs.num_stations):
        values.insert(Pk(i), _pose(init.T_board_cam[i]))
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
        from rimproc.calib.bundle_range import make_range_factor
        rnoise = gtsam.noiseModel.Isotropic.Sigma(1, options.range_sigma_m)
        if options.huber_k:
            rnoise = gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(options.huber_k),
                                                    rnoise)
        range_idx = np.flatnonzero(np.isfinite(obs.range_m))
        for n in range_idx:
            graph.add(make_range_factor(rnoise, Pk(int(obs.station_index[n])), Xk(int(obs.target_index[n])), Rk,
                                        float(obs.range_m[n])))
        values.insert(Rk, np.zeros(2))

    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(options.max_iterations)
    params.setRelativeErrorTol(options.relative_error_tol)
    params.setlambdaInitial(options.lambda_initial)
    params.setLinearSolverType(options.linear_solver)
    params.setAbsoluteErrorTol(1e-20)
    params.setVerbosityLM("SILENT")
    optimizer = gtsam.LevenbergMarquardtOptimizer(graph, values, params)
    try:
        result = optimizer.optimize()
        marginals = gtsam.Marginals(graph, result)
        cov_k = np.array(marginals.marginalCovariance(Kk))
        keys = gtsam.KeyVector([Xk(int(j)) for j in seen])
        cov_x = np.array(marginals.jointMarginalCovariance(keys).fullMatrix())
        cov_r = np.array(marginals.marginalCovariance(Rk)) if options.use_ranges else None
        cov_all = None
        red_num = _image_redundancy(obs, reproj, result, marginals, seen, Pk, Xk, Kk) \
            if options.redundancy_numbers else None
        if options.use_ranges:
            all_keys = gtsam.KeyVector([Pk(i) for i in range(obs.num_stations)] + [Xk(int(j)) for j in seen] + [Rk])
            cov_all = np.array(marginals.jointMarginalCovariance(all_keys).fullMatrix())
    except RuntimeError:
        raise InputError("under-determined network: the adjustment's normal equations are singular") from None
    if not (np.all(np.isfinite(cov_k)) and np.all(np.linalg.eigvalsh(cov_k) > 0)):
        raise InputError("under-determined network: the calibration's covariance is not positive definite")

    # Residuals and the a-posteriori variance factor (Huber weights included).
    resid = np.array([f.unwhitenedError(result) for f in reproj])  # projected - measured [px]
    e_norm = np.linalg.norm(resid, axis=1) / (sigma_c * rel)
    k = options.huber_k
    w = np.ones_like(e_norm) if not k else np.where(e_norm <= k, 1.0, k / np.maximum(e_norm, 1e-300))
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
        wr = np.ones_like(er) if not k else np.where(er <= k, 1.0, k / np.maximum(er, 1e-300))
        vpv += float(np.sum(wr * er ** 2))
        range_redundancy = _range_redundancy(obs, range_idx, result, cov_all, seen, wr / options.range_sigma_m ** 2,
                                             Pk, Xk, Rk)
    n_obs = 2 * obs.num_observations + len(range_idx) + len(options.fixed)
    n_unk = 9 + 6 * obs.num_stations + 3 * len(seen) + (2 if options.use_ranges else 0)
    redundancy = n_obs - n_unk + 7
    if redundancy <= 0:
        raise InputError(f"under-determined network: redundancy {redundancy}")
    s0sq = vpv / redundancy
    cal = result.atCal3DS2(Kk).vector()
    cov = cov_k * s0sq
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    free = np.array([n not in options.fixed for n in CAL_NAMES])
    std = np.where(free, std, 0.0)
    est = np.where(free, cal, 0.0)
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
        tstat[name] = float(abs(est[i]) / std[i])
        if tstat[name] > t_crit:
            significant.append(name)

    points = np.array(obs.object_points_m, float).copy()
    for j in seen:
        points[j] = result.atPoint3(Xk(int(j)))
    cov_inner = inner_constraint_covariance(points[seen], cov_x * s0sq)
    pstd = np.full((obs.num_targets, 3), np.nan)
    pstd[seen] = np.sqrt(np.clip(np.diag(cov_inner), 0.0, None)).reshape(-1, 3)
    op_std = np.sqrt(np.nanmean(pstd[seen] ** 2, axis=0))
    extent = float(np.max(np.ptp(points[seen], axis=0)))
    poses = np.array([result.atPose3(Pk(i)).matrix() for i in range(obs.num_stations)])
    ros = ros_std = None
    if options.use_ranges:
        ros = np.array(result.atVector(Rk), float)
        ros_std = np.sqrt(np.clip(np.diag(cov_r * s0sq), 0.0, None))
    seconds = time.perf_counter() - t_start
    return BundleSolution(
        params={n: float(v) for n, v in zip(CAL_NAMES, est)},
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
        iterations=int(optimizer.iterations()), seconds=seconds, initial=init, image_redundancy=red_num,
        image_sigma_px=sigma_c * rel if weighted else None)


def _image_redundancy(obs, reproj, result, marginals, seen, Pk, Xk, Kk) -> np.ndarray:
    """Redundancy number of each image observation, ``2 - tr(A_n C A_n^T)``.

    ``A_n`` is the factor's whitened (robust-weighted) Jacobian with respect
    to its pose, point and calibration at the solution, ``C`` the unscaled
    joint covariance of those variables.
    """
    import gtsam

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


def _range_redundancy(obs, range_idx, result, cov_all, seen, weights, Pk, Xk, Rk) -> float:
    """Sum over the ranges of the redundancy numbers ``r_i = 1 - p_i J_i C J_i^T``.

    ``C`` is the (a-priori, unscaled) joint covariance of poses, points and
    the range offset/scale; ``J_i`` the range's Jacobian; ``p_i`` its weight.
    """
    from rimproc.calib.bundle_range import range_error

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


def robust_residual_sigma(obs: Observations, init: OpenCVSolution, rel: np.ndarray | None = None) -> float:
    """1.4826 MAD of the initial solution's residual coordinates [px], each divided by its ``rel`` (N,)."""
    res = _opencv_residuals(obs, init)
    if rel is not None:
        res = res / np.repeat(rel, 2)
    return max(float(1.4826 * np.median(np.abs(res - np.median(res)))), 1e-6)


def _opencv_residuals(obs: Observations, init: OpenCVSolution) -> np.ndarray:
    """Residual coordinates (2N,) of the OpenCV solution [px]."""
    from rimproc.camera import project
    p = init.params
    intr = Intrinsics(p["fx"], p["fy"], p["cx"], p["cy"])
    dist = Distortion(k1=p["k1"], k2=p["k2"], p1=p["p1"], p2=p["p2"])
    T = init.T_board_cam[obs.station_index]
    X = obs.object_points_m[obs.target_index]
    p_cam = np.einsum("nji,nj->ni", T[:, :3, :3], X - T[:, :3, 3])
    return (project(p_cam, intr, dist) - obs.uv_px).ravel()
