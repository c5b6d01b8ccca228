"""When each of the four taps integrates within a frame: per-preset schemes and the instants to render.

A frame's timestamp is the middle of its integration, which lasts the
sensor's ``integration_time_s`` T. Each tap integrates over a window inside
[-T/2, T/2] around it; a renderer that evaluates the scene at those windows
(``time_subsamples`` instants a window, at the midpoints of equal parts) sees
moving edges mix surfaces across the taps: the motion artefact of ToF cameras
(Keller and Kolb 2009; CamSim's sub-frame time stamps).

Schemes (assumptions, stated; no datasheet gives the sub-frame timing):

* SR-3000: two storage gates a pixel, so two acquisitions of T/2 each,
  taps (0, 2) first and (1, 3) second, without a gap (the sensor model's
  "two storage gates, two acquisitions" charge split).
* SR-2: four sequential acquisitions of T/4, tap 0 first (a one-tap
  lock-in pixel, Lange and Seitz 2001).

References
----------
Keller, Kolb, "Real-time simulation of time-of-flight sensors", Simulation
Modelling Practice and Theory 17 (2009). Lambers, Hoberg, Kolb, "Simulation of
time-of-flight sensors for evaluation of chip layout variants", IEEE Sensors
Journal 15 (2015) (CamSim). Lange, Seitz, "Solid-state time-of-flight range
camera", IEEE J. Quantum Electronics 37 (2001).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TapTiming", "TAP_TIMINGS", "tap_timing_for", "sample_offsets_s"]


@dataclass(frozen=True)
class TapTiming:
    """Integration windows of the four taps, as fractions of the integration time.

    Attributes
    ----------
    start_fraction : (4,) float
        Start of tap i's window relative to the frame's integration start, in
        units of the integration time T (0 = start, 1 = end).
    duration_fraction : (4,) float
        Length of tap i's window in units of T.
    scheme : str
        What the windows describe (written to ``/truth/sensor``).
    """

    start_fraction: tuple[float, float, float, float]
    duration_fraction: tuple[float, float, float, float]
    scheme: str = ""

    def __post_init__(self):
        s, d = np.asarray(self.start_fraction, float), np.asarray(self.duration_fraction, float)
        if s.shape != (4,) or d.shape != (4,) or np.any(d <= 0) or np.any(s < 0) or np.any(s + d > 1 + 1e-12):
            raise ValueError("tap windows must be four (start, duration) pairs inside [0, 1] with duration > 0")


#: The schemes of the presets, by preset name (see the module docstring for what is assumed).
TAP_TIMINGS = {
    "SR-3000": TapTiming((0.0, 0.5, 0.0, 0.5), (0.5, 0.5, 0.5, 0.5),
                         "two acquisitions of T/2: taps 0 and 2, then taps 1 and 3 (assumed)"),
    "SR-2": TapTiming((0.0, 0.25, 0.5, 0.75), (0.25, 0.25, 0.25, 0.25),
                      "four sequential acquisitions of T/4, taps 0, 1, 2, 3 (assumed)"),
}


def tap_timing_for(sensor_name: str) -> TapTiming:
    """The scheme of a sensor (by :attr:`SensorModel.name`); KeyError for a sensor without one."""
    if sensor_name not in TAP_TIMINGS:
        raise KeyError(f"no tap timing for sensor {sensor_name!r} (known: {', '.join(sorted(TAP_TIMINGS))})")
    return TAP_TIMINGS[sensor_name]


def sample_offsets_s(timing: TapTiming, integration_time_s: float, time_subsamples: int = 1) -> np.ndarray:
    """Instants [s] at which each tap sees the scene, relative to the frame's timestamp.

    Parameters
    ----------
    timing : TapTiming
    integration_time_s : float
        T [s]; the frame's timestamp is the middle of [0, T].
    time_subsamples : int
        M instants a tap: the midpoints of M equal parts of its window.

    Returns
    -------
    float64 [4, M]
    """
    if time_subsamples < 1:
        raise ValueError(f"time_subsamples must be at least 1, got {time_subsamples}")
    s = np.asarray(timing.start_fraction, float)[:, None]
    d = np.asarray(timing.duration_fraction, float)[:, None]
    mid = (np.arange(time_subsamples) + 0.5) / time_subsamples
    return (s + d * mid[None, :] - 0.5) * float(integration_time_s)

