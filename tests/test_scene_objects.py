"""Scene pieces: mesh files, the chair, camera trajectories and sensor overrides."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from rimproc.errors import InputError
from rimproc.model import Distortion, Intrinsics
from simbench.geometry import chair_mesh, look_at
from simbench.render import Renderer, build_sensor, plan_frames
from simbench.scene import parse_scene

CAM = SimpleNamespace(width=64, height=48, intrinsics=Intrinsics(60.0, 60.0, 31.5, 23.5), distortion=Distortion())


def _scene(path, **extra):
    data = {"name": "t", "kind": "wall", "frames": 1, "sensor": {"preset": "SR3000"},
            "camera": {"position_m": [0.0, 0.0, 1.0], "look_at_m": [0.0, 5.0, 1.0]},
            "wall": {"distance_m": 4.0}}
    data.update(extra)
    return parse_scene(data, path)


@pytest.mark.parametrize("fmt", ["stl", "obj", "ply"])
def test_mesh_file_is_placed_scaled_and_hit(tmp_path, fmt):
    box = trimesh.creation.box((1.0, 1.0, 1.0))  # unit cube at the origin
    box.export(tmp_path / f"cube.{fmt}")
    scene_path = tmp_path / "scene.yaml"
    sc = _scene(scene_path, objects=[{"kind": "mesh", "id": 9, "file": f"cube.{fmt}", "scale": 0.5,
                                      "position_m": [0.0, 2.0, 1.0], "reflectance": 0.7}])
    tr = Renderer(sc, CAM, plan_frames(sc)).trace(0)
    v, u = 24, 32  # near the optical axis
    assert tr["instance"][v, u] == 9 and tr["reflectance"][v, u] == pytest.approx(0.7)
    # front face of the half-metre cube at y = 2 - 0.25 m
    x, y = (u - 31.5) / 60.0, (v - 23.5) / 60.0
    assert tr["range_m"][v, u] == pytest.approx(1.75 * np.sqrt(1 + x * x + y * y), abs=1e-4)
    pix = np.count_nonzero(tr["instance"] == 9)
    expected = (0.5 * 60.0 / 1.75) ** 2  # projected area of the face [px]
    assert abs(pix - expected) < 0.15 * expected


def test_missing_or_bad_mesh_file_is_input_error(tmp_path):
    sc = _scene(tmp_path / "s.yaml", objects=[{"kind": "mesh", "id": 9, "file": "nope.stl"}])
    with pytest.raises(InputError, match=r"s.yaml: objects\[0\].file: mesh file .*nope.stl does not exist"):
        Renderer(sc, CAM, plan_frames(sc))
    (tmp_path / "bad.stl").write_text("this is not a mesh")
    sc = _scene(tmp_path / "s.yaml", objects=[{"kind": "mesh", "id": 9, "file": "bad.stl"}])
    with pytest.raises(InputError, match=r"objects\[0\].file"):
        Renderer(sc, CAM, plan_frames(sc))


def test_chair_has_seat_at_height_and_back_behind_the_sitter():
    m = chair_mesh((1.0, 2.0), yaw_rad=np.pi / 2, seat_height_m=0.45)
    assert m.bounds[0][2] == pytest.approx(0.0) and m.bounds[1][2] == pytest.approx(0.9)
    # sitter faces +y: the backrest (above the seat) lies at smaller y
    high = m.vertices[m.vertices[:, 2] > 0.5]
    assert high[:, 1].max() < 2.0 - 0.15
    tops = m.vertices[np.isclose(m.vertices[:, 2], 0.45)]
    assert len(tops) > 0


def test_camera_trajectory_is_interpolated():
    sc = _scene("s.yaml", frames=5, frame_rate_hz=1.0, wall={"distance_m": 6.0},
                camera={"position_m": [0.0, 0.0, 1.0], "look_at_m": [0.0, 5.0, 1.0],
                        "trajectory": [{"time_s": 0.0, "position_m": [0.0, 0.0, 1.0], "look_at_m": [0.0, 5.0, 1.0]},
                                       {"time_s": 4.0, "position_m": [0.0, 2.0, 1.0],
                                        "look_at_m": [0.0, 7.0, 1.0]}]})
    plan = plan_frames(sc)
    np.testing.assert_allclose(plan.T_world_cam[:, 1, 3], [0.0, 0.5, 1.0, 1.5, 2.0])
    r = Renderer(sc, CAM, plan)
    centre = [r.trace(i)["range_m"][23:25, 31:33].mean() for i in range(5)]
    # the wall stays where the first pose put it (6 m ahead); the camera walks 0.5 m a frame
    np.testing.assert_allclose(np.diff(centre), -0.5, atol=2e-3)


def test_look_at_is_opencv_convention():
    T = look_at([0, 0, 1], [0, 5, 1])
    np.testing.assert_allclose(T[:3, 0], [1, 0, 0], atol=1e-12)   # x right
    np.testing.assert_allclose(T[:3, 1], [0, 0, -1], atol=1e-12)  # y down
    np.testing.assert_allclose(T[:3, 2], [0, 1, 0], atol=1e-12)   # z forward


def test_sensor_overrides_apply_and_are_checked():
    sc = _scene("s.yaml", sensor={"preset": "SR3000", "overrides": {"integration_time_s": 0.01,
                                                                    "intrinsics": {"fx": 210.0}}})
    sensor, nominal = build_sensor(sc)
    assert sensor.integration_time_s == 0.01 and sensor.intrinsics.fx == 210.0
    assert sensor.intrinsics.fy == nominal.intrinsics.fy
    for bad, msg in [({"integraton_time_s": 0.01}, "sensor.overrides.integraton_time_s: unknown key"),
                     ({"integration_time_s": "long"}, "sensor.overrides.integration_time_s: expected a number"),
                     ({"intrinsics": {"f": 1.0}}, "sensor.overrides.intrinsics: unknown key 'f'")]:
        sc = _scene("s.yaml", sensor={"preset": "SR3000", "overrides": bad})
        with pytest.raises(InputError, match=msg):
            build_sensor(sc)
    with pytest.raises(InputError, match="sensor.preset: unknown preset 'SR9'"):
        build_sensor(_scene("s.yaml", sensor={"preset": "SR9"}))


def test_a_scene_may_model_another_resolution_and_its_recording_says_so(tmp_path):
    """Size, pitch and integration time overrides reach the recording and /camera; a unit's true intrinsics do not."""
    from rimproc.io import open_recording
    from simbench.render import render_scene

    over = {"width": 88, "height": 72, "pixel_pitch_m": 80e-6, "integration_time_s": 0.01,
            "intrinsics": {"fx": 101.0, "fy": 101.2, "cx": 44.0, "cy": 35.3}}
    sc = _scene(tmp_path / "s.yaml", sensor={"preset": "SR3000", "overrides": over})
    sensor, nominal = build_sensor(sc)
    assert (nominal.width, nominal.height, nominal.integration_time_s) == (88, 72, 0.01)
    assert nominal.nominal_intrinsics.fx == pytest.approx(sensor.focal_length_m / 80e-6)
    assert nominal.intrinsics == build_sensor(_scene(tmp_path / "p.yaml"))[1].intrinsics  # not the unit's
    path = render_scene(sc, tmp_path / "r.h5", frames=1, seed=1, created="2000-01-01T00:00:00+00:00")
    with open_recording(path) as rec:
        assert (rec.width, rec.height) == (88, 72)
        assert rec.read("raw").shape[-2:] == (72, 88)
        assert rec.sensor.integration_time_s == pytest.approx(0.01)
        intr = rec.sensor.intrinsics
        assert (intr.fx, intr.cx, intr.cy) == pytest.approx(
            (sensor.focal_length_m / 80e-6, 43.5, 35.5))


def test_a_finer_camera_sees_the_same_view_with_the_same_light_a_pixel():
    from simbench.frame_plan import with_pixel_scale

    sc = _scene("s.yaml", sensor={"preset": "SR3000", "overrides": {"integration_time_s": 0.01}})
    ref, _ = build_sensor(sc)
    fine, nominal = build_sensor(with_pixel_scale(sc, 2.0))
    assert (fine.width, fine.height, nominal.width, nominal.height) == (352, 288, 352, 288)
    assert fine.integration_time_s == 0.01  # the scene's own override stays
    assert (fine.intrinsics.fx, fine.intrinsics.fy) == pytest.approx((2 * ref.intrinsics.fx, 2 * ref.intrinsics.fy))
    # the same ray through the principal point: pixel centre u maps to (u + 0.5) * 2 - 0.5
    assert fine.intrinsics.cx == pytest.approx(2 * ref.intrinsics.cx + 0.5)
    assert fine.distortion == ref.distortion
    # a pixel a quarter of the area, lit by four times the power: the same electrons a pixel
    assert fine.pixel_pitch_m ** 2 * fine.emitter_power_w == pytest.approx(ref.pixel_pitch_m ** 2 * ref.emitter_power_w)
    assert nominal.nominal_intrinsics.fx == pytest.approx(2 * ref.nominal_intrinsics.fx)
    with pytest.raises(ValueError, match="positive"):
        with_pixel_scale(sc, 0.0)


def test_effects_off_switches_the_model_off():
    sensor, _ = build_sensor(_scene("s.yaml", sensor={"preset": "SR2", "effects": False}))
    assert not sensor.shot_noise and not sensor.cyclic and not sensor.fpn
