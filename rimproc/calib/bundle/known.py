"""Calibration on a target of known geometry (a rigid printed board): OpenCV's model, our precision.

The free network (:mod:`rimproc.calib.bundle.weighted`) treats every target
as an unknown held by weak priors: right for the seed's LED field, whose LED
positions are only known to a few millimetres, but on a planar board the
board's bending trades with the principal point and the focal lengths.
A printed chessboard is rigid and known to a fraction of a millimetre, so
here the targets are known (no point unknowns), or, with
``target_sigma_m``, unknowns held by priors of that standard deviation.

The camera model is OpenCV's full Brown-Conrady set ``MODEL_NAMES`` (fx, fy,
skew, cx, cy, k1, k2, p1, p2, k3); any of ``TESTED_PARAMETERS`` can be held
at zero (``BundleOptions.fixed``). OpenCV's default (skew fixed, the rest
free) is what :func:`rimproc.stages.geometry.calibrate_geometry` uses for
known boards. GTSAM's ``Cal3DS2`` has no k3, so this adjustment is a
Gauss-Newton / Levenberg-Marquardt of its own on the same observation
equations (analytic Jacobians, dense normal equations: a board network has a
few hundred unknowns), with the same Huber weights, variance factor and
t-tests as the free network.
"""

from __future__ import annotations

import time

import numpy as np

from rimproc.calib.bundle.observations import Observations
from rimproc.calib.bundle.opencv_peer import OpenCVSolution, calibrate_opencv
from rimproc.calib.bundle.solution import BundleOptions, BundleSolution, robust_residual_sigma
from rimproc.errors import InputError

__all__ = ["MODEL_NAMES", "TESTED_PARAMETERS", "adjust_known_targets", "project_with_jacobians"]

#: Parameter order of the known-target adjustment (Cal3DS2's, then k3).
MODEL_NAMES = ("fx", "fy", "skew", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
#: The parameters whose significance is tested (and which can be held at zero).
TESTED_PARAMETERS = ("k1", "k2", "p1", "p2", "k3", "skew")


def _skew_matrix(v: np.ndarray) -> np.ndarray:
    """(N, 3, 3) cross-product matrices of (N, 3) vectors."""
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def _rodrigues(w: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (3,)."""
    th = float(np.linalg.norm(w))
    if th < 1e-15:
        return np.eye(3)
    k = w / th
    K = _skew_matrix(k[None])[0]
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * (K @ K)


def project_with_jacobians(p_cam: np.ndarray, cal: dict):
    """Project camera-frame points with OpenCV's model and give the Jacobians.

    Parameters
    ----------
    p_cam : (N, 3) float
    cal : dict
        ``MODEL_NAMES`` -> value.

    Returns
    -------
    uv : (N, 2) float
    J_cal : (N, 2, 10) float
        d(u, v) / d(MODEL_NAMES).
    J_p : (N, 2, 3) float
        d(u, v) / d(p_cam).
    """
    X, Y, Z = p_cam[:, 0], p_cam[:, 1], p_cam[:, 2]
    x, y = X / Z, Y / Z
    k1, k2, k3, p1, p2 = (cal[n] for n in ("k1", "k2", "k3", "p1", "p2"))
    fx, fy, s = cal["fx"], cal["fy"], cal["skew"]
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    uv = np.stack([fx * xd + s * yd + cal["cx"], fy * yd + cal["cy"]], axis=1)
    n = len(x)
    # d(xd, yd) / d(k1, k2, p1, p2, k3)
    dd = np.zeros((n, 2, 5))
    dd[:, 0, 0], dd[:, 1, 0] = x * r2, y * r2
    dd[:, 0, 1], dd[:, 1, 1] = x * r2 ** 2, y * r2 ** 2
    dd[:, 0, 2], dd[:, 1, 2] = 2 * x * y, r2 + 2 * y * y
    dd[:, 0, 3], dd[:, 1, 3] = r2 + 2 * x * x, 2 * x * y
    dd[:, 0, 4], dd[:, 1, 4] = x * r2 ** 3, y * r2 ** 3
    A = np.array([[fx, s], [0.0, fy]])
    J_cal = np.zeros((n, 2, 10))
    J_cal[:, 0, 0] = xd
    J_cal[:, 1, 1] = yd
    J_cal[:, 0, 2] = yd
    J_cal[:, 0, 3] = 1.0
    J_cal[:, 1, 4] = 1.0
    J_cal[:, :, 5:10] = np.einsum("ij,njk->nik", A, dd)
    # d(xd, yd) / d(x, y)
    dr = k1 + 2 * k2 * r2 + 3 * k3 * r2 ** 2
    D = np.empty((n, 2, 2))
    D[:, 0, 0] = radial + 2 * x * x * dr + 2 * p1 * y + 6 * p2 * x
    D[:, 0, 1] = 2 * x * y * dr + 2 * p1 * x + 2 * p2 * y
    D[:, 1, 0] = 2 * x * y * dr + 2 * p1 * x + 2 * p2 * y
    D[:, 1, 1] = radial + 2 * y * y * dr + 6 * p1 * y + 2 * p2 * x
    P = np.zeros((n, 2, 3))
    P[:, 0, 0] = 1 / Z
    P[:, 1, 1] = 1 / Z
    P[:, 0, 2] = -x / Z
    P[:, 1, 2] = -y / Z
    J_p = np.einsum("ij,njk,nkl->nil", A, D, P)
    return uv, J_cal, J_p


class _Problem:
    """Unknowns, their update and the whitened residuals and Jacobian of one network."""

    def __init__(self, obs: Observations, options: BundleOptions, init: OpenCVSolution,
                 target_sigma_m: float | None):
        self.obs = obs
        self.free = [n for n in MODEL_NAMES if n not in options.fixed]
        p0 = init.params
        self.cal = {n: float(p0.get(n, 0.0)) for n in MODEL_NAMES}
        for n in options.fixed:
            self.cal[n] = 0.0
        # camera <- board rotations and translations
        T_cb = np.linalg.inv(init.T_board_cam)
        self.R = T_cb[:, :3, :3].copy()
        self.t = T_cb[:, :3, 3].copy()
        self.seen = np.unique(obs.target_index)
        self.points = np.asarray(obs.object_points_m, float).copy()
        self.target_sigma_m = target_sigma_m
        self.n_cal = len(self.free)
        self.n_pose = 6 * obs.num_stations
        self.n_pts = 3 * len(self.seen) if target_sigma_m is not None else 0
        self.point_col = {int(j): self.n_cal + self.n_pose + 3 * k for k, j in enumerate(self.seen)}

    @property
    def n_unknowns(self) -> int:
        return self.n_cal + self.n_pose + self.n_pts

    def state(self):
        return dict(self.cal), self.R.copy(), self.t.copy(), self.points.copy()

    def restore(self, st) -> None:
        self.cal, self.R, self.t, self.points = dict(st[0]), st[1].copy(), st[2].copy(), st[3].copy()

    def residuals(self, jacobian: bool = True):
        """(projected - measured (N, 2) [px], Jacobian (N, 2, u) or None, prior residuals (3K,) [m] or None)."""
        obs = self.obs
        si, ti = obs.station_index, obs.target_index
        X = self.points[ti]
        RX = np.einsum("nij,nj->ni", self.R[si], X)
        p_cam = RX + self.t[si]
        if np.any(p_cam[:, 2] <= 0):
            return None, None, None
        uv, J_cal, J_p = project_with_jacobians(p_cam, self.cal)
        res = uv - obs.uv_px
        prior = (self.points[self.seen] - obs.object_points_m[self.seen]).ravel() \
            if self.target_sigma_m is not None else None
        if not jacobian:
            return res, None, prior
        n = obs.num_observations
        J = np.zeros((n, 2, self.n_unknowns))
        cols = [MODEL_NAMES.index(c) for c in self.free]
        J[:, :, :self.n_cal] = J_cal[:, :, cols]
        # rotation: R <- exp([w]x) R, so d p_cam / d w = -[R X]x; translation: identity
        Jw = -np.einsum("nij,njk->nik", J_p, _skew_matrix(RX))
        rows = np.arange(n)
        for k in range(3):
            J[rows, :, self.n_cal + 6 * si + k] = Jw[:, :, k]
            J[rows, :, self.n_cal + 6 * si + 3 + k] = J_p[:, :, k]
        if self.n_pts:
            Jx = np.einsum("nij,njk->nik", J_p, self.R[si])
            base = np.array([self.point_col[int(j)] for j in ti])
            for k in range(3):
                J[rows, :, base + k] = Jx[:, :, k]
        return res, J, prior

    def update(self, dx: np.ndarray) -> None:
        for k, name in enumerate(self.free):
            self.cal[name] += float(dx[k])
        d = dx[self.n_cal:self.n_cal + self.n_pose].reshape(-1, 6)
        for i in range(len(self.R)):
            dR = _rodrigues(d[i, :3])
            self.R[i] = dR @ self.R[i]
            self.t[i] = self.t[i] + d[i, 3:]  # as the Jacobian: p = exp([w]x) R X + t + dt
        if self.n_pts:
            self.points[self.seen] += dx[self.n_cal + self.n_pose:].reshape(-1, 3)


def _huber(e: np.ndarray, k: float | None) -> np.ndarray:
    return np.ones_like(e) if not k else np.where(e <= k, 1.0, k / np.maximum(e, 1e-300))


def _normal_equations(prob: _Problem, sigma_c: np.ndarray, huber_k: float | None):
    """(N, b, cost, residuals, Huber weights) at the current state, or None when a point is behind a camera.

    ``sigma_c`` (N,): each observation's a-priori standard deviation [px].
    """
    res, J, prior = prob.residuals()
    if res is None:
        return None
    e = np.linalg.norm(res, axis=1) / sigma_c
    w = _huber(e, huber_k)
    sw = (np.sqrt(w) / sigma_c)[:, None]
    A = (J * sw[:, :, None]).reshape(-1, prob.n_unknowns)
    r = (res * sw).ravel()
    N = A.T @ A
    b = A.T @ r
    cost = float(np.sum(w * e ** 2))
    if prior is not None:
        ps = prob.target_sigma_m
        idx = np.arange(prob.n_cal + prob.n_pose, prob.n_unknowns)
        N[idx, idx] += 1.0 / ps ** 2
        b[idx] += prior / ps ** 2
        cost += float(np.sum((prior / ps) ** 2))
    return N, b, cost, res, w


def _cost(prob: _Problem, sigma_c: np.ndarray, huber_k: float | None) -> float:
    res, _, prior = prob.residuals(jacobian=False)
    if res is None:
        return np.inf
    e = np.linalg.norm(res, axis=1) / sigma_c
    w = _huber(e, huber_k)
    # Huber's rho (2x): e^2 inside, 2 k e - k^2 outside
    rho = np.where(w < 1.0, 2 * huber_k * e - huber_k ** 2, e ** 2) if huber_k else e ** 2
    out = float(np.sum(rho))
    if prior is not None:
        out += float(np.sum((prior / prob.target_sigma_m) ** 2))
    return out


def _check_determined(N: np.ndarray) -> None:
    """Refuse a singular or numerically indeterminate normal matrix (InputError)."""
    d = np.sqrt(np.clip(np.diag(N), 1e-300, None))
    Ns = N / np.outer(d, d)
    ev = np.linalg.eigvalsh(Ns)
    if not np.all(np.isfinite(ev)) or ev[0] <= 1e-12 * ev[-1]:
        raise InputError("under-determined network: the adjustment's normal equations are singular "
                         "(too few distinct views of the board)")


def _check_views(obs: Observations, skew_fixed: bool) -> None:
    """Refuse views of a planar board that cannot determine the intrinsics (Zhang's condition).

    Each view's homography gives two linear constraints on ``B = K^-T K^-1``
    (6 values up to scale; zero skew one more); fewer than 5 independent ones
    (e.g. one view repeated, or all views parallel) leave the camera undetermined.
    Non-planar targets are not checked here.
    """
    import cv2

    from rimproc.calib.bundle.opencv_peer import planar_frame

    frame = planar_frame(obs.object_points_m)
    if frame is None:
        return
    R, c = frame
    plane = ((obs.object_points_m - c) @ R.T)[:, :2]
    w, h = obs.image_size
    Nrm = np.array([[2.0 / w, 0, -1], [0, 2.0 / h, -1], [0, 0, 1]])
    rows = [[0, 1, 0, 0, 0, 0]] if skew_fixed else []
    for i in range(obs.num_stations):
        ti, uv = obs.station(i)
        H, _ = cv2.findHomography(plane[ti], uv, 0)
        if H is None:
            continue
        H = Nrm @ H
        H /= np.linalg.norm(H)

        def v(a, b):
            return [H[0, a] * H[0, b], H[0, a] * H[1, b] + H[1, a] * H[0, b], H[1, a] * H[1, b],
                    H[2, a] * H[0, b] + H[0, a] * H[2, b], H[2, a] * H[1, b] + H[1, a] * H[2, b], H[2, a] * H[2, b]]
        rows.append(v(0, 1))
        rows.append(list(np.subtract(v(0, 0), v(1, 1))))
    sv = np.linalg.svd(np.array(rows, float), compute_uv=False) if len(rows) >= 5 else np.zeros(1)
    if len(sv) < 5 or sv[4] <= 1e-9 * sv[0]:
        raise InputError("under-determined network: the views of the planar board do not determine the "
                         "intrinsics (too few distinct board orientations)")


def adjust_known_targets(obs: Observations, options: BundleOptions = BundleOptions(),
                         initial: OpenCVSolution | None = None,
                         target_sigma_m: float | None = None) -> BundleSolution:
    """Calibrate on targets of known geometry (fixed, or held by priors of ``target_sigma_m``).

    Parameters
    ----------
    obs : Observations
        Validated observations; ``object_points_m`` are the board's true coordinates.
    options : BundleOptions
        ``fixed`` (of ``TESTED_PARAMETERS``) held at zero; ``huber_k``,
        ``centroid_sigma_px``, ``significance_level``, ``max_iterations``,
        ``relative_error_tol`` as for the free network (``use_ranges`` is
        not supported here). ``image_weights``: "equal" (OpenCV's
        estimator) or "given" (the ratios of ``obs.uv_sigma_px``); each
        station's own variance, estimated, is
        :func:`rimproc.calib.bundle.station_components.adjust_known_with_station_components`.
        With ``redundancy_numbers`` each observation's redundancy number.
    initial : OpenCVSolution, optional
        Initial values; default :func:`calibrate_opencv` with the same fixed set.
    target_sigma_m : float, optional
        Standard deviation of the priors on the targets [m]; None: known exactly.

    Returns
    -------
    BundleSolution
        With ``names = MODEL_NAMES`` (10 x 10 covariance and correlation),
        ``tested = TESTED_PARAMETERS``, ``known_targets = True``; with known
        targets ``point_std_m`` is zero.

    Notes
    -----
    Observation equations ``u_ij = pi(K, R_i X_j + t_i) + v_ij`` (OpenCV's
    projection, ``K`` = ``MODEL_NAMES``), weights ``1 / sigma_n^2`` with
    Huber's kernel on the 2-D residual norm; Levenberg-Marquardt on the
    Gauss-Newton normal equations, rotations updated multiplicatively.
    Variance factor ``sigma0^2 = v'Pv / r``, ``r = 2N - u`` (targets with
    priors add 3K observations and 3K unknowns), covariance
    ``sigma0^2 N^-1``: with Huber inactive, exactly OpenCV's
    ``stdDeviationsIntrinsics`` definition.
    """
    from scipy import stats

    for name in options.fixed:
        if name not in TESTED_PARAMETERS:
            raise ValueError(f"only {', '.join(TESTED_PARAMETERS)} can be fixed, not {name!r}")
    if options.use_ranges:
        raise InputError("the range-augmented adjustment needs the free network (--free-targets)")
    t_start = time.perf_counter()
    _check_views(obs, "skew" in options.fixed)
    init = initial if initial is not None else calibrate_opencv(obs, fixed=tuple(options.fixed))
    sigma_c = _observation_sigmas(obs, options, options.centroid_sigma_px or robust_residual_sigma(obs, init))
    prob = _Problem(obs, options, init, target_sigma_m)
    lam = 1e-6
    it = 0
    ne = _normal_equations(prob, sigma_c, options.huber_k)
    if ne is None:
        raise InputError("the initial solution puts a target behind a camera")
    cost = _cost(prob, sigma_c, options.huber_k)
    for it in range(1, options.max_iterations + 1):
        N, b, _, _, _ = ne
        _check_determined(N)
        accepted = False
        for _ in range(30):
            dx = -np.linalg.solve(N + lam * np.diag(np.diag(N)), b)
            saved = prob.state()
            prob.update(dx)
            new = _cost(prob, sigma_c, options.huber_k)
            if new <= cost:
                accepted = True
                lam = max(lam / 10, 1e-12)
                break
            prob.restore(saved)
            lam *= 10
        if not accepted:
            break
        done = cost - new <= options.relative_error_tol * max(cost, 1e-300)
        cost = new
        ne = _normal_equations(prob, sigma_c, options.huber_k)
        if done:
            break
    N, _, _, res, w = ne
    _check_determined(N)
    return _solution(obs, options, prob, N, res, w, sigma_c, it, init, t_start, stats)


def _observation_sigmas(obs: Observations, options: BundleOptions, scale_px: float) -> np.ndarray:
    """Each observation's a-priori standard deviation [px]: ``scale_px``, or with ``image_weights="given"``
    the ratios of ``obs.uv_sigma_px`` (NaN entries get the median) at a median of ``scale_px``."""
    if options.image_weights not in ("equal", "given"):
        raise ValueError(f"image_weights must be 'equal' or 'given' here, not {options.image_weights!r} "
                         "(station components: rimproc.calib.bundle.station_components)")
    if options.image_weights == "equal" or obs.uv_sigma_px is None:
        return np.full(obs.num_observations, float(scale_px))
    s = np.asarray(obs.uv_sigma_px, float)
    med = float(np.nanmedian(s))
    s = np.where(np.isfinite(s) & (s > 0), s, med)
    return s * (float(scale_px) / med)


def _redundancy_numbers(prob: _Problem, Q: np.ndarray, w: np.ndarray, sigma_c: np.ndarray) -> np.ndarray:
    """Each observation's share of the redundancy, ``tr(I - A_n Q A_n^T)`` over its two coordinates."""
    _, J, _ = prob.residuals()
    A = J * (np.sqrt(w) / sigma_c)[:, None, None]
    return 2.0 - np.einsum("nku,uv,nkv->n", A, Q, A)


def _solution(obs, options, prob, N, res, w, sigma_c, iterations, init, t_start, stats) -> BundleSolution:
    """The BundleSolution of a converged known-target adjustment (``sigma_c`` (N,) [px])."""
    e2 = np.sum(res ** 2, axis=1) / sigma_c ** 2
    vpv = float(np.sum(w * e2))
    prior_vpv = 0.0
    _, _, prior = prob.residuals(jacobian=False)
    if prior is not None:
        prior_vpv = float(np.sum((prior / prob.target_sigma_m) ** 2))
    redundancy = 2 * obs.num_observations - prob.n_cal - prob.n_pose
    if redundancy <= 0:
        raise InputError(f"under-determined network: redundancy {redundancy}")
    s0sq = (vpv + prior_vpv) / redundancy
    Q = np.linalg.inv(N)
    cov_free = Q[:prob.n_cal, :prob.n_cal] * s0sq
    nm = len(MODEL_NAMES)
    cov = np.zeros((nm, nm))
    fi = [MODEL_NAMES.index(n) for n in prob.free]
    cov[np.ix_(fi, fi)] = cov_free
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    corr = np.zeros((nm, nm))
    corr[np.ix_(fi, fi)] = cov_free / np.outer(std[fi], std[fi])
    params = {n: (float(prob.cal[n]) if n in prob.free else 0.0) for n in MODEL_NAMES}
    t_crit = float(stats.t.ppf(1.0 - options.significance_level / 2.0, redundancy))
    tstat, significant = {}, []
    for name in TESTED_PARAMETERS:
        if name in options.fixed:
            tstat[name] = float("nan")
            continue
        tstat[name] = float(abs(params[name]) / std[MODEL_NAMES.index(name)])
        if tstat[name] > t_crit:
            significant.append(name)
    K = obs.num_targets
    pstd = np.full((K, 3), np.nan)
    pstd[prob.seen] = 0.0
    if prob.n_pts:
        a = prob.n_cal + prob.n_pose
        pstd[prob.seen] = np.sqrt(np.clip(np.diag(Q[a:, a:]) * s0sq, 0.0, None)).reshape(-1, 3)
    op_std = np.sqrt(np.nanmean(pstd[prob.seen] ** 2, axis=0))
    extent = float(np.max(np.ptp(prob.points[prob.seen], axis=0)))
    with np.errstate(divide="ignore"):
        rel_acc = np.where(op_std > 0, extent / np.where(op_std > 0, op_std, 1.0), np.inf)
    T_cb = np.tile(np.eye(4), (obs.num_stations, 1, 1))
    T_cb[:, :3, :3], T_cb[:, :3, 3] = prob.R, prob.t
    counts = np.bincount(obs.station_index, minlength=obs.num_stations)
    st_rms = np.sqrt(np.bincount(obs.station_index, np.sum(res ** 2, axis=1), obs.num_stations)
                     / np.maximum(2 * counts, 1))
    return BundleSolution(
        params=params, std={n: float(v) for n, v in zip(MODEL_NAMES, std)}, covariance=cov, correlation=corr,
        t_statistic=tstat, t_critical=t_crit, significant=tuple(significant), fixed=tuple(options.fixed),
        sigma0=float(np.sqrt(s0sq)), sigma0_px=float(np.sqrt(s0sq) * np.median(sigma_c)),
        redundancy=int(redundancy),
        residuals_px=res, reprojection_rms_px=float(np.sqrt(np.mean(res ** 2))), station_rms_px=st_rms,
        T_board_cam=np.linalg.inv(T_cb), points_m=prob.points, point_std_m=pstd, object_point_std_m=op_std,
        relative_accuracy=rel_acc, range_offset_scale=None, range_offset_scale_std=None, range_residuals_m=None,
        range_sigma_m=None, range_redundancy=0.0, vpv_image=vpv, iterations=int(iterations),
        seconds=time.perf_counter() - t_start, initial=init, names=MODEL_NAMES, tested=TESTED_PARAMETERS,
        known_targets=True, target_sigma_m=prob.target_sigma_m,
        image_redundancy=_redundancy_numbers(prob, Q, w, sigma_c) if options.redundancy_numbers else None,
        image_sigma_px=None if options.image_weights == "equal" or obs.uv_sigma_px is None else sigma_c)
