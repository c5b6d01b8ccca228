"""Track-line, wall and warm-up recordings made by driving simbench.sensor.simulate_taps directly.

The plane is perpendicular to the optical axis: the true range of a pixel is
``d / z`` with ``z`` the z component of its TRUE ray (true intrinsics and
distortion of the unit), its incidence cosine is ``z``.
"""

from __future__ import annotations

import numpy as np

from rimproc.camera import pixel_rays
from rimproc.io import RecordingWriter
from rimproc.model import Intrinsics


def reduced(sensor, factor: int):
    """The same unit with a ``factor`` times smaller sensor: shorter focal length, same pixels and radiometry.

    Intrinsics scale by 1/factor; the fixed patterns are the smaller unit's own.
    """
    i = sensor.intrinsics
    n = sensor.nominal_intrinsics
    w, h = sensor.width // factor, sensor.height // factor
    return sensor.replace(width=w, height=h, focal_length_m=sensor.focal_length_m / factor,
                          intrinsics=Intrinsics(i.fx / factor, i.fy / factor, (i.cx - n.cx) / factor + (w - 1) / 2,
                                                (i.cy - n.cy) / factor + (h - 1) / 2, 0.0))


def plane(sensor, d_m: float, split: bool = True, rho_lo: float = 0.25, rho_hi: float = 0.8):
    """True range [m], reflectance and incidence cosine of a perpendicular plate at ``d_m``."""
    z = pixel_rays(sensor.width, sensor.height, sensor.intrinsics, sensor.distortion)[:, :, 0, 2]
    rho = np.full(z.shape, rho_hi)
    if split:
        rho[:, : sensor.width // 2] = rho_lo
    return d_m / z, rho, z


def write_plane_recording(path, sensor, distances_m, frames_per_step: int, seed: int, t0_s: float, dt_s: float,
                          kind: str, split: bool = True, truth: bool = True):
    """Frames of a plate at each distance; /raw taps and (optionally) the truth of DESIGN.md."""
    from simbench.sensor import PixelSamples, sensor_truth, simulate_taps

    rng = np.random.default_rng(seed)
    with RecordingWriter(path, sensor.sensor_info(), attrs={"seed": seed, "scene_kind": kind}) as w:
        t = t0_s
        for d in distances_m:
            r, rho, z = plane(sensor, d, split)
            s = PixelSamples(r[..., None], rho[..., None], z[..., None], 0.0, 0.0)
            for _ in range(frames_per_step):
                fr = {"raw": simulate_taps(s, t, sensor, rng)[None]}
                if truth:
                    fr.update({"truth/range_m": r[None].astype(np.float32),
                               "truth/reference_distance_m": np.array([d]), "meta/reference_distance_m": np.array([d]),
                               "truth/time_since_power_on_s": np.array([t]), "meta/time_since_power_on_s": np.array([t]),
                               "truth/reflectance": rho[None].astype(np.float32)})
                w.append([t], fr)
                t += dt_s
        if truth:
            attrs, ds = sensor_truth(sensor)
            for k, v in ds.items():
                w.write(f"truth/sensor/{k}", v)
    return path
