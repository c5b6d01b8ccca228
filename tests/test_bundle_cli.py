"""`rimproc calibrate geometry`, `rimproc export` and the geometry score, end to end on synthetic files."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from rimproc.calib.bundle.observations import observations_to_mapping
from tests.support.bundle_synth import draw_led_image, station_led_uv, synthetic_network
from rimproc.calib.targets import LedBoard
from rimproc.camera import pixel_rays
from rimproc.cli import main
from rimproc.io import RecordingWriter
from rimproc.model import SensorInfo


def write_ledfield(path, net, rng, frames_per_station=3, leds=True, raw=False):
    """An LED-field recording: intensity with LED spots, distance to the board plane, truth.

    ``raw``: write four-tap samples instead (offset B = the intensity, amplitude 400 DN, phase
    from the distance; the LEDs are unmodulated, so they add to B only).
    """
    w, h = net.observations.image_size
    sensor = SensorInfo("SR2", w, h, 20e6, 2e-3, 10.0, None)
    rays = pixel_rays(w, h, net.intrinsics, net.distortion)[:, :, 0, :]
    board = LedBoard.default()
    S = len(net.T_board_cam)
    with RecordingWriter(path, sensor, attrs={"frames_per_station": frames_per_station}) as wr:
        t = 0.0
        centers = []
        for s in range(S):
            T = net.T_board_cam[s]
            n_cam = T[:3, :3].T @ np.array([0.0, 0.0, 1.0])  # board normal in the camera
            p0 = T[:3, :3].T @ (-T[:3, 3])                  # board origin in the camera
            dist = (p0 @ n_cam) / (rays @ n_cam)
            uv = station_led_uv(net, s, board)
            centers.append(uv[:25])
            inten = np.stack([draw_led_image(uv if leds else uv[:0], (w, h), rng, noise=20.0)
                              for _ in range(frames_per_station)]).astype(np.float32)
            dd = (dist[None] + rng.normal(0, 0.003, (frames_per_station, h, w))).astype(np.float32)
            times = t + 0.1 * np.arange(frames_per_station)
            t = times[-1] + 0.1
            frames = {"intensity": inten, "distance": dd}
            if raw:
                phase = 4 * np.pi * 20e6 * dd / 299_792_458.0
                k = np.arange(4).reshape(1, 4, 1, 1)
                taps = inten[:, None] + 400.0 * np.cos(phase[:, None] + k * np.pi / 2)
                frames = {"raw": np.clip(np.round(taps), 0, 65535).astype(np.uint16)}
            frames["meta/station"] = np.full(frames_per_station, s, dtype=np.int32)
            wr.append(times, frames)
        i, d = net.intrinsics, net.distortion
        wr.set_attrs("truth/sensor", {"fx": i.fx, "fy": i.fy, "cx": i.cx, "cy": i.cy, "skew": i.skew,
                                      "k1": d.k1, "k2": d.k2, "p1": d.p1, "p2": d.p2, "k3": 0.0})
        wr.write("truth/targets/ids", np.array([int(k) for k in board.ids]))
        wr.write("truth/targets/position_m", board.points_m)
        wr.write("truth/targets/center_px", np.repeat(np.array(centers), frames_per_station, axis=0))
    return path


@pytest.fixture(scope="module")
def ledfield(tmp_path_factory):
    net = synthetic_network(np.random.default_rng(21), 12, centroid_sigma_px=0.0, max_tilt_rad=np.deg2rad(60))
    path = tmp_path_factory.mktemp("led") / "ledfield.h5"
    return write_ledfield(path, net, np.random.default_rng(22)), net


def test_calibrate_geometry_from_recording(ledfield, tmp_path, capsys):
    path, net = ledfield
    cal = tmp_path / "cal.yaml"
    assert main(["calibrate", "geometry", str(path), "-o", str(cal), "--plots", str(tmp_path / "plots")]) == 0
    doc = yaml.safe_load(cal.read_text())
    geo = doc["geometry"]
    for name, true in (("fx", net.intrinsics.fx), ("fy", net.intrinsics.fy), ("cx", net.intrinsics.cx),
                       ("cy", net.intrinsics.cy), ("k1", net.distortion.k1), ("k2", net.distortion.k2)):
        assert abs(geo[name]["est"] - true) <= 4 * geo[name]["std"], name
    assert doc["intrinsics"]["fx"] == geo["fx"]["est"]
    assert geo["reprojection_rms_px"] < 0.1
    assert set(geo["opencv"]) >= {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "reprojection_rms_px"}
    ra = geo["range_augmented"]
    assert abs(ra["range_offset_m"]["est"]) <= 4 * ra["range_offset_m"]["std"] + 0.002
    for f in ("geometry_residuals.png", "geometry_distortion.png", "geometry_network.png"):
        assert (tmp_path / "plots" / f).stat().st_size > 10000
    # the score compares with the recording's truth
    from rimproc.score.geometry import score_geometry
    sc = score_geometry(path, cal)
    assert sc["fx"]["true"] == net.intrinsics.fx and sc["fx"]["est"] == geo["fx"]["est"]
    assert sc["opencv"]["k1"]["true"] == net.distortion.k1


def test_fix_insignificant_and_points_json(tmp_path):
    net = synthetic_network(np.random.default_rng(23), 15, centroid_sigma_px=0.02, max_tilt_rad=np.deg2rad(60))
    pts = tmp_path / "points.json"
    pts.write_text(json.dumps(observations_to_mapping(net.observations)))
    cal = tmp_path / "cal.yaml"
    assert main(["calibrate", "geometry", "--points", str(pts), "-o", str(cal), "--fix-insignificant",
                 "--quiet"]) == 0
    geo = yaml.safe_load(cal.read_text())["geometry"]
    for n in geo["fixed"]:
        assert geo[n]["est"] == 0.0 and geo[n].get("fixed") is True
    assert "k1" in geo["significant"] and "k1" not in geo["fixed"]
    assert "full_model" in geo and "range_augmented" not in geo


def _one_line_exit_2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err and "gtsam" not in err.lower() and "Indeterminant" not in err
    return err


def test_bad_inputs_exit_2_with_one_line(tmp_path, capsys):
    net = synthetic_network(np.random.default_rng(25), 6, centroid_sigma_px=0.02)
    doc = observations_to_mapping(net.observations)
    cal = str(tmp_path / "cal.yaml")
    p = tmp_path / "few.json"
    p.write_text(json.dumps(dict(doc, stations=doc["stations"][:3])))
    assert "at least 4" in _one_line_exit_2(["calibrate", "geometry", "--points", str(p), "-o", cal], capsys)
    st0 = doc["stations"][0]
    p.write_text(json.dumps(dict(doc, stations=[dict(st0, points={"X": [1, 2], **st0["points"]})]
                                 + doc["stations"][1:])))
    assert "unknown target id" in _one_line_exit_2(["calibrate", "geometry", "--points", str(p), "-o", cal],
                                                   capsys)
    same = dict(doc, stations=[dict(st0, name=f"s{k}") for k in range(5)])
    p.write_text(json.dumps(same))
    err = _one_line_exit_2(["calibrate", "geometry", "--points", str(p), "-o", cal], capsys)
    assert "under-determined" in err and "few.json" in err                     # the degenerate file is named
    p.write_text("{not json")
    _one_line_exit_2(["calibrate", "geometry", "--points", str(p), "-o", cal], capsys)
    dark = write_ledfield(tmp_path / "dark.h5", synthetic_network(np.random.default_rng(26), 4),
                          np.random.default_rng(27), frames_per_station=1, leds=False)
    assert "no LED" in _one_line_exit_2(["calibrate", "geometry", str(dark), "-o", cal], capsys)
    assert not (tmp_path / "cal.yaml").exists()
    _one_line_exit_2(["export", str(tmp_path / "missing.yaml"), "--format", "ros", "-o", cal], capsys)


def test_score_geometry_is_none_without_target_truth(tmp_path):
    from rimproc.score.geometry import score_geometry

    path = tmp_path / "plain.h5"
    sensor = SensorInfo("SR2", 8, 6, 20e6, 2e-3, 10.0, None)
    with RecordingWriter(path, sensor) as wr:
        wr.append([0.0], {"distance": np.ones((1, 6, 8), np.float32)})
    cal = tmp_path / "cal.yaml"
    cal.write_text("sensor: SR2\n")
    assert score_geometry(path, cal) is None


def test_raw_only_recording_is_decoded_for_leds_and_ranges(tmp_path):
    from rimproc.calib.targets import observations_from_recording
    from rimproc.io import open_recording

    net = synthetic_network(np.random.default_rng(31), 4, centroid_sigma_px=0.0, max_tilt_rad=np.deg2rad(60))
    path = write_ledfield(tmp_path / "raw.h5", net, np.random.default_rng(32), frames_per_station=2, raw=True)
    with open_recording(path) as rec:
        assert rec.intensity is None
        obs, skipped = observations_from_recording(rec)
    assert not skipped and obs.num_stations == 4
    np.testing.assert_allclose(obs.uv_px, net.uv_true_px, atol=0.1)
    # decoded distance at the LED = distance to the board plane there (3 mm noise, 2 frames)
    np.testing.assert_allclose(obs.range_m, net.range_true_m, atol=0.01)
