"""A batch that imports depth-only NumPy recordings and corrects them with a distance calibration.

The calibration comes from ``rimproc calibrate distance`` on an imported
depth-only track line (reference distances from a CSV, the real-data path);
the batch's corrected distances must beat the raw ones against the truth.
"""

from __future__ import annotations

import json

import numpy as np

from rimproc.cli import main
from rimproc.io import open_recording

W, H = 24, 18
FX, FY, CX, CY = 30.0, 30.0, 11.5, 8.5
MOD_HZ = 20e6
HALF_WAVELENGTH_M = 299_792_458.0 / MOD_HZ / 2


def _ray_z() -> np.ndarray:
    v, u = np.mgrid[0:H, 0:W].astype(float)
    x, y = (u - CX) / FX, (v - CY) / FY
    return 1.0 / np.sqrt(x * x + y * y + 1.0)


def cyclic_error_m(range_m: np.ndarray) -> np.ndarray:
    """A cyclic error with 4 periods over the unambiguous range (the third and fifth harmonics' beat)."""
    return 0.04 * np.sin(2 * np.pi * 4 * range_m / HALF_WAVELENGTH_M + 0.3)


def _plane_npz(path, distances_m, frames_each: int, rng: np.random.Generator):
    """Planes perpendicular to the optical axis at ``distances_m``: measured radial distance with the cyclic
    error and 2 mm noise; returns the true radial ranges (T, H, W)."""
    truth = np.concatenate([np.repeat((d / _ray_z())[None], frames_each, axis=0) for d in distances_m])
    meas = truth + cyclic_error_m(truth) + rng.normal(0.0, 0.002, truth.shape)
    np.savez(path, distance=meas.astype(np.float32), time_s=np.arange(len(truth)) * 0.1, modulation_hz=MOD_HZ,
             fx=FX, fy=FY, cx=CX, cy=CY)
    return truth


def test_import_and_correct_batch(tmp_path):
    rng = np.random.default_rng(11)
    steps = np.round(np.arange(0.8, 6.5, 0.25), 3)
    _plane_npz(tmp_path / "trackline.npz", steps, 3, rng)
    track = tmp_path / "trackline.h5"
    assert main(["import", "npz", str(tmp_path / "trackline.npz"), "-o", str(track), "--quiet"]) == 0
    ref = tmp_path / "ref.csv"
    ref.write_text("frame,reference_distance_m\n" + "".join(f"{i},{steps[i // 3]}\n" for i in range(3 * steps.size)))
    cal = tmp_path / "cal.yaml"
    assert main(["calibrate", "distance", str(track), "--reference", str(ref), "-o", str(cal), "--quiet"]) == 0

    inputs, truths = [], []
    for k, dists in enumerate(([1.37, 2.91], [3.62, 4.88])):
        f = tmp_path / f"scene{k}.npz"
        truths.append(_plane_npz(f, dists, 2, rng))
        inputs.append(f)
    pipe = tmp_path / "p.yaml"
    pipe.write_text("stages:\n  - import: {kind: npz}\n  - correct: {calibration: cal.yaml}\n")
    out = tmp_path / "out"
    assert main(["batch", *map(str, inputs), "--pipeline", str(pipe), "-o", str(out), "--workers", "1",
                 "--quiet"]) == 0
    for f, truth in zip(inputs, truths):
        with open_recording(out / f.stem / "recording.h5") as raw, open_recording(out / f.stem / "corrected.h5") as c:
            rms_raw = np.sqrt(np.nanmean((raw.distance[:] - truth) ** 2))
            rms_cor = np.sqrt(np.nanmean((c.distance[:] - truth) ** 2))
        assert rms_raw > 0.02
        assert rms_cor < 0.3 * rms_raw, (rms_raw, rms_cor)
    # the calibration's content is part of the pipeline's identity: editing it makes every input stale
    from rimproc.batch_pipeline import load_pipeline
    stamp = json.loads((out / "scene0" / "stamp.json").read_text())
    assert load_pipeline(pipe).digest == stamp["pipeline_sha256"]
    cal.write_text(cal.read_text() + "\n# edited\n")
    assert load_pipeline(pipe).digest != stamp["pipeline_sha256"]
