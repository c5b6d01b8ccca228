"""An analytic fronto-parallel wall renderer for the bench tests, and tests of it against its noise model.

The bench and the dataset generator take a renderer ``"module:function"``;
the tests use :func:`render` below (a plane at ``distance_m`` seen by a
pinhole camera, taps from the DESIGN tap model plus Gaussian read noise), so
the bench machinery is exercised on recordings whose truth is exact.

Scene file (YAML)::

    synthetic: {distance_m: 2.0, width: 16, height: 12, frames: 6, amplitude_dn: 2000,
                offset_dn: 10000, noise_dn: 20, delay_s: 0.0}
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import yaml

from rimproc.camera import pixel_rays, zdepth_to_radial
from rimproc.decode import DecodeParams, decode
from rimproc.io import RecordingWriter, open_recording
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


def write_scene(path: Path, **spec) -> Path:
    """Write a synthetic scene file."""
    path.write_text(yaml.safe_dump({"synthetic": spec}))
    return path


def test_render_truth_is_the_plane(tmp_path):
    scene = write_scene(tmp_path / "w.yaml", distance_m=3.0, width=20, height=10, frames=2)
    render(scene, tmp_path / "r.h5", seed=1)
    with open_recording(tmp_path / "r.h5") as rec:
        rays = pixel_rays(rec.width, rec.height, rec.sensor.intrinsics)[..., 0, :]
        pts = rays * rec.read("truth/range_m", 0)[..., None]
        np.testing.assert_allclose(pts[..., 2], 3.0, rtol=1e-6)
        assert rec.num_frames == 2 and rec.attrs["seed"] == 1


def test_decoded_noise_matches_the_noise_model(tmp_path):
    # sigma_D = lambda/(4 pi) * sigma_phi with sigma_phi = sigma / (sqrt(2) A) for I = c0 - c2 = 2A cos(phi)
    a_dn, sigma_dn = 1500.0, 30.0
    scene = write_scene(tmp_path / "w.yaml", distance_m=2.0, width=40, height=30, frames=20,
                        amplitude_dn=a_dn, noise_dn=sigma_dn)
    render(scene, tmp_path / "r.h5", seed=3)
    with open_recording(tmp_path / "r.h5") as rec:
        dec = decode(rec.raw[:], DecodeParams(MODULATION_HZ))
        err = dec.distance_m - rec.read("truth/range_m")
    predicted = 299_792_458.0 / MODULATION_HZ / (4 * np.pi) * sigma_dn / (np.sqrt(2) * a_dn)
    n = err.size
    assert abs(np.std(err) / predicted - 1) < 5 / np.sqrt(2 * n) + 0.01
    assert abs(np.mean(err)) < 5 * predicted / np.sqrt(n) + 1e-4


def test_same_seed_same_bytes(tmp_path):
    scene = write_scene(tmp_path / "w.yaml", frames=3)
    render(scene, tmp_path / "a.h5", seed=5)
    render(scene, tmp_path / "b.h5", seed=5)
    with open_recording(tmp_path / "a.h5") as a, open_recording(tmp_path / "b.h5") as b:
        assert np.array_equal(a.raw[:], b.raw[:])
