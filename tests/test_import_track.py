"""rimproc track on depth-only recordings imported from a ROS bag (no /raw, no truth), alone and in a batch."""

from __future__ import annotations

import csv
import json

import numpy as np

from rimproc.cli import main
from rimproc.io import open_recording
from rimproc.model import Distortion, Intrinsics
from tests.support.bags import TOPIC_D, write_bag
from tests.support.import_scene import Scene, opencv_rays, ray_box

TW, TH = 176, 144
T_INTR = Intrinsics(fx=200.0, fy=200.0, cx=87.6, cy=71.3)
T_DIST = Distortion(k1=-0.12, k2=0.02)
EMPTY = 8          # frames before the person enters the view


def person_scene(frames: int = 28, rate_hz: float = 10.0) -> tuple[Scene, np.ndarray, np.ndarray]:
    """A wall at 5 m and a floor 1.2 m below the camera; a 1.75 m tall box 'person' walks across at 3 m.

    Returns the scene, the true body centres (T, 3) in the camera frame [m] (NaN while out of view),
    and the true pixel boxes (T, 4) u_min, v_min, u_max, v_max (NaN while out of view).
    """
    d = opencv_rays(T_INTR, T_DIST, TW, TH)
    with np.errstate(divide="ignore", invalid="ignore"):
        wall = np.where(d[..., 2] > 0, 5.0 / d[..., 2], np.inf)
        floor = np.where(d[..., 1] > 0, 1.2 / d[..., 1], np.inf)
    room = np.minimum(wall, floor)
    dist = np.empty((frames, TH, TW))
    centre = np.full((frames, 3), np.nan)
    box = np.full((frames, 4), np.nan)
    for k in range(frames):
        x0 = -1.6 + 0.1 * (k - EMPTY) if k >= EMPTY else -20.0
        lo, hi = np.array([x0, -0.55, 3.0]), np.array([x0 + 0.45, 1.2, 3.3])
        t = ray_box(d, lo, hi)
        dist[k] = np.minimum(room, t)
        hit = np.isfinite(t) & (t <= room)
        if hit.sum() > 50:
            v, u = np.nonzero(hit)
            box[k] = [u.min(), v.min(), u.max(), v.max()]
            centre[k] = (lo + hi) / 2
    z = dist * d[..., 2]
    amp = np.full(dist.shape, 800, np.uint16)
    t_s = 50.0 + np.arange(frames) / rate_hz
    return Scene(T_INTR, T_DIST, dist, z, d[..., 2], amp, t_s), centre, box


def _read_tracks(path) -> np.ndarray:
    """tracks.csv rows with columns 8-10 (-1 in the MOTChallenge 2D file) filled from trajectories_3d.csv."""
    with open(path) as f:
        rows = np.array([[float(v) for v in r] for r in csv.reader(f) if r]).reshape(-1, 10)
    assert np.all(rows[:, 7:10] == -1)
    with open(path.parent / "trajectories_3d.csv") as f:
        xyz = {(int(r["frame"]), int(r["id"])): [float(r["x_m"]), float(r["y_m"]), float(r["z_m"])]
               for r in csv.DictReader(f)}
    for r in rows:
        r[7:10] = xyz[(int(r[0]), int(r[1]))]
    return rows


def _check_tracks(tracks: np.ndarray, box: np.ndarray, centre: np.ndarray | None = None) -> None:
    assert len(tracks) > 0, "no tracks written"
    visible = np.flatnonzero(np.isfinite(box[:, 0]))
    hits = 0
    err_x, err_z = [], []
    for f in visible:
        rows = tracks[tracks[:, 0] == f + 1]
        for r in rows:
            u = r[2] + (r[4] - 1) / 2
            v = r[3] + (r[5] - 1) / 2
            if box[f, 0] <= u <= box[f, 2] and box[f, 1] <= v <= box[f, 3]:
                hits += 1
                if centre is not None:
                    err_x.append(r[7] - centre[f, 0])
                    err_z.append(r[9] - centre[f, 2])
                break
    # the tracker's quality is tested by its own suite; here: it runs on imported data and finds the person
    assert hits >= 0.9 * len(visible), f"person found in {hits} of {len(visible)} frames"
    if centre is not None:
        # camera-frame body centre from imported radial distance + camera_info intrinsics: the lateral
        # error is small against the 0.45 m body width once the person is fully in view (entry frames
        # see only part of the body), and depth lands between the front face (3.0 m) and the centre
        err_x, err_z = np.abs(err_x), np.abs(err_z)
        assert np.median(err_x) < 0.03 and np.max(err_x) < 0.15, err_x
        assert np.max(err_z) < 0.15, err_z


def test_track_runs_on_an_imported_depth_only_recording(tmp_path):
    sc, centre, box = person_scene()
    bag = write_bag(tmp_path / "walk.bag", sc, amplitude=False)
    rec = tmp_path / "walk.h5"
    assert main(["import", "rosbag", str(bag), "-o", str(rec), "--distance-topic", TOPIC_D, "--quiet"]) == 0
    with open_recording(rec) as r:
        assert r.raw is None and not r.has_truth
    out = tmp_path / "tracks"
    assert main(["track", str(rec), "-o", str(out), "--background-frames", str(EMPTY), "--particles", "300",
                 "--no-plots", "--quiet"]) == 0
    _check_tracks(_read_tracks(out / "tracks.csv"), box, centre)
    assert (out / "trajectories_3d.csv").exists()


def test_batch_import_track_score_skips_score_without_truth(tmp_path):
    sc, centre, box = person_scene()
    bag = write_bag(tmp_path / "walk.bag", sc, amplitude=False)
    stages = [f"  - import: {{kind: rosbag, distance_topic: {TOPIC_D}}}",
              f"  - track: {{method: threshold, background_frames: {EMPTY}, no_plots: true}}", "  - score"]
    pipe = tmp_path / "p.yaml"
    pipe.write_text("stages:\n" + "\n".join(stages) + "\n")
    out = tmp_path / "out"
    assert main(["batch", str(bag), "--pipeline", str(pipe), "-o", str(out), "--workers", "1", "--quiet"]) == 0
    row = json.loads((out / "summary.json").read_text())["inputs"][0]
    assert row["status"] == "ok"
    assert row["stages"]["score"] == "skipped: no ground truth"
    assert not (out / "walk" / "scores.json").exists()
    _check_tracks(_read_tracks(out / "walk" / "tracks" / "tracks.csv"), box)
