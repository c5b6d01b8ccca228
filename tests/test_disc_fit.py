"""Disc-coverage fit of sharply imaged LED discs, against exact disc images of known centre."""

from __future__ import annotations

import numpy as np
import pytest

from rimproc.calib.disc_fit import DiscFitParams, disc_coverage, fit_disc

SIZE = 15


def _sampled_disc(centre, axes, n=64):
    """Coverage of each pixel by the ellipse {c + A y : |y| <= 1}, counted on n x n point samples."""
    off = (np.arange(n) + 0.5) / n - 0.5
    u = (np.arange(SIZE)[:, None] + off).ravel()
    U, V = np.meshgrid(u, u)
    y = np.einsum("ij,jkl->ikl", np.linalg.inv(axes), np.stack([U - centre[0], V - centre[1]]))
    inside = (y ** 2).sum(axis=0) <= 1.0
    return inside.reshape(SIZE, n, SIZE, n).mean(axis=(1, 3))


def _ellipse(rng, minor_px):
    major = minor_px * rng.uniform(1.0, 2.0)
    th = rng.uniform(0.0, np.pi)
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    return rot @ np.diag([major, minor_px])


def _start(img):
    vv, uu = np.mgrid[0:SIZE, 0:SIZE]
    w = np.clip(img, 0.0, None)
    w = w / w.sum()
    cu, cv = (w * uu).sum(), (w * vv).sum()
    d = np.stack([uu - cu, vv - cv])
    return np.array([cu, cv]), np.einsum("ixy,jxy,xy->ij", d, d, w)


def test_coverage_integrates_to_the_ellipse_area():
    A = np.array([[2.3, 0.0], [0.7, 1.4]])
    cov = disc_coverage((SIZE, SIZE), (0, 0), (7.2, 6.9), A, subsamples=16)
    assert cov.sum() == pytest.approx(np.pi * abs(np.linalg.det(A)), rel=2e-3)
    assert np.all((cov >= 0) & (cov <= 1))


def test_fit_recovers_the_centre_where_the_centroid_locks_to_the_pixel_grid():
    rng = np.random.default_rng(11)
    err_fit, err_cen = [], []
    for _ in range(30):
        c = np.array([7.0, 7.0]) + rng.uniform(-0.5, 0.5, 2)
        A = _ellipse(rng, rng.uniform(1.0, 2.0))
        img = 400.0 * _sampled_disc(c, A) / (np.pi * abs(np.linalg.det(A)))
        start, mom = _start(img)
        fit = fit_disc(img, (0, 0), start, mom, img.sum())
        assert fit is not None
        err_fit.append(fit - c)
        err_cen.append(start - c)
    rms_fit = np.sqrt(np.mean(np.square(err_fit)))
    rms_cen = np.sqrt(np.mean(np.square(err_cen)))
    # noise-free: the centroid's error is its pixelisation alone (~0.01 px for these sizes); the fit's is
    # the 64 x 64 sampling of the test image and the model's 8 x 8 (a few thousandths of a pixel)
    assert rms_cen > 0.005
    assert rms_fit < 0.3 * rms_cen, (rms_fit, rms_cen)


def test_fit_on_a_sloping_background_and_noise_stays_within_the_noise_bound():
    rng = np.random.default_rng(12)
    errs = []
    flux, noise = 2000.0, 1.0
    for _ in range(30):
        c = np.array([7.0, 7.0]) + rng.uniform(-0.5, 0.5, 2)
        A = _ellipse(rng, 1.5)
        vv, uu = np.mgrid[0:SIZE, 0:SIZE]
        img = (flux * _sampled_disc(c, A) / (np.pi * abs(np.linalg.det(A))) + 50.0 + 3.0 * (uu - 7) - 2.0 * (vv - 7)
               + rng.normal(0.0, noise, (SIZE, SIZE)))
        bg = 50.0 + 3.0 * (uu - 7) - 2.0 * (vv - 7)
        start, mom = _start(img - bg)
        fit = fit_disc(img - 50.0, (0, 0), start, mom, (img - bg).sum())  # the plane's slope is left to the fit
        assert fit is not None
        errs.append(fit - c)
    # Cramer-Rao for a flat disc: only its rim moves with the centre, so per axis
    # sigma_c ~ noise / (level * sqrt(pi R)), level = F / (pi a b); worst case here a = 3, b = R = 1.5 px.
    # Plus the model's 8 x 8 sub-sampling (< 0.004 px, the noise-free test)
    level = flux / (np.pi * 3.0 * 1.5)
    bound = noise / (level * np.sqrt(np.pi * 1.5))
    assert np.sqrt(np.mean(np.square(errs))) < 3.0 * bound + 0.004


def test_fit_refuses_discs_too_small_to_determine():
    rng = np.random.default_rng(13)
    c = np.array([7.2, 6.8])
    A = _ellipse(rng, 0.35)
    img = 300.0 * _sampled_disc(c, A) / (np.pi * abs(np.linalg.det(A)))
    start, mom = _start(img)
    assert fit_disc(img, (0, 0), start, mom, img.sum(), DiscFitParams()) is None
