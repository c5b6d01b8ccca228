"""The analytic wall renderer of :mod:`tests.support.wall_renderer` against its noise model."""

from __future__ import annotations

import numpy as np

from rimproc.camera import pixel_rays
from rimproc.decode import DecodeParams, decode
from rimproc.io import open_recording
from tests.support.wall_renderer import MODULATION_HZ, render, write_scene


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
