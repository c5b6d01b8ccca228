"""People scenes: truth positions walk at the path speed, boxes follow the bodies, the crossing
scene occludes, the sitting person sits. Geometry only (no sensor model), a few frames each."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from rimproc.camera import project
from rimproc.model import Distortion, Intrinsics
from simbench.render import Renderer, plan_frames
from simbench.scene import load_scene


SCENES = Path(__file__).resolve().parents[1] / "scenes"
CAM = SimpleNamespace(width=176, height=144, intrinsics=Intrinsics(200.0, 200.0, 87.5, 71.5),
                      distortion=Distortion(k1=-0.15, k2=0.03))


def _renderer(name, frames):
    scene = load_scene(SCENES / f"{name}.yaml")
    return scene, Renderer(scene, CAM, plan_frames(scene, max_frames=frames))


def test_truth_positions_walk_at_path_speed_and_boxes_follow():
    scene, r = _renderer("walk_one", 10)
    empty = Renderer(dataclasses.replace(scene, people=()), CAM, r.plan)
    pos, boxes = [], []
    with r:
        for i in range(10):
            tr = r.trace(i)
            pos.append(tr["people_position_m"][0])
            box = tr["people_box_px"][0]
            boxes.append(box)
            mask = tr["instance"] == 1
            # the person's pixels are exactly those nearer than the empty room
            nearer = tr["range_m"] < empty.trace(i)["range_m"] - 0.01
            assert np.count_nonzero(nearer & ~mask) == 0
            assert np.count_nonzero(mask & ~nearer) <= 4  # soles within 1 cm of the floor
            v, u = np.nonzero(mask)
            np.testing.assert_array_equal(box, [u.min(), v.min(), u.max(), v.max()])
            T = r.plan.T_world_cam[i]
            uv = project((tr["people_position_m"][0] - T[:3, 3]) @ T[:3, :3], CAM.intrinsics, CAM.distortion)
            assert box[0] <= uv[0] <= box[2] and box[1] <= uv[1] <= box[3]
            assert tr["people_visible"][0] > 0.97  # alone in the room, fully in view
    pos = np.array(pos)
    dt = np.diff(r.plan.time_s)
    speed = np.linalg.norm(np.diff(pos[:, :2], axis=0), axis=1) / dt
    # first segment is straight (1.7 m, 1.4 s); the blend into the walk slows the first step
    assert abs(np.median(speed) - scene.people[0].speed_m_s) < 0.03 * scene.people[0].speed_m_s
    boxes = np.array(boxes)
    assert np.all(np.abs(np.diff(boxes[:, 0])) > 0)  # the box moves with the body


def test_crossing_people_occlude_each_other():
    scene, r = _renderer("walk_cross", 17)
    vis = []
    with r:
        for i in range(10, 17):
            tr = r.trace(i)
            vis.append(tr["people_visible"])
            assert np.all(np.isfinite(tr["people_box_px"]))
    vis = np.array(vis)
    assert vis[:, 0].min() > 0.95  # the near person stays in full view
    assert vis[:, 1].min() < 0.6  # the far one disappears behind them
    assert vis[0, 1] > 0.9 or vis[-1, 1] > 0.9


def test_sitting_person_sits():
    scene, r = _renderer("walk_sit", None)
    n = r.plan.time_s.size
    with r:
        first, last = r.trace(0), r.trace(n - 1)
    p = scene.people[0]
    assert first["people_position_m"][0][2] > 0.85
    z_end = last["people_position_m"][0][2]
    assert p.seat_height_m < z_end < p.seat_height_m + 0.2  # pelvis just above the seat
    chair = next(o for o in scene.objects if o.kind == "chair")
    np.testing.assert_allclose(last["people_position_m"][0][:2], chair.position_m, atol=0.15)
    assert np.any(last["instance"] == chair.id) or np.any(first["instance"] == chair.id)
