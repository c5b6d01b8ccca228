"""Reduced range histogram and Bhattacharyya likelihood: bin rules, compiled = reference, rho field peak."""

from __future__ import annotations

import numpy as np
import pytest

from rimproc.track.background import background_from_frames, foreground_mask
from rimproc.track.histogram import (HistogramParams, bhattacharyya, reduced_range_histogram, rho_batch,
                                     rho_batch_reference, rho_field)
from tests.support.synthetic import SyntheticPerson, SyntheticRoom, render_sequence, straight_walk


def test_bins_kernel_and_background_by_hand():
    # 3 x 3 box around (1, 1), f = 1 px/m, r_c = 2 m: half sizes lx = ly = 2 m -> 1 px; half diagonal sqrt(2)
    d = np.array([[2.0, 2.5, 0.5], [1.95, 2.0, 3.5], [2.999, 2.05, np.nan]])
    bg = np.zeros((3, 3), bool)
    bg[0, 0] = True
    p = reduced_range_histogram(d, bg, 1.0, 1.0, 2.0, 2.0, 1.0, 1.0)
    k_edge, k_corner = 1 - 1 / 2, 1 - 2 / 2  # r^2 = 1/2 on edges, 1 on corners (k = 0)
    total = 1.0 + 4 * k_edge + 4 * k_corner
    want = np.zeros(50)
    want[37] += k_edge   # (0, 1): +0.5 m -> (0.5 + 1) / 0.04 = 37.5 -> bin 37
    want[23] += k_edge   # (1, 0): -0.05 m -> 23.75 -> bin 23
    want[25] += 1.0      # centre: 0 m -> bin 25
    want[49] += k_edge   # (1, 2): +1.5 m clipped into the last bin
    want[26] += k_edge   # (2, 1): +0.05 m -> 26.25 -> bin 26
    np.testing.assert_allclose(p, want / total, atol=1e-12)
    assert p.sum() == pytest.approx(1.0)
    # background and invalid pixels land in bin 0 when they have weight: move the centre so corners count
    p2 = reduced_range_histogram(d, bg, 1.0, 1.0, 3.0, 3.0, 1.0, 1.0)  # 1.5 px: r^2 = 2 / 4.5 at corners
    k_c = 1 - 2 / 4.5
    total2 = 1.0 + 4 * (1 - 1 / 4.5) + 4 * k_c
    # corners: (0, 0) background, (2, 2) invalid, (0, 2) -1.5 m -> first bin; (2, 0) +0.999 m -> bin 49
    assert p2[0] == pytest.approx(3 * k_c / total2) and p2[49] == pytest.approx((k_c + 1 - 1 / 4.5) / total2)
    rho, dist = bhattacharyya(p, p)
    assert rho == pytest.approx(1.0) and dist == pytest.approx(0.0, abs=1e-7)


def _scene(seed=0):
    room = SyntheticRoom()
    person = SyntheticPerson(1, straight_walk((-1.0, 4.0), (1.0, 4.0), 20))
    data = render_sequence(room, [person], np.random.default_rng(seed))
    bg = background_from_frames(data["distance"])
    return room, data, bg


def test_compiled_likelihood_equals_numpy_reference():
    room, data, bg = _scene()
    frame = data["distance"][10].astype(float)
    background = ~foreground_mask(frame, bg)
    rng = np.random.default_rng(3)
    n = 300
    b = data["box_px"][10, 0]
    # a third of the boxes near the person, the rest anywhere (some with centres off the image)
    x = np.concatenate([rng.uniform(-5, room.width + 5, 2 * n // 3), rng.normal((b[0] + b[2]) / 2, 3, n // 3)])
    y = np.concatenate([rng.uniform(-5, room.height + 5, 2 * n // 3), rng.normal((b[1] + b[3]) / 2, 5, n // 3)])
    lx, ly = rng.uniform(0.05, 0.6, n), rng.uniform(0.1, 1.2, n)
    q = reduced_range_histogram(frame, background, (b[0] + b[2]) / 2, (b[1] + b[3]) / 2, 0.25, 0.85,
                                room.intrinsics.fx, room.intrinsics.fy)
    fast = rho_batch(frame, background, x, y, lx, ly, room.intrinsics.fx, room.intrinsics.fy, q)
    ref = rho_batch_reference(frame, background, x, y, lx, ly, room.intrinsics.fx, room.intrinsics.fy, q)
    np.testing.assert_allclose(fast, ref, atol=1e-12)
    assert np.any(fast > 0.8) and np.any((fast > 0.45) & (fast < 0.8)) and np.any(fast == 0)  # cases covered


def test_rho_field_peaks_at_the_true_box():
    """Seed Figure 11: rho of a constant object-space box over all centres peaks on the person."""
    room, data, bg = _scene()
    fx, fy = room.intrinsics.fx, room.intrinsics.fy
    target = data["distance"][5].astype(float)
    b = data["box_px"][5, 0]
    r = float(np.nanmedian(target[int(b[1]):int(b[3]) + 1, int(b[0]):int(b[2]) + 1]))
    lx, ly = 0.5 * (b[2] - b[0]) * r / fx, 0.5 * (b[3] - b[1]) * r / fy
    q = reduced_range_histogram(target, ~foreground_mask(target, bg), (b[0] + b[2]) / 2, (b[1] + b[3]) / 2,
                                lx, ly, fx, fy)
    frame = data["distance"][14].astype(float)  # another frame: the person has moved ~0.8 m
    field = rho_field(frame, ~foreground_mask(frame, bg), q, lx, ly, fx, fy)
    bt = data["box_px"][14, 0]
    vpk, upk = np.unravel_index(np.nanargmax(field), field.shape)
    # the peak lies within the true box, near its centre (the box is 2 * hx wide: a tenth of that)
    assert abs(upk - (bt[0] + bt[2]) / 2) <= 0.1 * (bt[2] - bt[0]) + 1
    assert abs(vpk - (bt[1] + bt[3]) / 2) <= 0.1 * (bt[3] - bt[1]) + 1
    assert np.nanmax(field) > 0.9
    # far from the person the coefficient is low: only background (bin 0) in the box
    far = np.abs(np.arange(room.width) - (bt[0] + bt[2]) / 2) > 2 * (bt[2] - bt[0])
    assert np.nanmax(field[:, far]) < 0.5


def test_histogram_params_change_the_bins():
    d = np.full((5, 5), 3.0)
    d[2, 3] = 3.33
    p = reduced_range_histogram(d, np.zeros((5, 5), bool), 2, 2, 1.5, 1.5, 3.0, 3.0, HistogramParams(10, -0.5, 0.5))
    assert p.shape == (10,) and p[5] > 0 and p[8] > 0 and p.sum() == pytest.approx(1.0)
