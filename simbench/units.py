"""Camera units: a documented distribution of device parameters around a sensor preset, drawn from a unit seed.

A preset (:data:`simbench.sensor_model.SR2`, :data:`~simbench.sensor_model.SR3000`)
is one camera. A calibration method is benchmarked on many: :func:`draw_unit`
turns a unit number into the parameters of one simulated unit of that model
(its own intrinsics, lens distortion, cyclic error, fixed pattern, PRNU,
warm-up and reflectivity bias), and :func:`unit_sensor` applies them to a
:class:`~simbench.sensor_model.SensorModel`. The same preset, unit number and
:class:`UnitDistribution` give the same unit everywhere (the draw uses its own
generator, seeded by ``[UNIT_STREAM, crc32(preset name), unit]``, never a
scene's noise generator).

The distribution (each line one independent draw; "x (1 + N(0, s))" is a
relative normal spread, "x exp(N(0, s))" a log-normal scale factor that keeps
a positive parameter positive, "+ N(0, s)" an absolute spread):

=========================  =====================================  ==============
parameter                  unit value                              default spread
=========================  =====================================  ==============
fx                         fx0 (1 + N(0, s))                       s = 0.01
fy                         fx * fy0 / fx0 * (1 + N(0, s))          s = 0.001
cx, cy                     cx0 + N(0, s), cy0 + N(0, s)            s = 2 px
k1, k2                     k0 + N(0, s)                            s = 0.02, 0.02
p1, p2                     N(0, s)                                 s = 5e-4
harmonic amplitudes a_k    a_k0 exp(N(0, s))                       s = 0.15
harmonic phases theta_k    theta_k0 + N(0, s)                      s = 0.3 rad
FPN pattern                device_seed = integer in [0, 2^31)      (new map)
FPN radial, column scale   fpn0 exp(N(0, s))                       s = 0.2
FPN random part            fpn_random0 exp(N(0, s))                s = 0.2
PRNU sigma                 prnu0 exp(N(0, s))                      s = 0.2
warm-up amplitude          w0 exp(N(0, s))                         s = 0.25
warm-up time constant      tau0 exp(N(0, s))                       s = 0.2
reflectivity bias          amplitude_offset0 exp(N(0, s))          s = 0.25
=========================  =====================================  ==============

Where the spreads come from (``0`` marks the preset's value): a lens of
8 mm +-1 % focal length and a sensor placed to +-80 um (2 pixels of 40 um)
are ordinary machine-vision tolerances; the aspect ratio is set by the
lithographed pixel pitch, hence 0.1 %. The seed paper's SR-2 reaches
stability after 12 to 20 minutes (section 3.1, Fig. 3), a +-25 % spread of
the warm-up time, and its cyclic error is "about 6 cm" on both models
(Fig. 4): the harmonics' amplitudes vary by 15 % and their phases by
0.3 rad, which keeps every unit's cyclic error within 4-8 cm. The FPN map's
shape (bowl, column gradient) is the preset's, its size varies by 20 % and
its random part is a new pattern for each unit; PRNU and the reflectivity
bias (which the seed studies but gives no number for) vary by 20-25 %.
Distortion spreads of 0.02 in k1 and k2 are a tenth of the presets' k1.
"""

from __future__ import annotations

import dataclasses
import zlib
from dataclasses import dataclass

import numpy as np

from simbench.sensor_model import SensorModel

__all__ = ["UnitDistribution", "DEFAULT_DISTRIBUTION", "UNIT_STREAM", "draw_unit", "unit_sensor",
           "unit_label", "UNIT_FIELDS"]

#: First word of every unit generator's seed (a fixed stream, apart from the scenes' noise seeds).
UNIT_STREAM = 0x756E6974  # "unit"

#: The SensorModel fields a unit sets (everything else is the preset's, or the scene's).
UNIT_FIELDS = ("intrinsics", "distortion", "harmonics", "device_seed", "fpn_radial_m", "fpn_column_gradient_m",
               "fpn_random_m", "prnu_sigma", "warmup_offset_m", "warmup_time_constant_s", "amplitude_offset_m")


@dataclass(frozen=True)
class UnitDistribution:
    """Spreads of the unit parameters around a preset (see the module docstring for the law of each).

    Attributes
    ----------
    focal_rel : float
        Relative standard deviation of fx.
    aspect_rel : float
        Relative standard deviation of fy / fx about the preset's ratio.
    principal_point_px : float
        Standard deviation of cx and cy [px].
    k1, k2 : float
        Standard deviations of the radial distortion coefficients (absolute).
    tangential : float
        Standard deviation of p1 and p2 (mean 0).
    harmonic_amplitude_log : float
        Standard deviation of the natural log of each harmonic's amplitude scale.
    harmonic_phase_rad : float
        Standard deviation of each harmonic's phase [rad].
    fpn_log, fpn_random_log, prnu_log, warmup_amplitude_log, warmup_tau_log, reflectivity_log : float
        Standard deviations of the natural log of the scale factors of the FPN bowl and
        column gradient (one factor for both), the FPN random part, PRNU, the warm-up
        amplitude, the warm-up time constant and the reflectivity (amplitude) offset.
    """

    focal_rel: float = 0.01
    aspect_rel: float = 0.001
    principal_point_px: float = 2.0
    k1: float = 0.02
    k2: float = 0.02
    tangential: float = 5e-4
    harmonic_amplitude_log: float = 0.15
    harmonic_phase_rad: float = 0.3
    fpn_log: float = 0.2
    fpn_random_log: float = 0.2
    prnu_log: float = 0.2
    warmup_amplitude_log: float = 0.25
    warmup_tau_log: float = 0.2
    reflectivity_log: float = 0.25

    def as_dict(self) -> dict:
        """The spreads as a plain mapping (for manifests and dataset cards)."""
        return dataclasses.asdict(self)


#: The distribution ``simbench generate --units`` draws from.
DEFAULT_DISTRIBUTION = UnitDistribution()


def unit_label(unit: int) -> str:
    """Folder and file name of a unit: ``unit0007``."""
    return f"unit{int(unit):04d}"


def _unit_rng(preset: SensorModel, unit: int) -> np.random.Generator:
    key = zlib.crc32(preset.name.encode())
    return np.random.default_rng([UNIT_STREAM, key, int(unit)])


def draw_unit(preset: SensorModel, unit: int, dist: UnitDistribution = DEFAULT_DISTRIBUTION) -> dict:
    """The parameters of unit ``unit`` of a camera model, as :class:`SensorModel` field values.

    Parameters
    ----------
    preset : SensorModel
        The model's preset (the distribution's centre).
    unit : int
        Unit number (>= 0); each number is one camera.
    dist : UnitDistribution

    Returns
    -------
    dict
        Field name -> value for the fields of :data:`UNIT_FIELDS` (``intrinsics`` an
        :class:`~rimproc.model.Intrinsics`, ``distortion`` a :class:`~rimproc.model.Distortion`,
        ``harmonics`` a tuple of (k, a_k, theta_k)).

    Notes
    -----
    The draws are made in a fixed order from one generator, so adding a field at
    the end of the list would leave every existing unit's values unchanged.
    """
    if int(unit) < 0:
        raise ValueError(f"a unit number is >= 0, got {unit}")
    rng = _unit_rng(preset, unit)
    i0, d0 = preset.intrinsics, preset.distortion
    z = rng.standard_normal(9)
    fx = i0.fx * (1.0 + dist.focal_rel * z[0])
    fy = fx * (i0.fy / i0.fx) * (1.0 + dist.aspect_rel * z[1])
    intr = dataclasses.replace(i0, fx=float(fx), fy=float(fy), cx=float(i0.cx + dist.principal_point_px * z[2]),
                               cy=float(i0.cy + dist.principal_point_px * z[3]))
    distortion = dataclasses.replace(d0, k1=float(d0.k1 + dist.k1 * z[4]), k2=float(d0.k2 + dist.k2 * z[5]),
                                     p1=float(d0.p1 + dist.tangential * z[6]),
                                     p2=float(d0.p2 + dist.tangential * z[7]))
    n_h = len(preset.harmonics)
    za, zp = rng.standard_normal(n_h), rng.standard_normal(n_h)
    harmonics = tuple((int(k), float(a * np.exp(dist.harmonic_amplitude_log * za[j])),
                       float(t + dist.harmonic_phase_rad * zp[j]))
                      for j, (k, a, t) in enumerate(preset.harmonics))
    device_seed = int(rng.integers(0, 2 ** 31))
    s = rng.standard_normal(6)
    return {
        "intrinsics": intr, "distortion": distortion, "harmonics": harmonics, "device_seed": device_seed,
        "fpn_radial_m": float(preset.fpn_radial_m * np.exp(dist.fpn_log * s[0])),
        "fpn_column_gradient_m": float(preset.fpn_column_gradient_m * np.exp(dist.fpn_log * s[0])),
        "fpn_random_m": float(preset.fpn_random_m * np.exp(dist.fpn_random_log * s[1])),
        "prnu_sigma": float(preset.prnu_sigma * np.exp(dist.prnu_log * s[2])),
        "warmup_offset_m": float(preset.warmup_offset_m * np.exp(dist.warmup_amplitude_log * s[3])),
        "warmup_time_constant_s": float(preset.warmup_time_constant_s * np.exp(dist.warmup_tau_log * s[4])),
        "amplitude_offset_m": float(preset.amplitude_offset_m * np.exp(dist.reflectivity_log * s[5])),
    }


def unit_sensor(sensor: SensorModel, preset: SensorModel, unit: int,
                dist: UnitDistribution = DEFAULT_DISTRIBUTION) -> SensorModel:
    """``sensor`` (a scene's model of ``preset``) made unit ``unit``: the unit's fields replace its own.

    The scene's other choices (effect switches, integration time, sub-sampling) stay.
    """
    return sensor.replace(**draw_unit(preset, unit, dist))
