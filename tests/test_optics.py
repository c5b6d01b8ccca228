"""The lens and pixel-aperture effects (simbench.optics) against analytic cases.

Truth: thin-lens geometry for the blur circle; energy conservation of the PSF and the fill factor
(exact for a spot wide against a pixel, in the mean over positions for any spot); the centroid of a
symmetric spot on a sensor with no dead area (the spot's centre, up to the pixel grid's aliasing,
exp(-2 pi^2 sigma^2) small); the full well as the ADC's clip and blooming as charge moved, not made.
"""

from __future__ import annotations

import numpy as np
import pytest

from simbench import optics as opt


def _centroid(img: np.ndarray) -> np.ndarray:
    vv, uu = np.mgrid[:img.shape[0], :img.shape[1]]
    return np.array([(img * uu).sum(), (img * vv).sum()]) / img.sum()


def test_blur_circle_is_the_thin_lens_cone_cut_at_the_sensor():
    f, n, s_f = 8e-3, 1.4, 1.5
    v_f = 1.0 / (1.0 / f - 1.0 / s_f)
    for s in (0.8, 1.2, 1.5, 2.2, 7.0):
        v = 1.0 / (1.0 / f - 1.0 / s)
        expected = (f / n) * abs(v - v_f) / v  # similar triangles of the aperture's cone
        assert opt.defocus_diameter_m(s, s_f, f, n) == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert opt.defocus_diameter_m(s_f, s_f, f, n) == 0.0
    # Airy core: first zero at 1.22 lambda N; the Gaussian of Zhang et al. is 0.42 lambda N
    assert opt.diffraction_sigma_m(850e-9, 1.4) == pytest.approx(0.42 * 850e-9 * 1.4)


def _aliasing_bound(blur_px: float, sigma_px: float, ff: float, k_max: int = 8) -> float:
    """Largest relative deviation of a spot's total on a grid of sensitive squares from its charge.

    The total is the spot convolved with the comb of (1 / ff) rect(x / a) squares (a = sqrt(ff)),
    evaluated at the spot's centre; in Fourier terms 1 + sum over k != 0 of
    sinc(a k1) sinc(a k2) S(k) cos(...), S the spot's transform: pillbox 2 J1(pi d q) / (pi d q)
    times Gaussian exp(-2 pi^2 sigma^2 q^2), q = |k| [1/px].
    """
    from scipy.special import j1

    a = np.sqrt(ff)
    k1, k2 = np.meshgrid(np.arange(-k_max, k_max + 1), np.arange(-k_max, k_max + 1))
    q = np.hypot(k1, k2)
    x = np.pi * blur_px * np.where(q > 0, q, 1.0)
    pill = np.where(blur_px > 0, 2.0 * j1(x) / x, 1.0)
    s = np.abs(np.sinc(a * k1) * np.sinc(a * k2) * pill) * np.exp(-2.0 * np.pi ** 2 * sigma_px ** 2 * q ** 2)
    return float(s[q > 0].sum())


@pytest.mark.parametrize("blur_px, sigma_px", [(2.0, 0.5), (4.0, 0.3), (6.0, 1.0)])
def test_a_wide_spot_keeps_its_energy_through_psf_and_fill_factor(blur_px, sigma_px):
    rng = np.random.default_rng(1)
    for _ in range(5):
        uv = rng.uniform(14.0, 16.0, 2)
        for ff in (1.0, 0.5):
            img = opt.point_source_image(uv[None], 1000.0, 32, 32, blur_px, sigma_px, ff)
            assert img.min() >= 0.0
            # a whole pixel tiles the plane (sinc(k) = 0): exact; dead areas alias by at most the bound
            bound = 1e-9 if ff == 1.0 else _aliasing_bound(blur_px, sigma_px, ff) + 1e-3
            assert abs(img.sum() / 1000.0 - 1.0) <= bound, (uv, ff, img.sum(), bound)


def test_a_point_source_falls_on_the_sensitive_area_or_is_lost():
    # no blur, fill factor 0.5: the sensitive square has side 0.707 px about the pixel centre
    centre = opt.point_source_image(np.array([[10.0, 10.0]]), 100.0, 20, 20, 0.0, 0.0, 0.5)
    assert centre[10, 10] == pytest.approx(200.0) and centre.sum() == pytest.approx(200.0)
    dead = opt.point_source_image(np.array([[10.45, 10.0]]), 100.0, 20, 20, 0.0, 0.0, 0.5)
    assert dead.sum() == 0.0
    # over uniformly spread positions the mean total is the point's charge (energy kept on average)
    rng = np.random.default_rng(2)
    totals = [opt.point_source_image(rng.uniform(5, 6, (1, 2)), 100.0, 12, 12, 0.0, 0.1, 0.5).sum()
              for _ in range(400)]
    # totals are 0..200, sd <= 100: the mean of 400 is within 4 sd / 20 of 100
    assert np.mean(totals) == pytest.approx(100.0, abs=4 * 100.0 / 20)


@pytest.mark.parametrize("blur_px, sigma_px", [(2.0, 0.3), (4.0, 0.4), (6.0, 0.5), (0.0, 1.0)])
def test_centroid_on_an_ideal_sensor_is_the_spot_centre(blur_px, sigma_px):
    rng = np.random.default_rng(3)
    errs = []
    for uv in rng.uniform(15.0, 16.0, (20, 2)):
        img = opt.point_source_image(uv[None], 5000.0, 32, 32, blur_px, sigma_px, 1.0)
        errs.append(_centroid(img) - uv)
    assert np.max(np.abs(errs)) < 0.01


def test_image_kernel_sums_to_one_and_keeps_a_flat_scene_flat():
    k = opt.image_kernel(3.0, 0.5, 0.5)
    assert k.sum() == pytest.approx(1.0) and k.shape[0] % 2 == 1
    # symmetric up to the blur circle's finite set of points
    for flipped in (k[::-1], k[:, ::-1], k.T):
        np.testing.assert_allclose(k, flipped, atol=2e-3 * k.max())
    flat = np.full((3, 20, 30), 7.0)
    np.testing.assert_allclose(opt.apply_psf(flat, k), flat)
    # a step edge is spread, but its total stays (away from the border)
    step = np.zeros((40, 40))
    step[:, 20:] = 1.0
    out = opt.apply_psf(step, k)
    assert out[:, 5:35].sum() == pytest.approx(step[:, 5:35].sum(), rel=1e-12)
    assert 0 < out[20, 19] < 1 and 0 < out[20, 20] < 1


def test_saturation_clips_at_the_full_well_and_blooming_keeps_the_clipped_charge():
    from simbench.sensor_model import SR2, electrons_to_dn

    fw = SR2.full_well_e
    assert electrons_to_dn(np.array([2.0 * fw, fw, 0.5 * fw]), SR2).tolist()[:2] == [65535, 65535]
    rng = np.random.default_rng(4)
    e = rng.uniform(0, 0.3 * fw, (4, 40, 50))
    e[:, 20, 25] += 6.0 * fw
    e[1, 10:12, 10:12] += 2.5 * fw
    out = opt.bloom(e, fw)
    assert out.max() <= fw
    np.testing.assert_allclose(out.sum(axis=(1, 2)), e.sum(axis=(1, 2)), rtol=1e-12)
    # the spilled charge fills the neighbours up: the spot grows a plateau, and all of it stays near
    assert np.count_nonzero(out[0, 16:25, 21:30] >= fw * (1 - 1e-9)) >= 4
    assert out[0, 14:27, 19:32].sum() == pytest.approx(e[0, 14:27, 19:32].sum(), rel=1e-9)
    # column blooming: the excess stays in the column
    col = opt.bloom(e[:1], fw, column_fraction=1.0)[0]
    assert np.allclose(col[:, :24], e[0, :, :24]) and np.allclose(col[:, 26:], e[0, :, 26:])
    assert col[:, 25].sum() == pytest.approx(e[0, :, 25].sum())


def test_rendered_led_spots_keep_their_light_and_sit_on_the_true_projections():
    """The LED field's spots through the lens (no dead area): each LED's charge is its radiometric total
    and its light centroid is the truth's projected centre (distortion included) to 0.01 px."""
    from pathlib import Path

    from simbench import geometry as geo
    from simbench import truth as tru
    from simbench.frame_plan import build_sensor, led_layout, plan_frames
    from simbench.scene import load_scene

    scene = load_scene(Path(__file__).resolve().parents[1] / "scenes" / "ledfield_sr2.yaml")
    sensor, _ = build_sensor(scene)
    lf = scene.ledfield
    plan = plan_frames(scene, sensor.intrinsics, sensor.distortion, sensor.width, sensor.height, 6)
    T_wb = geo.board_pose(lf.center_m, lf.normal, lf.up)
    _, pts_b = led_layout(lf)
    pts_w = pts_b @ T_wb[:3, :3].T + T_wb[:3, 3]
    nrm = np.tile(T_wb[:3, 2], (len(pts_w), 1))
    lens = opt.LensOptics(aberration_sigma_px=0.5, fill_factor=False)
    checked = 0
    for T in plan.T_world_cam[::2]:
        centre, vis = tru.target_truth(pts_w, nrm, T, sensor.intrinsics, sensor.distortion, sensor.width,
                                       sensor.height)
        inner = vis & np.all((centre > 5) & (centre < np.array([sensor.width, sensor.height]) - 6), axis=1)
        for k in np.flatnonzero(inner):  # spots wholly on the image
            one = np.zeros(len(pts_w), bool)
            one[k] = True
            img = tru.led_spots_through_lens(pts_w, nrm, one, T, sensor.intrinsics, sensor.distortion,
                                             sensor.width, sensor.height, lf.led_radius_m, lambda c, d: 1.0e5,
                                             lens, sensor)
            assert img.sum() == pytest.approx(1.0e5, rel=1e-6)
            assert np.max(np.abs(_centroid(img) - centre[k])) < 0.01, (k, _centroid(img), centre[k])
            checked += 1
    assert checked >= 60


def _sampled_centroid_rms_px(sigma_px, defocus_px, fill_factor, peak_over_full_well, n=8):
    """Per-axis RMS error of the extractor's plain centroid over an n x n grid of sub-pixel positions."""
    from rimproc.calib.targets.detection import TargetParams, detect_blobs

    rng = np.random.default_rng(4)
    full_well = 1.0e5
    offsets = (np.arange(n) + 0.5) / n - 0.5
    errs = []
    for du in offsets:
        for dv in offsets:
            uv = np.array([7.0 + du, 7.0 + dv])
            img = opt.point_source_image(uv[None], peak_over_full_well * full_well, 15, 15, defocus_px,
                                         sigma_px, fill_factor)
            img = opt.bloom(img, full_well) + 200.0 + rng.normal(0.0, 5.0, img.shape)
            found = np.asarray(detect_blobs(img, TargetParams(refine=False)).centroid_px).reshape(-1, 2)
            near = found[np.hypot(*(found - uv).T) < 1.0] if len(found) else found
            if len(near):      # a point on a pixel's dead area leaves no spot: lost, not displaced
                errs.append(near[0] - uv)
    return float(np.sqrt(np.mean(np.square(errs)))), len(errs)


def test_pixel_sampling_errs_a_centroid_at_most_as_much_as_a_point_on_whole_pixels():
    # a point source on pixels with no dead area lands its whole charge on one pixel: the centroid is
    # that pixel's centre, the error the offset, uniform over the pixel: RMS sqrt((n^2 - 1) / 12) / n on
    # an n x n grid of positions (1 / sqrt(12) = 0.289 px in the limit)
    n = 8
    rms, kept = _sampled_centroid_rms_px(0.0, 0.0, 1.0, 0.5, n)
    assert kept == n * n
    assert rms == pytest.approx(np.sqrt((n * n - 1) / 12.0) / n, abs=0.003)
    # any blur, dead area or saturation (blooming included) spreads or loses the light, never moves
    # the centroid further: the largest sampling error of a centroid is this one
    for sigma_px, defocus_px, ff, peak in [(0.05, 0.0, 0.5, 0.5), (0.1, 0.0, 0.25, 20.0), (0.0, 0.5, 0.25, 20.0),
                                           (0.0, 0.5, 0.5, 0.5), (0.1, 0.7, 0.5, 20.0), (0.3, 0.0, 0.5, 20.0)]:
        other, kept = _sampled_centroid_rms_px(sigma_px, defocus_px, ff, peak, n)
        assert kept > n * n // 2
        assert other <= rms + 0.01, (sigma_px, defocus_px, ff, peak, other)
