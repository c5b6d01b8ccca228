"""The bundle adjustment's entry point: a-priori weights or estimated variance components.

:func:`bundle_adjust` hands ``image_weights="components"`` (with the
detector's own standard deviations present) to
:func:`rimproc.calib.bundle.vce.adjust_with_variance_components`, everything
else to :func:`rimproc.calib.bundle.weighted.adjust_with_fixed_weights`.
"""

from __future__ import annotations

from rimproc.calib.bundle.observations import Observations
from rimproc.calib.bundle.opencv_peer import OpenCVSolution
from rimproc.calib.bundle.solution import BundleOptions, BundleSolution
from rimproc.calib.bundle.vce import adjust_with_variance_components
from rimproc.calib.bundle.weighted import IMAGE_WEIGHTS, adjust_with_fixed_weights

__all__ = ["bundle_adjust"]


def bundle_adjust(obs: Observations, options: BundleOptions = BundleOptions(),
                  initial: OpenCVSolution | None = None) -> BundleSolution:
    """Self-calibrating bundle adjustment of a network of stations on planar or 3-D targets.

    Parameters
    ----------
    obs : Observations
        Validated observations (``obs.validate()``), N image points on S stations.
    options : BundleOptions
    initial : OpenCVSolution, optional
        Initial values; default :func:`rimproc.calib.bundle.opencv_peer.calibrate_opencv` on ``obs``.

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
    The model, the variance factor and the significance tests are described
    in :func:`rimproc.calib.bundle.weighted.adjust_with_fixed_weights`; the
    variance components of the image observations in
    :mod:`rimproc.calib.bundle.vce`.
    """
    if options.image_weights not in IMAGE_WEIGHTS:
        raise ValueError(f"unknown image_weights {options.image_weights!r}")
    if obs.uv_sigma_px is not None and options.image_weights == "components":
        return adjust_with_variance_components(obs, options, initial)
    return adjust_with_fixed_weights(obs, options, initial)
