"""Distance calibration: cyclic-error model (look-up table or smooth model), per-pixel FPN, reflectivity term.

Modules, lowest first: :mod:`.models` (the model ``D = r + w(t) + g(D) + F_p
+ h(ln A)``, its constants and the calibration-file form), :mod:`.cyclic`
(1-D weighted least-squares fits of ``g`` and ``h``) and :mod:`.fit` (the
joint fit with the FPN map and the selection among the models on held-out
steps, :func:`fit_from_steps`).
"""

from rimproc.calib.distance.cyclic import fit_cyclic
from rimproc.calib.distance.fit import (StepData, WallData, choose_median_size, fit_from_steps, fit_joint,
                                        held_out_rms, median_fill, wall_as_step)
from rimproc.calib.distance.models import (CYCLIC_KINDS, CYCLIC_VARIANTS, LUT_BIN_M, CyclicModel,
                                           DistanceCalibration, ReflectivityModel, unambiguous_range_m,
                                           wrap_residual_m)

__all__ = ["CyclicModel", "ReflectivityModel", "DistanceCalibration", "StepData", "WallData", "fit_cyclic",
           "fit_joint", "fit_from_steps", "choose_median_size", "median_fill", "held_out_rms",
           "unambiguous_range_m", "wrap_residual_m", "CYCLIC_KINDS", "CYCLIC_VARIANTS", "LUT_BIN_M", "wall_as_step"]
