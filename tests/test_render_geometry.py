"""Analytic scenes: the renderer's radial range, instance ids and boxes against closed forms.

The rays go through the true intrinsics and lens distortion; the closed forms
use OpenCV's own undistortion and projection, so the check is independent of
rimproc.camera.
"""

from __future__ import annotations

from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from rimproc.model import Distortion, Intrinsics
from simbench.render import Renderer, plan_frames
from simbench.scene import parse_scene
from simbench.truth import boxes_from_instance

W, H = 176, 144
INTR = Intrinsics(fx=215.0, fy=214.0, cx=88.7, cy=71.2)
DIST = Distortion(k1=-0.21, k2=0.06, p1=8e-4, p2=-5e-4, k3=-0.01)
WALL_M = 3.2
SPHERE = dict(center=(0.25, 2.2, 1.1), radius=0.45)


def _camera_model():
    # the renderer needs only the geometry of the sensor for tracing
    return SimpleNamespace(width=W, height=H, intrinsics=INTR, distortion=DIST)


def _scene(objects=()):
    return parse_scene({
        "name": "analytic", "kind": "wall", "frames": 1,
        "sensor": {"preset": "SR3000", "effects": False},
        "camera": {"position_m": [0.0, 0.0, 1.0], "look_at_m": [0.0, 5.0, 1.0]},
        "wall": {"distance_m": WALL_M, "size_m": [12.0, 10.0], "reflectance": 0.6, "id": 100},
        "objects": list(objects),
    })


def _cv_rays_cam() -> np.ndarray:
    """Unit camera-frame rays of the pixel centres by OpenCV's undistortion, (H, W, 3)."""
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    pts = np.stack([u.ravel(), v.ravel()], axis=1)[:, None, :]
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    xy = cv2.undistortPoints(pts, INTR.matrix(), DIST.opencv(), None, None, None, crit)[:, 0, :]
    d = np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)
    return (d / np.linalg.norm(d, axis=1, keepdims=True)).reshape(H, W, 3)


def _trace(scene):
    plan = plan_frames(scene)
    r = Renderer(scene, _camera_model(), plan)
    return r.trace(0), plan.T_world_cam[0]


def test_plane_radial_range_matches_closed_form_with_distortion():
    tr, _ = _trace(_scene())
    d = _cv_rays_cam()
    expected = WALL_M / d[..., 2]  # plane z = WALL_M in the camera frame
    assert np.all(np.isfinite(tr["range_m"]))
    np.testing.assert_allclose(tr["range_m"], expected, atol=1e-4, rtol=0)
    assert np.all(tr["instance"] == 100)


def test_plane_hit_points_reproject_to_pixel_centres():
    tr, _ = _trace(_scene())
    rays = _cv_rays_cam()
    p_cam = rays * tr["range_m"][..., None]
    uv, _ = cv2.projectPoints(p_cam.reshape(-1, 3), np.zeros(3), np.zeros(3), INTR.matrix(), DIST.opencv())
    v, u = np.mgrid[0:H, 0:W]
    np.testing.assert_allclose(uv[:, 0, 0].reshape(H, W), u, atol=1e-3)
    np.testing.assert_allclose(uv[:, 0, 1].reshape(H, W), v, atol=1e-3)


def _sphere_closed_form(T_world_cam):
    c_cam = T_world_cam[:3, :3].T @ (np.array(SPHERE["center"]) - T_world_cam[:3, 3])
    d = _cv_rays_cam()
    b = d @ c_cam
    disc = b * b - (c_cam @ c_cam - SPHERE["radius"] ** 2)
    t = b - np.sqrt(np.maximum(disc, 0.0))
    hit_point = d * t[..., None]
    normal = (hit_point - c_cam) / SPHERE["radius"]
    cos = -np.einsum("hwj,hwj->hw", normal, d)
    return np.where(disc > 0, t, np.nan), np.where(disc > 0, cos, 0.0)


def test_sphere_radial_range_matches_closed_form():
    obj = {"kind": "sphere", "id": 7, "center_m": list(SPHERE["center"]), "radius_m": SPHERE["radius"],
           "subdivisions": 7}
    tr, T = _trace(_scene([obj]))
    t_exp, cos_exp = _sphere_closed_form(T)
    sure = cos_exp > 0.3  # away from the silhouette, where facets decide hit or miss
    assert sure.sum() > 500
    np.testing.assert_allclose(tr["range_m"][sure], t_exp[sure], atol=1e-4, rtol=0)
    assert np.all(tr["instance"][sure] == 7)
    np.testing.assert_allclose(tr["cos_sub"][..., 0][sure], cos_exp[sure], atol=0.01)


def test_sphere_instance_and_box_agree_with_range_image():
    obj = {"kind": "sphere", "id": 7, "center_m": list(SPHERE["center"]), "radius_m": SPHERE["radius"]}
    tr, T = _trace(_scene([obj]))
    t_exp, cos_exp = _sphere_closed_form(T)
    wall = _cv_rays_cam()[..., 2]
    in_front = tr["range_m"] < WALL_M / wall - 0.01  # what the range image shows as the sphere
    np.testing.assert_array_equal(tr["instance"] == 7, in_front)
    analytic = np.isfinite(t_exp)
    assert np.count_nonzero(analytic != (tr["instance"] == 7)) <= np.count_nonzero(
        analytic & (cos_exp < 0.1)) + 10  # disagreements only at the silhouette
    box, count = boxes_from_instance(tr["instance"], [7, 99])
    v, u = np.nonzero(in_front)
    np.testing.assert_array_equal(box[0], [u.min(), v.min(), u.max(), v.max()])
    assert count[0] == in_front.sum() and count[1] == 0 and np.all(np.isnan(box[1]))


@pytest.mark.parametrize("k", [2, 3])
def test_subrays_straddle_an_edge(k):
    """A pixel on the sphere's silhouette has sub-rays on both surfaces; centre truth is ray (0,0)."""
    obj = {"kind": "sphere", "id": 7, "center_m": list(SPHERE["center"]), "radius_m": SPHERE["radius"]}
    sc = _scene([obj])
    import dataclasses
    sc = dataclasses.replace(sc, sensor=dataclasses.replace(sc.sensor, subsamples=k))
    tr, T = _trace(sc)
    sub = tr["range_sub_m"]
    assert sub.shape == (H, W, k * k)
    mixed = (np.nanmin(sub, axis=2) < 2.5) & (np.nanmax(sub, axis=2) > 3.0)
    assert mixed.sum() > 20
    t1, _ = _trace(_scene([obj]))
    np.testing.assert_allclose(tr["range_m"], t1["range_m"], atol=1e-6)
