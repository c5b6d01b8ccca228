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
from rimproc.stages.geometry import GeometryOptions, calibrate_geometry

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


@pytest.fixture(scope="module")
def wall(tmp_path_factory):
    """The distance calibration's wall (scenes/wall_sr3000.yaml), seen by the same SR-3000 unit."""
    from simbench.cli import main as simbench_main

    out = tmp_path_factory.mktemp("wall") / "wall.h5"
    scene = SCENE.parent / "wall_sr3000.yaml"
    assert simbench_main(["render", str(scene), "-o", str(out), "--quiet"]) == 0
    return out


def test_the_walls_gain_is_the_cameras(wall):
    """The gain measured on the wall against the renderer's own: vignetting x emitter cone x PRNU."""
    from rimproc.calib.wall_gain import gain_from_wall

    gain = gain_from_wall(wall)
    with open_recording(wall) as rec:
        true = np.asarray(rec.truth["sensor/relative_illumination"]) * np.asarray(rec.truth["sensor/prnu"])
    true /= np.median(true)
    dev = gain / true - 1.0
    assert np.ptp(true) > 0.75  # the SR-3000's gain falls to ~0.2 of its centre's at the corners
    assert float(np.sqrt(np.mean(dev ** 2))) < 0.025  # 0.0145 measured (100 frames of shot noise)


def test_calibration_with_the_walls_gain(rendered, wall, tmp_path, capsys):
    """``rimproc calibrate geometry REC.h5 --wall WALL.h5``: the truth within 3 sigma (fx's sigma is ~0.09 %
    here), the wall in the provenance; --wall on a recording without a board is refused."""
    from rimproc.calibration import Calibration
    from rimproc.cli import main
    from tests.support.refusal import assert_refused

    cal = tmp_path / "cal.yaml"
    assert main(["calibrate", "geometry", str(rendered), "--wall", str(wall), "-o", str(cal), "--quiet"]) == 0
    written = Calibration.read(cal)
    true = _truth(rendered)
    sol = calibrate_geometry(rendered, options=GeometryOptions(wall=wall)).solution
    for n in INTRINSICS + DISTORTION:
        assert abs(sol.params[n] - true[n]) <= 3 * sol.std[n], (n, sol.params[n], true[n], sol.std[n])
    assert written.camera.intrinsics.fx == pytest.approx(sol.params["fx"])
    assert str(wall) in written.sections["provenance"][-1]["inputs"]
    out2 = tmp_path / "c2.yaml"
    assert_refused(main, ["calibrate", "geometry", str(wall), "--wall", str(wall), "-o", str(out2)], capsys,
                   names=wall, problem="has no board", inputs=[wall], output=out2)


def test_station_weights_through_the_command(rendered, wall, tmp_path, capsys):
    """``--weights components``: each station's corner precision in CAL.yaml, the near fronto-parallel
    stations (largest corner errors) weighted least, the truth within 3 sigma."""
    from rimproc.calibration import Calibration
    from rimproc.cli import main

    cal = tmp_path / "cal.yaml"
    assert main(["calibrate", "geometry", str(rendered), "--wall", str(wall), "--weights", "components",
                 "-o", str(cal)]) == 0
    assert "weights: each station's own corner precision" in capsys.readouterr().out
    geo = Calibration.read(cal).sections["geometry"]
    assert geo["image_weights"] == "variance components"
    vc = geo["variance_components"]
    assert vc["groups"] == "stations" and vc["converged"]
    sig = np.array(list(vc["station_sigma_px"].values()))
    assert len(sig) >= 18 and np.all(sig > 0.005) and sig.max() > 2 * sig.min()
    sol = calibrate_geometry(rendered, options=GeometryOptions(wall=wall, weights="components")).solution
    true = _truth(rendered)
    for n in INTRINSICS + DISTORTION:
        assert abs(sol.params[n] - true[n]) <= 3 * sol.std[n], (n, sol.params[n], true[n], sol.std[n])


@pytest.mark.slow
def test_sigmas_are_honest_over_ten_seeds(tmp_path, wall):
    """RMS over 10 seeds of (estimate - truth) / sigma for fx, fy, cx, cy within 0.7..1.3.

    The corners are found on the amplitude divided by the camera's gain measured on the wall
    (``--wall``): without it, the vignetting pulls the corners and fx and fy come out low on 9 of
    the 10 seeds (mean -0.11 %, RMS of error / sigma 1.5). Each station is weighted by its own
    corner precision (``--weights components``): the detector's error is mostly deterministic and
    differs between stations (0.02-0.09 px), so with equal weights cx's sigma was too small
    (RMS 1.46; 0.73 / 0.77 / 1.46 / 0.81 for fx, fy, cx, cy).
    """
    z = []
    opts = GeometryOptions(wall=wall, weights="components")
    for seed in range(100, 110):
        path = _render(tmp_path / f"checker{seed}.h5", seed)
        sol, true = calibrate_geometry(path, options=opts).solution, _truth(path)
        z.append([(sol.params[n] - true[n]) / sol.std[n] for n in INTRINSICS])
        path.unlink()
    rms = np.sqrt(np.mean(np.square(z), axis=0))
    print("error / sigma per seed (fx, fy, cx, cy):", np.round(z, 2).tolist())
    print("RMS of error / sigma (fx, fy, cx, cy):", np.round(rms, 2))
    assert np.all((rms >= 0.7) & (rms <= 1.3)), rms
