"""Settings and results of the bundle adjustment, and the pieces its solvers share.

:class:`BundleOptions` and :class:`BundleSolution` with the calibration's
parameter order, the inner-constraint S-transformation of the point
covariance and the robust spread of the initial (OpenCV) residuals, used by
the fixed-weight adjustment (:mod:`rimproc.calib.bundle.weighted`) and the
variance-component estimation (:mod:`rimproc.calib.bundle.vce`) alike.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rimproc.calib.bundle.observations import Observations
from rimproc.calib.bundle.opencv_peer import OpenCVSolution
from rimproc.model import Distortion, Intrinsics

__all__ = ["BundleOptions", "BundleSolution", "CAL_NAMES", "ADDITIONAL_PARAMETERS",
           "inner_constraint_covariance", "robust_residual_sigma"]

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
        (:mod:`rimproc.calib.bundle.vce`). Equal is the default: on six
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
    """Result of :func:`rimproc.calib.bundle.bundle_adjust`.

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
        estimated (:func:`rimproc.calib.bundle.vce.adjust_with_variance_components`).
    names : tuple of str
        Order of ``covariance`` and ``correlation`` (CAL_NAMES for the free
        network; :data:`rimproc.calib.bundle.known.MODEL_NAMES`, with k3, for
        known targets).
    tested : tuple of str
        The parameters whose significance was tested.
    known_targets : bool
        Whether the targets were known (rigid board) rather than a free network.
    target_sigma_m : float or None
        Prior standard deviation of the known targets (None: held exactly).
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
    names: tuple[str, ...] = CAL_NAMES
    tested: tuple[str, ...] = ADDITIONAL_PARAMETERS
    known_targets: bool = False
    target_sigma_m: float | None = None

    @property
    def reprojection_rms_point_px(self) -> float:
        """RMS over the N image points of the residual vector's length [px] (OpenCV's figure, sqrt 2 x
        ``reprojection_rms_px``, which is over the 2N coordinates)."""
        return float(np.sqrt(np.mean(np.sum(self.residuals_px ** 2, axis=1))))

    @property
    def intrinsics(self) -> Intrinsics:
        p = self.params
        return Intrinsics(p["fx"], p["fy"], p["cx"], p["cy"], p["skew"])

    @property
    def distortion(self) -> Distortion:
        p = self.params
        return Distortion(k1=p["k1"], k2=p["k2"], p1=p["p1"], p2=p["p2"], k3=p.get("k3", 0.0))

    @property
    def vector(self) -> np.ndarray:
        """Estimates in ``names`` order."""
        return np.array([self.params[n] for n in self.names])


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
    dist = Distortion(k1=p["k1"], k2=p["k2"], p1=p["p1"], p2=p["p2"], k3=p.get("k3", 0.0))
    T = init.T_board_cam[obs.station_index]
    X = obs.object_points_m[obs.target_index]
    p_cam = np.einsum("nji,nj->ni", T[:, :3, :3], X - T[:, :3, 3])
    return (project(p_cam, intr, dist) - obs.uv_px).ravel()
