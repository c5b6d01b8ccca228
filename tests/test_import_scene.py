"""The simulated importer scene of :mod:`tests.support.import_scene` against OpenCV."""

from __future__ import annotations

import cv2
import numpy as np

from tests.support.import_scene import H, W, make_scene, opencv_rays


def test_scene_rays_reproject_onto_their_pixels():
    """The ray-cast hit points project (cv2.projectPoints, distortion on) back onto the pixel centres."""
    sc = make_scene(frames=2)
    d = opencv_rays(sc.intr, sc.dist)
    pts = (d * np.nan_to_num(sc.distance_m[0])[..., None]).reshape(-1, 3)
    ok = np.isfinite(sc.distance_m[0]).ravel()
    uv, _ = cv2.projectPoints(pts[ok], np.zeros(3), np.zeros(3), sc.intr.matrix(), sc.dist.opencv())
    v, u = np.mgrid[0:H, 0:W]
    want = np.stack([u.ravel(), v.ravel()], axis=-1)[ok]
    np.testing.assert_allclose(uv[:, 0, :], want, atol=1e-6)
    # the box is in front of the plane in part of the image, and the plane is tilted
    assert np.nanmin(sc.distance_m) < 2.1 < 3.0 < np.nanmax(sc.distance_m)
