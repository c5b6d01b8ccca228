"""Geometric calibration end to end on the rendered LED field: `simbench render` -> LED extraction ->
GTSAM self-calibrating bundle adjustment, against the recording's truth (true camera, true centres).

Tolerances come from the data: the detections' error against truth is bounded by the error the
same extractor makes on an ideal image of the same LED discs (through the scene's lens onto the
pixels' sensitive areas, or pixel coverage for a scene without optics: the pixelisation of the spot)
combined with the noise seen between a station's two frames; the
adjustment must recover the true focal lengths and principal point within 3 of its own sigmas.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rimproc.calib.bundle import bundle_adjust, BundleOptions
from rimproc.calib.targets import LedBoard, extract_station, observations_from_recording, station_of_frames
from rimproc.io import open_recording
from rimproc.model import Distortion, Intrinsics

pytest.importorskip("simbench.sensor")

SCENE = Path(__file__).resolve().parents[1] / "scenes" / "ledfield_sr2.yaml"
BOARD = LedBoard.default()
REDUCED_STATIONS = 12


def _render(out: Path, *extra: str) -> Path:
    from simbench.cli import main as simbench_main

    assert simbench_main(["render", str(SCENE), "-o", str(out), "--quiet", *extra]) == 0
    return out


@pytest.fixture(scope="module")
def reduced(tmp_path_factory):
    return _render(tmp_path_factory.mktemp("led") / "led12.h5", "--frames", str(REDUCED_STATIONS))


def _true_camera(rec):
    a = rec.truth["sensor"].attrs
    intr = Intrinsics(float(a["fx"]), float(a["fy"]), float(a["cx"]), float(a["cy"]), float(a.get("skew", 0.0)))
    dist = Distortion(k1=float(a["k1"]), k2=float(a["k2"]), p1=float(a["p1"]), p2=float(a["p2"]))
    return intr, dist


def _errors(rec, obs):
    """Detected minus true centre (N, 2) of every observation, truth from the station's first frame."""
    station = station_of_frames(rec)
    center = np.asarray(rec.truth["targets/center_px"])
    ids = [s.decode() for s in rec.truth["targets/ids"][:]]
    col = {tid: ids.index(tid) for tid in obs.target_ids}
    first = {f"station{int(s):03d}": int(np.flatnonzero(station == s)[0]) for s in np.unique(station)}
    true = np.array([center[first[obs.station_names[i]], col[obs.target_ids[t]]]
                     for i, t in zip(obs.station_index, obs.target_index)])
    return obs.uv_px - true


def _ideal_error_rms(rec) -> float:
    """RMS error of the extractor on ideal images of the same LED discs (no sensor): through the scene's
    lens onto the pixels' sensitive areas when it has one (unsaturated), else by pixel coverage."""
    from simbench import geometry as geo
    from simbench import truth as tru
    from simbench.render import build_sensor, led_layout
    from simbench.scene import load_scene

    scene = load_scene(SCENE)
    lf = scene.ledfield
    sensor, _ = build_sensor(scene)
    T_wb = geo.board_pose(lf.center_m, lf.normal, lf.up)
    _, pts_b = led_layout(lf)
    pts_w = pts_b @ T_wb[:3, :3].T + T_wb[:3, 3]
    normals = np.tile(T_wb[:3, 2], (len(pts_w), 1))
    intr, dist = _true_camera(rec)
    station = station_of_frames(rec)
    center = np.asarray(rec.truth["targets/center_px"])
    poses = np.asarray(rec.truth["camera_pose"])
    ids = [s.decode() for s in rec.truth["targets/ids"][:]]
    rng = np.random.default_rng(5)
    errs = []
    for s in np.unique(station):
        i0 = int(np.flatnonzero(station == s)[0])
        if scene.optics is not None:
            light = tru.led_spots_through_lens(pts_w, normals, np.ones(len(pts_w), bool), poses[i0], intr, dist,
                                               rec.width, rec.height, lf.led_radius_m, lambda c, d: 2.0e4,
                                               scene.optics, sensor.replace(intrinsics=intr, distortion=dist))
        else:
            light = tru.led_emitter_electrons(pts_w, normals, np.ones(len(pts_w), bool), poses[i0], intr, dist,
                                              rec.width, rec.height, lf.led_radius_m, lambda c, d: 2.0e4)
        img = 100.0 + light + rng.normal(0.0, 1.0, light.shape)
        found = extract_station(img)
        if found is not None:
            errs.append(np.array([found[t] for t in ids]) - center[i0])
    assert errs
    return float(np.sqrt(np.mean(np.concatenate(errs) ** 2)))


def _frame_noise_rms(rec) -> float:
    """Centroid noise of a station's mean image, from the difference of its single-frame centroids."""
    from rimproc.calib.targets.recording import _station_images

    station = station_of_frames(rec)
    diffs = []
    for s in np.unique(station):
        imgs, _ = _station_images(rec, np.flatnonzero(station == s), False)
        if len(imgs) < 2:
            continue
        a, b = extract_station(imgs[0]), extract_station(imgs[1])
        if a is not None and b is not None:
            diffs.append(np.array([a[t] - b[t] for t in a]))
    assert diffs
    # var(a - b) = 2 var(single); the mean of F frames has var(single) / F
    return float(np.sqrt(np.mean(np.concatenate(diffs) ** 2) / 2.0 / 2.0))


def test_reduced_field_detections_match_the_true_centres(reduced):
    with open_recording(reduced) as rec:
        obs, skipped = observations_from_recording(rec, with_ranges=False)
        err = _errors(rec, obs)
        ideal = _ideal_error_rms(rec)
        noise = _frame_noise_rms(rec)
    assert obs.num_stations >= REDUCED_STATIONS - 1, skipped
    # identification: a wrongly labelled LED is a pitch (>= 5 px) off
    assert np.max(np.abs(err)) < 0.5
    rms = float(np.sqrt(np.mean(err ** 2)))
    budget = float(np.hypot(ideal, noise))
    # the rest of the sensor (PRNU: ~0.3 sigma_prnu px on a flat disc; the lit board under the
    # spot, removed by a local plane) stays within half the pixelisation + noise budget
    assert rms <= 1.5 * budget, (rms, ideal, noise)
    assert abs(np.mean(err)) < 3 * rms / np.sqrt(err.size)  # no common shift of the centroids


def test_reduced_field_calibration_recovers_the_true_camera_within_its_sigma(reduced):
    with open_recording(reduced) as rec:
        obs, _ = observations_from_recording(rec, with_ranges=False)
        err = _errors(rec, obs)
        intr, dist = _true_camera(rec)
    obs.validate()
    sol = bundle_adjust(obs, BundleOptions())
    for name, true in (("fx", intr.fx), ("fy", intr.fy), ("cx", intr.cx), ("cy", intr.cy)):
        assert abs(sol.params[name] - true) <= 3.0 * sol.std[name], (name, sol.params[name], sol.std[name], true)
    assert abs(sol.params["k1"] - dist.k1) <= 3.0 * sol.std["k1"]
    centroid_rms = float(np.sqrt(np.mean(err ** 2)))
    assert sol.reprojection_rms_px <= 1.2 * centroid_rms


@pytest.mark.slow
def test_full_field_meets_the_done_when_figures(tmp_path):
    from rimproc.cli import main as rimproc_main
    from rimproc.score.geometry import score_geometry

    rec_path = _render(tmp_path / "led.h5")
    cal = tmp_path / "cal.yaml"
    assert rimproc_main(["calibrate", "geometry", str(rec_path), "-o", str(cal), "--quiet"]) == 0
    sc = score_geometry(rec_path, cal)
    with open_recording(rec_path) as rec:
        obs, _ = observations_from_recording(rec, with_ranges=False)
        centroid_rms = float(np.sqrt(np.mean(_errors(rec, obs) ** 2)))
    assert obs.num_stations >= 30
    for name in ("fx", "fy"):
        e = sc[name]
        assert abs(e["est"] - e["true"]) <= 3.0 * e["std"], (name, e)
    for name in ("cx", "cy", "k1", "k2"):
        e = sc[name]
        assert abs(e["est"] - e["true"]) <= 3.0 * e["std"], (name, e)
    assert {"k1", "k2"} <= set(sc["significant"])
    assert not {"p1", "p2"} & set(sc["significant"])
    assert sc["reprojection_rms_px"] <= 1.2 * centroid_rms
    sx, sy, sz = sc["object_point_std_m"]
    assert 0 < sx < 1.4e-3 and 0 < sy < 1.3e-3 and 0 < sz < 1.8e-3  # at least as precise as the seed's
    # the 0.1 % on the focal lengths (sigma(fx) is 0.03 % with the disc fit)
    for name in ("fx", "fy"):
        assert abs(sc[name]["est"] - sc[name]["true"]) <= 1e-3 * sc[name]["true"], (name, sc[name])
    # OpenCV on the same points (object points fixed at their exact nominal places, no skew): ours errs no
    # more, within a quarter of our sigma (on one field either estimator's error is one draw)
    worse = [name for name in ("fx", "fy", "cx", "cy", "k1", "k2")
             if abs(sc[name]["est"] - sc[name]["true"])
             > abs(sc["opencv"][name]["est"] - sc[name]["true"]) + 0.25 * sc[name]["std"]]
    assert not worse, {n: (sc[n]["est"] - sc[n]["true"], sc["opencv"][n]["est"] - sc[n]["true"]) for n in worse}


def test_flat_field_from_the_station_backgrounds_is_the_sensors_prnu(reduced):
    from rimproc.calib.flatfield import estimate_flat_field
    from rimproc.calib.targets import TargetParams, background_subtracted
    from rimproc.calib.targets.recording import _station_images
    from simbench.render import build_sensor
    from simbench.scene import load_scene
    from simbench.sensor import prnu_map

    truth = prnu_map(build_sensor(load_scene(SCENE))[0])
    with open_recording(reduced) as rec:
        station = station_of_frames(rec)
        means, lit, noise = [], [], []
        for s in np.unique(station):
            imgs, _ = _station_images(rec, np.flatnonzero(station == s), False)
            m = imgs.mean(axis=0)
            diff, sig = background_subtracted(m, TargetParams())
            means.append(m)
            lit.append(diff > TargetParams().k_sigma * sig)
            noise.append(float(np.median(sig)))
    gain, count = estimate_flat_field(means, lit, noise)
    ok = count >= 5
    assert ok.mean() > 0.5
    t = truth[ok] / np.median(truth[ok])
    err = gain[ok] - t
    # the PRNU is 1 %; 12 stations of ~4000 e- backgrounds (0.3 % noise a pixel) and the curvature of the
    # lit scene under the 7 px median leave a few tenths of a percent
    assert np.std(t) > 0.008
    assert np.std(err) < 0.35 * np.std(t), (np.std(err), np.std(t))
    assert np.corrcoef(gain[ok], t)[0, 1] > 0.9
