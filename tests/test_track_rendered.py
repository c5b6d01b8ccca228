"""3D body centres of a rendered walker: error against the simulator's truth within the noise bound.

A reduced ``walk_one`` (15 frames, SR-3000 at 5 Hz, 3 x 3 sub-rays) is
rendered with the sensor's range noise on and its systematic range errors
(cyclic error, FPN, amplitude offset, warm-up) off -- those are the distance
calibration's job (``rimproc correct`` / ``track --calibration``) -- and
tracked with the true intrinsics and distortion. The tolerance is derived:
the body-centre estimator run on the noise-free truth range images gives the
model's own error (gait, the visible surface against the pelvis), and the
per-frame range noise adds ``1.2533 sigma_r / sqrt(n)`` (the standard error of
a median of n pixels with per-pixel noise sigma_r, both measured on the
recording) along the viewing ray; three of those on top.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from rimproc.io import open_recording
from rimproc.model import Distortion, Intrinsics
from rimproc.score.tracking import score_tracking
from rimproc.track.background import background_from_frames
from rimproc.track.multi import MultiTracker, TrackerParams
from rimproc.track.runner import read_distance, run_tracker, write_track_files

ROOT = Path(__file__).resolve().parents[1]
FRAMES = 15


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    scene = yaml.safe_load((ROOT / "scenes" / "walk_one.yaml").read_text())
    scene["sensor"]["overrides"] = {"cyclic": False, "fpn": False, "amplitude_offset": False, "warmup": False}
    work = tmp_path_factory.mktemp("walk")
    (work / "walk.yaml").write_text(yaml.safe_dump(scene))
    rec_path = work / "walk.h5"
    subprocess.run([sys.executable, "-m", "simbench.cli", "render", str(work / "walk.yaml"), "-o", str(rec_path),
                    "--frames", str(FRAMES), "--quiet"], check=True, cwd=ROOT)
    return rec_path, work


def _true_camera(rec):
    a = rec.truth["sensor"].attrs
    return (Intrinsics(float(a["fx"]), float(a["fy"]), float(a["cx"]), float(a["cy"]), float(a["skew"])),
            Distortion(float(a["k1"]), float(a["k2"]), float(a["p1"]), float(a["p2"]), float(a["k3"])))


def _noise_bound_m(rec) -> tuple[float, float]:
    """(sigma_r, standard error of the median over the person's pixels) [m], measured on the recording."""
    ids = rec.read("truth/people/ids")
    resid, counts = [], []
    for i, d in read_distance(rec):
        person = rec.read("truth/instance", i) == ids[0]
        r = d[person] - rec.read("truth/range_m", i)[person]
        r = r[np.isfinite(r)]
        resid.append(r)
        counts.append(r.size)
    r = np.concatenate(resid)
    sigma_r = 1.4826 * float(np.median(np.abs(r - np.median(r))))
    return sigma_r, 1.2533 * sigma_r / np.sqrt(float(np.median(counts)))


def _model_rmse_m(rec, intr, dist, params) -> float:
    """RMS error of the same tracker's body centres on the noise-free truth range images."""
    frames = np.stack([rec.read("truth/range_m", i) for i in range(rec.num_frames)]).astype(float)
    tracker = MultiTracker(background_from_frames(frames, params.background), intr, dist, params,
                           np.random.default_rng(0))
    pose = rec.read("truth/camera_pose")
    truth = rec.read("truth/people/position_m")[:, 0]
    err = []
    for i, frame in enumerate(frames):
        for out in tracker.step(float(rec.time_s[i]), frame, pose if pose.ndim == 2 else pose[i]):
            err.append(np.sum((out.position_m - truth[i]) ** 2))
    assert len(err) >= FRAMES - 1
    return float(np.sqrt(np.mean(err)))


@pytest.mark.parametrize("method", ["threshold", "condensation"])
def test_walker_3d_error_within_noise_bound(walk, method):
    rec_path, work = walk
    params = TrackerParams(method=method)
    with open_recording(rec_path) as rec:
        intr, dist = _true_camera(rec)
        rows, _ = run_tracker(rec, params, np.random.default_rng(0), intr, dist)
        out = work / method
        write_track_files(rows, out)
        scores = score_tracking(rec, out)
        sigma_r, sigma_med = _noise_bound_m(rec)
        model = _model_rmse_m(rec, intr, dist, TrackerParams(method="threshold", smooth_accel_m_s2=None))
    assert 0.05 < sigma_r < 0.6  # SR-3000 at 4-6 m: the noise the bound is about
    assert scores["mota"] >= 0.98
    rmse = scores["trajectory_rmse_m"]
    assert rmse <= model + 3.0 * sigma_med, (rmse, model, sigma_med)
    assert rmse <= 0.05, (rmse, model, sigma_med)
