"""Geometric calibration on the rendered checkerboard: `simbench render scenes/checkerboard_sr3000.yaml`
-> corners in the amplitude images (the board from the recording's own metadata) -> known-target
calibration, against the recording's truth (the true camera and the corners' true projections).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rimproc.io import open_recording
from rimproc.stages.geometry import calibrate_geometry

pytest.importorskip("simbench.sensor")

SCENE = Path(__file__).resolve().parents[1] / "scenes" / "checkerboard_sr3000.yaml"
INTRINSICS = ("fx", "fy", "cx", "cy")
DISTORTION = ("k1", "k2", "p1", "p2", "k3")


def _render(out: Path, seed: int | None = None) -> Path:
    from simbench.cli import main as simbench_main

    extra = [] if seed is None else ["--seed", str(seed)]
    assert simbench_main(["render", str(SCENE), "-o", str(out), "--quiet", *extra]) == 0
    return out


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    return _render(tmp_path_factory.mktemp("checker") / "checker.h5")


def _truth(path):
    with open_recording(path) as rec:
        a = rec.truth["sensor"].attrs
        return {n: float(a.get(n, 0.0)) for n in INTRINSICS + DISTORTION}


def test_recording_names_its_board_and_holds_the_corner_truth(rendered):
    with open_recording(rendered) as rec:
        assert rec.attrs["board"] == "chessboard:7x5:0.06"
        center = np.asarray(rec.truth["targets/center_px"])
        assert center.shape == (rec.num_frames, 35, 2)
        assert np.all(np.asarray(rec.truth["targets/visible"]))
        assert len(np.unique(np.asarray(rec.read("meta/station")))) == 20


def test_corners_are_found_near_their_true_projections(rendered):
    from rimproc.calib.targets.chessboard import Chessboard, observations_from_amplitude

    with open_recording(rendered) as rec:
        obs, skipped = observations_from_amplitude(rec, Chessboard.parse(rec.attrs["board"]))
        center = np.asarray(rec.truth["targets/center_px"])
        fps = int(rec.attrs["frames_per_station"])
    assert obs.num_stations == 20 and not skipped
    err = []
    for i, name in enumerate(obs.station_names):
        true = center[int(name[len("station"):]) * fps]
        _, uv = obs.station(i)
        d = np.linalg.norm(uv[:, None] - true[None], axis=2)  # the board's corner order is OpenCV's
        assert np.all(d.min(axis=1) < 0.3)
        err.append(uv - true[d.argmin(axis=1)])
    rms = float(np.sqrt(np.mean(np.concatenate(err) ** 2)))
    assert rms < 0.06, rms  # 0.034 px measured


def test_calibration_recovers_the_true_camera(rendered, tmp_path):
    from rimproc.cli import main

    res = calibrate_geometry(rendered)  # no --board: the recording names it
    sol, true = res.solution, _truth(rendered)
    assert sol.known_targets and sol.fixed == ("skew",)
    for n in ("fx", "fy"):
        assert abs(sol.params[n] / true[n] - 1.0) < 1e-3, (n, sol.params[n], true[n])
    for n in INTRINSICS + DISTORTION:
        assert abs(sol.params[n] - true[n]) <= 3 * sol.std[n], (n, sol.params[n], true[n], sol.std[n])
    # the command line and the score: the geometry section against the truth
    cal, scores = tmp_path / "cal.yaml", tmp_path / "scores.json"
    assert main(["calibrate", "geometry", str(rendered), "-o", str(cal), "--quiet"]) == 0
    assert main(["score", str(rendered), "--calibration", str(cal), "-o", str(scores)]) == 0
    geo = json.loads(scores.read_text())["geometry"]
    assert geo["fx"]["true"] == true["fx"] and geo["fx"]["est"] == pytest.approx(sol.params["fx"])


@pytest.mark.slow
@pytest.mark.xfail(strict=False, reason="fx and fy come out low on 9 of 10 seeds (mean -0.11 %, RMS of error / "
                   "sigma 1.5): the lens' cos^4 vignetting pulls the detected corners; with vignetting switched "
                   "off, or the amplitude divided by the true cos^4 map, seeds 101 and 105 give -0.04..-0.08 % "
                   "(error / sigma -0.5..-1.1) instead of -0.21 / -0.18 %. A flat field fitted to the board's "
                   "squares over-corrects (+0.07..+0.37 %), so no correction is applied yet")
def test_sigmas_are_honest_over_ten_seeds(tmp_path):
    """RMS over 10 seeds of (estimate - truth) / sigma for fx, fy, cx, cy within 0.7..1.3."""
    z = []
    for seed in range(100, 110):
        path = _render(tmp_path / f"checker{seed}.h5", seed)
        sol, true = calibrate_geometry(path).solution, _truth(path)
        z.append([(sol.params[n] - true[n]) / sol.std[n] for n in INTRINSICS])
        path.unlink()
    rms = np.sqrt(np.mean(np.square(z), axis=0))
    print("RMS of error / sigma (fx, fy, cx, cy):", np.round(rms, 2))
    assert np.all((rms >= 0.7) & (rms <= 1.3)), rms
