"""Background model: a person staying in front of the background for 40 % of the sequence does not bias it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from rimproc.track.background import BackgroundParams, background_from_frames, foreground_mask

SIGMA_M = 0.08


def _sequence(rng: np.random.Generator, n_frames=200, n_px=2000, bg_m=5.0, near_m=3 * SIGMA_M, share=0.4):
    """Pixels at ``bg_m`` with Gaussian noise; a person ``near_m`` nearer in the last ``share`` of the frames."""
    r = bg_m + SIGMA_M * rng.standard_normal((n_frames, 1, n_px))
    r[int(n_frames * (1 - share)):] -= near_m
    return r


def test_empty_pixels_give_mean_and_sigma():
    frames = _sequence(np.random.default_rng(2), share=0.0)
    bg = background_from_frames(frames)
    # ~166 of 200 samples kept (above mean - 1 sigma); the truncation-corrected mean carries the error of
    # the estimated sigma (mean = kept mean - sigma lam), which about doubles its standard error:
    # se ~ 1.9 sigma / sqrt(166)
    se = 1.9 * SIGMA_M / np.sqrt(166)
    assert abs(np.median(bg.mean_m) - 5.0) < 0.003
    assert np.quantile(np.abs(bg.mean_m - 5.0), 0.99) < 3.5 * se
    assert abs(np.median(bg.sigma_m) / SIGMA_M - 1.0) < 0.05


def test_person_in_front_for_40_percent_does_not_pull_background():
    frames = _sequence(np.random.default_rng(3))
    bg = background_from_frames(frames)
    # the person (3 sigma nearer) leaks 2 % of their samples into the one-sided window at 1 sigma:
    # bias below 0.2 sigma, sigma within 10 %
    assert abs(np.median(bg.mean_m) - 5.0) < 0.2 * SIGMA_M
    assert abs(np.median(bg.sigma_m) / SIGMA_M - 1.0) < 0.10
    fg = foreground_mask(frames[-1], bg, replace(BackgroundParams(), min_difference_m=0.1))
    assert fg.mean() > 0.4  # at the 3 sigma test about half of the person's pixels


def test_symmetric_window_is_pulled_towards_the_person():
    """The symmetric sigma clipping (near_clip_sigma None) is biased here by more than 0.4 sigma."""
    frames = _sequence(np.random.default_rng(3))
    bg = background_from_frames(frames, replace(BackgroundParams(), near_clip_sigma=None))
    assert np.median(5.0 - bg.mean_m) > 0.4 * SIGMA_M
    assert foreground_mask(frames[-1], bg, replace(BackgroundParams(), min_difference_m=0.1)).mean() < 0.2


def test_a_long_recordings_background_comes_from_frames_spread_over_it(tmp_path, monkeypatch):
    """Above ``background_max_frames`` the background is estimated from that many frames spread evenly over
    the recording (memory), and it is the whole recording's within the noise: the far mode is a share of each
    pixel's time, which an even subsample keeps. Synthetic room, one person walking through (tests.support)."""
    import rimproc.track.runner as runner
    from rimproc import TrackParams, track_recording
    from rimproc.io import open_recording
    from rimproc.track.params import TrackerParams
    from tests.support.synthetic import SyntheticPerson, SyntheticRoom, straight_walk, write_recording

    path = tmp_path / "walk.h5"
    room = SyntheticRoom()
    write_recording(path, room, [SyntheticPerson(1, straight_walk((-1.5, 4.0), (1.5, 4.0), 60))], 10.0,
                    np.random.default_rng(11))
    seen = []
    real = runner.background_from_frames
    monkeypatch.setattr(runner, "background_from_frames", lambda f, p: seen.append(f.shape[0]) or real(f, p))
    with open_recording(path) as rec:
        full = runner._background(rec, TrackerParams(), None)
        part = runner._background(rec, TrackerParams(background_max_frames=15), None)
    assert seen == [60, 15]
    # 15 of the 60 frames: the two estimates differ by the noise of the frames left out,
    # sigma_diff = sigma sqrt(1/15 - 1/60) for a mean (the far-mode estimator is a little less efficient)
    sigma_diff = room.noise_m * np.sqrt(1 / 15 - 1 / 60)
    dev = np.abs(part.mean_m - full.mean_m) / sigma_diff
    assert 0.5 * 0.674 < np.nanmedian(dev) < 1.5 * 0.674                   # the median of |N(0, 1)|
    assert np.nanpercentile(dev, 99) < 4.0                                  # 2.58 for a mean
    tracks = track_recording(path, params=TrackParams(tracker=TrackerParams(background_max_frames=15)))
    assert tracks.ids == [1]


def test_a_large_cameras_background_comes_from_as_many_frames_as_fit_in_memory():
    """600 frames of a 640 x 576 depth camera would take 16 GB in the estimate; it takes the frames that fit."""
    from rimproc.track.params import TrackerParams
    from rimproc.track.runner import BACKGROUND_COPIES, background_frames_of

    p = TrackerParams()
    assert len(background_frames_of(5000, 144, 176, p)) == 600     # the SR-3000: the frame cap
    big = background_frames_of(5000, 576, 640, p)
    assert len(big) * BACKGROUND_COPIES * 8 * 576 * 640 <= p.background_memory_bytes
    assert len(big) >= 0.9 * p.background_memory_bytes / (BACKGROUND_COPIES * 8 * 576 * 640)
    assert big[0] == 0 and big[-1] == 4999 and np.ptp(np.diff(big)) <= 1  # spread evenly
    assert len(background_frames_of(30, 576, 640, p)) == 30          # a short recording: all its frames
    tiny = replace(p, background_memory_bytes=1.0)
    assert len(background_frames_of(5000, 576, 640, tiny)) == p.background_min_frames
    assert len(background_frames_of(0, 576, 640, p)) == 0


def test_reading_chosen_frames_gives_those_frames_of_the_whole_read(tmp_path):
    """``read_distance(frames=...)`` decodes only the frames asked for (across blocks) and gives them as the
    whole read does, median filter included."""
    from rimproc.io import open_recording
    from rimproc.track.runner import read_distance
    from tests.support.synthetic import SyntheticPerson, SyntheticRoom, straight_walk, write_recording

    path = tmp_path / "walk.h5"
    write_recording(path, SyntheticRoom(), [SyntheticPerson(1, straight_walk((-1.5, 4.0), (1.5, 4.0), 40))], 10.0,
                    np.random.default_rng(12))
    chosen = [0, 7, 15, 16, 39]
    with open_recording(path) as rec:
        whole = dict(read_distance(rec, batch=16, median_px=3))
        some = list(read_distance(rec, batch=16, median_px=3, frames=chosen))
    assert [i for i, _ in some] == chosen
    for i, frame in some:
        np.testing.assert_array_equal(frame, whole[i])
