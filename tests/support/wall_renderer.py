"""An analytic fronto-parallel wall renderer for the bench tests and benchmarks.

The bench and the dataset generator render with a registered renderer
(:mod:`simbench.renderers`); the tests register :func:`render` below (a
plane at ``distance_m`` seen by a pinhole camera, taps from the DESIGN tap
model plus Gaussian read noise), so the bench machinery is exercised on recordings whose truth is exact.

Scene file (YAML)::

    synthetic: {distance_m: 2.0, width: 16, height: 12, frames: 6, amplitude_dn: 2000,
                offset_dn: 10000, noise_dn: 20, delay_s: 0.0}
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import yaml

from rimproc.camera import zdepth_to_radial
from rimproc.io import RecordingWriter
from rimproc.model import Intrinsics, SensorInfo

MODULATION_HZ = 20e6


def wall_range_m(width: int, height: int, intr: Intrinsics, distance_m: float) -> np.ndarray:
    """True radial range [m] (H, W) to the plane z = distance_m."""
    return zdepth_to_radial(np.full((height, width), distance_m), intr)


def render(scene, out, seed: int = 0, frames: int | None = None) -> None:
    """Render the synthetic wall scene ``scene`` to the recording ``out``."""
    spec = yaml.safe_load(Path(scene).read_text())["synthetic"]
    w, h = int(spec.get("width", 16)), int(spec.get("height", 12))
    n = int(spec.get("frames", 6)) if frames is None else min(int(frames), int(spec.get("frames", 6)))
    d_m = float(spec.get("distance_m", 2.0))
    a_dn, b_dn = float(spec.get("amplitude_dn", 2000)), float(spec.get("offset_dn", 10000))
    sigma_dn = float(spec.get("noise_dn", 20))
    intr = Intrinsics(fx=1.2 * w, fy=1.2 * w, cx=(w - 1) / 2, cy=(h - 1) / 2)
    sensor = SensorInfo("synthetic", w, h, MODULATION_HZ, 1e-3, 10.0, intr)
    rng = np.random.default_rng(seed)
    r_m = wall_range_m(w, h, intr, d_m)
    phi = 4 * np.pi * MODULATION_HZ * r_m / 299_792_458.0
    taps_clean = b_dn + a_dn * np.cos(phi[None] + np.arange(4)[:, None, None] * np.pi / 2)
    with RecordingWriter(out, sensor, attrs={"scene": Path(scene).stem, "seed": seed, "scene_kind": "wall"}) as wr:
        for i in range(n):
            taps = np.clip(np.rint(taps_clean + rng.normal(0, sigma_dn, taps_clean.shape)), 0, 65535)
            wr.append(time_s=[i / 10.0], frames={"raw": taps.astype(np.uint16)[None],
                                                 "truth/range_m": r_m.astype(np.float32)[None]})
            if spec.get("delay_s"):
                time.sleep(float(spec["delay_s"]))
        wr.write("truth/reference_distance_m", np.full(n, d_m))
        wr.write("meta/reference_distance_m", np.full(n, d_m))


def write_scene(path: Path, **spec) -> Path:
    """Write a synthetic scene file."""
    path.write_text(yaml.safe_dump({"synthetic": spec}))
    return path
