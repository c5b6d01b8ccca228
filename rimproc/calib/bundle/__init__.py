"""Self-calibrating bundle adjustment of LED-field networks.

Modules, lowest first: :mod:`.observations` (image observations, POINTS.json),
:mod:`.opencv_peer` (OpenCV initial values and peer solution),
:mod:`.range_factors` (GTSAM ToF range factor), :mod:`.solution` (options,
solution, shared pieces), :mod:`.weighted` (adjustment with a-priori
weights), :mod:`.vce` (variance components of the image observations),
:mod:`.adjust` (:func:`bundle_adjust`, the entry point) and :mod:`.report`
(calibration-file sections).
"""

from rimproc.calib.bundle.adjust import bundle_adjust
from rimproc.calib.bundle.observations import (MIN_POINTS_PER_STATION, MIN_STATIONS, Observations,
                                               observations_from_mapping, observations_to_mapping,
                                               read_points_json)
from rimproc.calib.bundle.opencv_peer import OpenCVSolution, calibrate_opencv
from rimproc.calib.bundle.report import calibration_sections
from rimproc.calib.bundle.solution import (ADDITIONAL_PARAMETERS, CAL_NAMES, BundleOptions, BundleSolution,
                                           inner_constraint_covariance, robust_residual_sigma)

__all__ = ["bundle_adjust", "BundleOptions", "BundleSolution", "CAL_NAMES", "ADDITIONAL_PARAMETERS",
           "inner_constraint_covariance", "robust_residual_sigma", "Observations", "read_points_json",
           "observations_from_mapping", "observations_to_mapping", "MIN_STATIONS", "MIN_POINTS_PER_STATION",
           "OpenCVSolution", "calibrate_opencv", "calibration_sections"]
