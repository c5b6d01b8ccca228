"""Parameter dataclasses shared by every stage: intrinsics, distortion, sensor info.

Conventions (see README): camera frame x right, y down, z forward; pixel
centres at integer (u, v) = (column, row), origin top-left; Brown-Conrady
distortion as OpenCV and GTSAM ``Cal3DS2``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

import numpy as np

__all__ = ["Intrinsics", "Distortion", "SensorInfo", "SPEED_OF_LIGHT_M_S"]

#: Speed of light in vacuum [m/s].
SPEED_OF_LIGHT_M_S = 299_792_458.0


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics [px]: ``u = fx*x + skew*y + cx``, ``v = fy*y + cy`` (x, y normalised)."""

    fx: float
    fy: float
    cx: float
    cy: float
    skew: float = 0.0

    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix K."""
        return np.array([[self.fx, self.skew, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def as_dict(self) -> dict[str, float]:
        """Plain-number dict (for YAML and HDF5 attributes)."""
        return {k: float(v) for k, v in asdict(self).items()}

    @classmethod
    def from_mapping(cls, m) -> "Intrinsics":
        """Build from any mapping with keys fx, fy, cx, cy (and optional skew)."""
        return cls(float(m["fx"]), float(m["fy"]), float(m["cx"]), float(m["cy"]),
                   float(m.get("skew", 0.0)) if hasattr(m, "get") else float(m["skew"]))


@dataclass(frozen=True)
class Distortion:
    """Brown-Conrady lens distortion (OpenCV order k1, k2, p1, p2, k3[, k4, k5, k6]).

    ``k4..k6`` are the denominator terms of OpenCV's rational model; zero means
    the plain polynomial model.
    """

    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    k3: float = 0.0
    k4: float = 0.0
    k5: float = 0.0
    k6: float = 0.0

    def opencv(self) -> np.ndarray:
        """Coefficients in OpenCV's order (5 or, for the rational model, 8)."""
        c = [self.k1, self.k2, self.p1, self.p2, self.k3]
        if self.is_rational:
            c += [self.k4, self.k5, self.k6]
        return np.array(c, dtype=float)

    @property
    def is_rational(self) -> bool:
        """Whether OpenCV's rational model (k4..k6) is in use."""
        return any(v != 0.0 for v in (self.k4, self.k5, self.k6))

    @property
    def is_zero(self) -> bool:
        """Whether there is no distortion at all."""
        return all(getattr(self, f.name) == 0.0 for f in fields(self))

    def as_dict(self) -> dict[str, float]:
        """Plain-number dict (for YAML and HDF5 attributes)."""
        return {k: float(v) for k, v in asdict(self).items()}

    @classmethod
    def from_mapping(cls, m) -> "Distortion":
        """Build from a mapping; missing coefficients are zero."""
        return cls(**{f.name: float(m[f.name]) for f in fields(cls) if f.name in m})


@dataclass(frozen=True)
class SensorInfo:
    """What a recording says about its camera (the ``/`` attributes and ``/camera``)."""

    sensor: str
    width: int
    height: int
    modulation_hz: float
    integration_time_s: float
    frame_rate_hz: float
    intrinsics: Intrinsics | None = None
    distortion: Distortion = field(default_factory=Distortion)

    @property
    def wavelength_m(self) -> float:
        """Modulation wavelength lambda_mod = c / f_mod [m]."""
        return SPEED_OF_LIGHT_M_S / self.modulation_hz

    @property
    def unambiguous_range_m(self) -> float:
        """lambda_mod / 2 [m]: distances wrap beyond this."""
        return 0.5 * self.wavelength_m
