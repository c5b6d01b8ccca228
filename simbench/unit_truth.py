"""A camera unit's truth as a calibration file: the true camera model and distance model in rim's CAL.yaml form.

:func:`truth_calibration` writes what a perfect calibrator would return for a
:class:`~simbench.sensor_model.SensorModel`, so that a dataset's
``truth/<unit>.yaml`` can be scored by the same command as anyone's estimate
(and scores zero errors on the camera model).

The distance model, inverted from the sensor's forward model
(:mod:`simbench.sensor`): a pixel p whose true radial distance is d reads
``D = x + c(x)``, ``x = d + F_p + h(A) + w(t)``, with ``c`` the cyclic error of
the harmonics (:func:`simbench.sensor.cyclic_error_m`), ``F`` the FPN map,
``h(A) = amplitude_offset_m ln(A_ref / A)`` the reflectivity bias and ``w`` the
warm-up drift (the harmonics also scale the decoded amplitude by the folded
waveform's magnitude, see :func:`_cyclic_table`). rim's correction is ``d = D' - g(D') - F_p - h(A)`` with
``D' = D - w(t)``; the true ``g`` is the table ``g(x + c(x)) = c(x)`` (a LUT
on a 5 mm grid of x: linear interpolation errs by < 3 um), ``h`` is ``-amplitude_offset_m (ln A - ln(A_ref / gain))``
with A the decoded amplitude in DN and gain the ADC's e-/DN, ``F`` is the map.
The warm-up correction subtracts ``w`` before ``g`` is evaluated, which is
exact for a warmed-up camera and off by ``g' w`` (< 0.3 w) right after power-on.
"""

from __future__ import annotations

import math

import numpy as np

from rimproc.calibration import Calibration
from simbench.sensor_model import SensorModel

__all__ = ["truth_calibration", "TRUTH_LUT_STEP_M"]

#: Grid step of the true cyclic-error table [m].
TRUTH_LUT_STEP_M = 0.005


def _folded_waveform(x_m: np.ndarray, sensor: SensorModel) -> np.ndarray:
    """The four-tap DFT of the correlation waveform at phase distance x, relative to the fundamental."""
    from simbench.sensor_model import harmonic_table

    phi = np.asarray(x_m, dtype=float) * sensor.phase_per_m
    z = np.zeros(phi.shape, complex)
    for k, a, t in zip(*harmonic_table(sensor)):
        if k % 4 == 1:
            z = z + a * np.exp(1j * (k * phi + t))
        elif k % 4 == 3:
            z = z + a * np.exp(-1j * (k * phi + t))
    return z * np.exp(-1j * phi)


def _cyclic_table(sensor: SensorModel) -> tuple[np.ndarray, np.ndarray]:
    """Knots (measured distance D) and values g(D) of the true cyclic term over one unambiguous range.

    ``g = c(x) + amplitude_offset_m ln|z(x)|``: the harmonics scale the decoded amplitude by
    ``|z(x)|`` (the folded waveform), which a reflectivity term in the decoded amplitude would
    otherwise mistake for a change of signal (up to ~7 % of the amplitude, ~0.5 mm).
    """
    x = np.arange(0.0, sensor.unambiguous_range_m + TRUTH_LUT_STEP_M / 2, TRUTH_LUT_STEP_M)
    z = _folded_waveform(x, sensor)
    c = np.angle(z) / sensor.phase_per_m
    knots = x + c
    if np.any(np.diff(knots) <= 0):
        raise ValueError(f"{sensor.name}: the cyclic error's slope reaches -1; the measured distance is not "
                         f"invertible")
    g = c + (sensor.amplitude_offset_m * np.log(np.abs(z)) if sensor.amplitude_offset else 0.0)
    return knots, g


def truth_calibration(sensor: SensorModel, unit: int | None = None) -> Calibration:
    """The true calibration of one camera unit.

    Parameters
    ----------
    sensor : SensorModel
        The unit's true model (:func:`simbench.units.unit_sensor`).
    unit : int, optional
        Unit number, recorded in the provenance.

    Returns
    -------
    rimproc.calibration.Calibration
        Sections ``sensor``, ``image_size``, ``intrinsics``, ``distortion`` (true values, standard
        deviations 0), ``distance`` (true cyclic LUT, FPN map in the sidecar, reflectivity term),
        ``warmup`` (true drift) and ``provenance``.
    """
    from rimproc.calib.distance.models import CyclicModel, DistanceCalibration, ReflectivityModel
    import simbench
    from rimproc.calib.warmup import ExpDrift, WarmupModel
    from simbench.sensor import fpn_map_m

    knots, values = _cyclic_table(sensor)
    cyclic = CyclicModel("lut", {"knots_m": knots, "values_m": values}, (float(knots[0]), float(knots[-1])))
    refl = None
    if sensor.amplitude_offset:
        refl = ReflectivityModel(math.log(sensor.amplitude_reference_e / sensor.adc_gain_e_per_dn),
                                 (-float(sensor.amplitude_offset_m),))
    dist = DistanceCalibration(cyclic, fpn_map_m(sensor), refl, float(sensor.modulation_hz),
                               info={"source": "simulator truth", "fpn": {"source": "simulator truth"}})
    dsec, arrays = dist.to_section()
    amp = float(sensor.warmup_offset_m) if sensor.warmup else 0.0
    warm = WarmupModel(ExpDrift(0.0, amp, float(sensor.warmup_time_constant_s), 0.0, 0.0, 0.0, 0.0), None)
    intr, d = sensor.intrinsics.as_dict(), sensor.distortion.as_dict()
    sections = {
        "sensor": sensor.name, "image_size": [int(sensor.width), int(sensor.height)],
        "intrinsics": intr, "intrinsics_std": {k: 0.0 for k in intr},
        "distortion": d, "distortion_std": {k: 0.0 for k in d},
        "distance": dsec, "warmup": warm.as_section(),
        # no date: the same unit gives the same file
        "provenance": [{"stage": "simulator truth", "inputs": [], "unit": unit, "device_seed": int(sensor.device_seed),
                        "software": f"simbench {simbench.__version__}"}],
    }
    return Calibration.from_sections(sections, arrays)
