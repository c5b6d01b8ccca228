"""The camera's amplitude gain measured on a flat wall (rimproc.calib.wall_gain), on analytic walls.

Amplitude ``A = G * rho * cos(incidence) / r^2`` of a plane at any orientation, with a known
gain ``G`` (a cos^4 fall-off times a random pixel pattern): the measured gain must equal
``G / median(G)``, from decoded frames and from raw taps alike.
"""

from __future__ import annotations

import numpy as np
import pytest

from rimproc.camera import Distortion, Intrinsics, pixel_rays
from rimproc.calib.wall_gain import gain_from_wall
from rimproc.errors import InputError
from rimproc.io import RecordingWriter, SensorInfo
from tests.support.helpers import synth_taps

W, H = 40, 30
INTR = Intrinsics(30.0, 30.0, (W - 1) / 2, (H - 1) / 2)


def _plane(normal, d_m):
    """Range [m] and cos(incidence) of the plane n.x = d along every pixel's ray."""
    rays = pixel_rays(W, H, INTR, Distortion())[:, :, 0, :]
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    cos_inc = rays @ n
    return d_m / cos_inc, cos_inc


def _gain(rng):
    rays = pixel_rays(W, H, INTR, Distortion())[:, :, 0, :]
    return rays[:, :, 2] ** 4 * (1.0 + 0.02 * rng.standard_normal((H, W)))


def _write(path, gain, normal=(0.2, -0.1, 1.0), d_m=2.0, raw=False, frames=3):
    r, cos_inc = _plane(normal, d_m)
    amp = (40_000.0 if raw else 800.0) * gain * 0.6 * cos_inc / r ** 2
    sensor = SensorInfo("TEST", W, H, 20e6, 1e-3, 10.0, INTR, Distortion())
    with RecordingWriter(path, sensor, attrs={"scene_kind": "wall"}) as w:
        for i in range(frames):
            if raw:
                phase = 4 * np.pi * 20e6 * r / 299_792_458.0
                fr = {"raw": np.round(synth_taps(phase, amp, 30_000.0)).astype(np.uint16)[None]}
            else:
                fr = {"distance": r[None], "amplitude": amp[None]}
            w.append(time_s=[0.1 * i], frames=fr)
    return path


@pytest.mark.parametrize("normal", [(0.0, 0.0, 1.0), (0.3, -0.2, 1.0)])
def test_gain_of_a_tilted_wall_is_the_cameras_own(tmp_path, normal):
    g = _gain(np.random.default_rng(5))
    est = gain_from_wall(_write(tmp_path / "wall.h5", g, normal=normal))
    np.testing.assert_allclose(est, g / np.median(g), rtol=1e-6)


def test_gain_from_raw_taps(tmp_path):
    g = _gain(np.random.default_rng(6))
    est = gain_from_wall(_write(tmp_path / "wall.h5", g, raw=True))
    # the taps are rounded to integers: at amplitudes of 530-5,800 DN that moves the gain by up to
    # 1.6e-3 (the amplitude's rounding, and the distance's, cubed)
    np.testing.assert_allclose(est, g / np.median(g), rtol=2e-3)


def test_a_recording_that_is_not_a_wall_is_refused(tmp_path):
    g = _gain(np.random.default_rng(7))
    path = tmp_path / "dark.h5"
    sensor = SensorInfo("TEST", W, H, 20e6, 1e-3, 10.0, INTR, Distortion())
    with RecordingWriter(path, sensor, attrs={"scene_kind": "wall"}) as w:
        dist = np.full((H, W), np.nan)
        dist[:5] = 2.0
        w.append(time_s=[0.0], frames={"distance": dist[None], "amplitude": g[None]})
    with pytest.raises(InputError, match="dark.h5.*not a wall filling the image"):
        gain_from_wall(path)
