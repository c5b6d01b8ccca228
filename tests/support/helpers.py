"""Domain-aware assertions and small builders shared by the tests."""

from __future__ import annotations

import numpy as np

from rimproc.model import Distortion, Intrinsics, SensorInfo


def phase_difference(a, b) -> np.ndarray:
    """Signed difference a - b wrapped to (-pi, pi]."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    return (d + np.pi) % (2 * np.pi) - np.pi


def assert_phase_close(actual, desired, atol: float) -> None:
    """Assert two phase arrays agree within ``atol`` rad, insensitive to 2*pi."""
    err = np.abs(phase_difference(actual, desired))
    assert np.all(err <= atol), f"max phase error {err.max():.3e} rad > {atol:.1e}"


def synth_taps(phase, amplitude, offset) -> np.ndarray:
    """Ideal taps c_i = B + A cos(phi + i pi/2) as float64 [..., 4, H, W] (not rounded)."""
    phase, amplitude, offset = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (phase, amplitude, offset)))
    k = np.arange(4).reshape((4,) + (1,) * 2)
    return offset[..., None, :, :] + amplitude[..., None, :, :] * np.cos(phase[..., None, :, :] + k * np.pi / 2)


def small_sensor(width: int = 8, height: int = 6) -> SensorInfo:
    """A tiny SensorInfo for I/O tests."""
    return SensorInfo("TEST", width, height, 20e6, 1e-3, 10.0,
                      Intrinsics(10.0, 10.0, (width - 1) / 2, (height - 1) / 2),
                      Distortion(k1=-0.1, k2=0.01))
