"""Camera geometry against OpenCV and closed forms."""

import cv2
import numpy as np

from rimproc.camera import (distort, pixel_rays, pixel_to_normalized, project, radial_to_zdepth, undistort,
                            zdepth_to_radial)
from rimproc.model import Distortion, Intrinsics

INTR = Intrinsics(210.0, 208.0, 87.3, 71.6)
DIST = Distortion(k1=-0.38, k2=0.17, p1=1.5e-3, p2=-8e-4, k3=-0.02)


def test_project_equals_opencv():
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-1, 1, 500), rng.uniform(-0.8, 0.8, 500), rng.uniform(1, 6, 500)])
    ours = project(pts, INTR, DIST)
    cv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), INTR.matrix(), DIST.opencv())
    np.testing.assert_allclose(ours, cv[:, 0, :], atol=1e-9)


def test_undistort_inverts_distort_and_matches_opencv():
    rng = np.random.default_rng(1)
    xy = rng.uniform(-0.45, 0.45, size=(1000, 2))
    back = undistort(distort(xy, DIST), DIST)
    np.testing.assert_allclose(back, xy, atol=1e-12)
    uv = project(np.column_stack([xy, np.ones(len(xy))]), INTR, DIST)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    cv = cv2.undistortPoints(uv[:, None, :], INTR.matrix(), DIST.opencv(), criteria=crit)[:, 0, :]
    np.testing.assert_allclose(pixel_to_normalized(uv, INTR, DIST), cv, atol=1e-9)


def test_pixel_rays_reproject_to_their_pixels():
    rays = pixel_rays(176, 144, INTR, DIST, subsamples=1)
    assert rays.shape == (144, 176, 1, 3)
    np.testing.assert_allclose(np.linalg.norm(rays, axis=-1), 1.0)
    uv = project(rays[:, :, 0, :] * 3.0, INTR, DIST)
    v, u = np.mgrid[0:144, 0:176]
    np.testing.assert_allclose(uv[..., 0], u, atol=1e-8)
    np.testing.assert_allclose(uv[..., 1], v, atol=1e-8)


def test_subsample_rays_are_centred_in_the_pixel():
    rays = pixel_rays(8, 6, INTR, Distortion(), subsamples=3)
    assert rays.shape == (6, 8, 9, 3)
    uv = project(rays, INTR)
    np.testing.assert_allclose(uv.mean(axis=2)[..., 0], np.arange(8)[None, :].repeat(6, 0), atol=1e-9)
    np.testing.assert_allclose(uv[2, 3, :, 0] - 3, np.tile([-1 / 3, 0, 1 / 3], 3), atol=1e-9)


def test_zdepth_radial_round_trip_and_closed_form():
    depth = np.full((144, 176), 2.0)
    radial = zdepth_to_radial(depth, INTR, Distortion())
    v, u = np.mgrid[0:144, 0:176]
    x, y = (u - INTR.cx) / INTR.fx, (v - INTR.cy) / INTR.fy
    np.testing.assert_allclose(radial, 2.0 * np.sqrt(1 + x * x + y * y), rtol=1e-12)
    np.testing.assert_allclose(radial_to_zdepth(zdepth_to_radial(depth, INTR, DIST), INTR, DIST), depth, rtol=1e-12)
