"""LED test field: true projected centres against OpenCV, station layout, LED light on the pixels."""

from __future__ import annotations

import yaml
from pathlib import Path

import cv2
import numpy as np

from rimproc.model import Distortion, Intrinsics
from simbench.render import Renderer, plan_frames
from simbench.scene import load_scene, parse_scene
from simbench.sensor import SR2

SCENE = Path(__file__).resolve().parents[1] / "scenes" / "ledfield_sr2.yaml"
INTR = Intrinsics(fx=190.0, fy=189.0, cx=79.3, cy=61.9)
DIST = Distortion(k1=-0.18, k2=0.05, p1=6e-4, p2=-4e-4, k3=0.0)
CAM = SR2.replace(intrinsics=INTR, distortion=DIST)  # tangential terms too, unlike the preset
W, H = CAM.width, CAM.height


def _renderer(stations=None, **optics):
    scene = load_scene(SCENE)
    if optics:
        import dataclasses

        scene = dataclasses.replace(scene, optics=dataclasses.replace(scene.optics, **optics))
    plan = plan_frames(scene, INTR, DIST, W, H, stations)
    return scene, Renderer(scene, CAM, plan), plan


def test_led_centres_equal_opencv_projectpoints():
    scene, r, plan = _renderer(6)
    ids, pts_w, _ = r.leds
    per = scene.ledfield.stations.frames_per_station
    for i in range(0, plan.time_s.size, per):
        T = plan.T_world_cam[i]
        T_cam_world = np.linalg.inv(T)
        rvec, _ = cv2.Rodrigues(T_cam_world[:3, :3])
        uv_cv, _ = cv2.projectPoints(pts_w, rvec, T_cam_world[:3, 3], INTR.matrix(), DIST.opencv())
        tr = r.trace(i)
        np.testing.assert_allclose(tr["targets_center_px"], uv_cv[:, 0, :], atol=1e-6, rtol=0)


def test_stations_spread_in_depth_angle_and_roll_with_all_leds_in_view():
    scene, r, plan = _renderer()
    st = scene.ledfield.stations
    assert plan.time_s.size == st.count * st.frames_per_station
    board_c = np.array(scene.ledfield.center_m)
    poses = plan.T_world_cam[::st.frames_per_station]
    dist_m = np.linalg.norm(poses[:, :3, 3] - board_c, axis=1)
    span = st.distance_max_m - st.distance_min_m
    assert dist_m.min() < st.distance_min_m + 0.1 * span and dist_m.max() > st.distance_max_m - 0.1 * span
    normal = np.array(scene.ledfield.normal)
    angle = np.arccos(-(poses[:, :3, 2] @ normal))
    assert angle.max() > 0.3  # oblique views
    x_axis_up = poses[:, 2, 0]  # world z of the camera x axis: rolled views tilt it
    assert np.sum(np.abs(x_axis_up) > 0.7) >= st.count // 4
    for i in range(0, plan.time_s.size, st.frames_per_station * 5):
        tr = r.trace(i)
        assert tr["targets_visible"].all()
        c = tr["targets_center_px"]
        assert np.all((c >= 0) & (c <= [W - 1, H - 1]))


def test_led_light_sits_on_the_true_centres():
    # the lens as shipped, but whole pixels collect (with dead areas a spot's total varies with its
    # sub-pixel place; tests/test_optics.py bounds that)
    scene, r, plan = _renderer(4, fill_factor=False)
    lf = scene.ledfield
    for i in (0, 2 * lf.stations.frames_per_station):
        tr = r.trace(i)
        e = tr["emitter_e"]
        plate_e = SR2.electrons_per_w_m2 * lf.plate_reflectance * SR2.emitter_intensity_w_sr / 2.6 ** 2
        assert e.max() > plate_e  # brighter than the plate lit by the camera at the farthest station
        v, u = np.mgrid[0:H, 0:W]
        for uv in tr["targets_center_px"]:
            win = (np.abs(u - uv[0]) <= 3) & (np.abs(v - uv[1]) <= 3)
            w = e * win
            assert w.sum() > 0
            cu, cv = (w * u).sum() / w.sum(), (w * v).sum() / w.sum()
            assert abs(cu - uv[0]) < 0.15 and abs(cv - uv[1]) < 0.15
        # light only where the LEDs are (the PSF's Gaussian tails leave < 1e-4 of a spot further out)
        assert np.count_nonzero(e > 1e-4 * e.max()) < 26 * 30
        # all the light of the LEDs lands on the pixels: sum = point-source electrons of each
        T = plan.T_world_cam[i]
        d = np.linalg.norm(r.leds[1] - T[:3, 3], axis=1)
        cos_e = (T[:3, 3] - r.leds[1]) @ np.array(lf.normal) / d
        expected = sum(r._led_total_e(ce, dm) for ce, dm in zip(cos_e, d))
        np.testing.assert_allclose(e.sum(), expected, rtol=1e-9)


def test_occluded_led_is_invisible():
    scene, r, plan = _renderer(1)
    ids, pts_w, _ = r.leds
    T = plan.T_world_cam[0]
    c = T[:3, 3]
    blocker = 0.5 * (c + pts_w[12])  # a box half way to the centre LED
    data = yaml.safe_load(SCENE.read_text())
    data["objects"] = [{"kind": "box", "id": 300, "center_m": [float(x) for x in blocker],
                        "size_m": [0.03, 0.03, 0.03]}]
    sc = parse_scene(data, SCENE)
    tr = Renderer(sc, CAM, plan_frames(sc, INTR, DIST, W, H, 1)).trace(0)
    assert not tr["targets_visible"][12] and tr["targets_visible"].sum() == len(ids) - 1


def test_default_layout_is_the_extractors_board():
    from rimproc.calib.targets import LedBoard

    scene, r, plan = _renderer(1)
    board = LedBoard.default()
    ids, pts_w, normals = r.leds
    assert ids == list(board.ids) + [board.cue_id] and len(ids) == 26
    # board frame -> world: the LEDs keep the board's spacing and lie in its plane
    pts_b = np.vstack([board.points_m, board.cue_point_m])
    d_b = np.linalg.norm(pts_b[:, None] - pts_b[None], axis=-1)
    d_w = np.linalg.norm(pts_w[:, None] - pts_w[None], axis=-1)
    np.testing.assert_allclose(d_w, d_b, atol=1e-12)
    np.testing.assert_allclose((pts_w - scene.ledfield.center_m) @ np.array(scene.ledfield.normal), 0.0, atol=1e-12)
