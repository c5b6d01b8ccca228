"""Background, threshold clusters, 3D body centres, several people end to end through the recording format and CLI."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from rimproc.camera import pixel_rays, project
from rimproc.track.background import (BackgroundParams, OnlineBackground, background_from_frames,
                                      foreground_mask)
from tests.support.synthetic import (SyntheticPerson, SyntheticRoom, camera_pose, render_sequence, straight_walk,
                                     write_recording)
from rimproc.track.threshold import ClusterParams, assign, clean_mask, find_clusters
from rimproc.track.trajectory import body_centre_world, camera_to_world, pixel_to_camera


def test_background_mean_and_variance_and_online_equal_numpy():
    rng = np.random.default_rng(0)
    frames = 3.0 + 0.01 * rng.standard_normal((40, 6, 7))
    frames[5, 2, 3] = np.nan
    plain = background_from_frames(frames, BackgroundParams(clip_sigma=None, min_sigma_m=0.0))
    np.testing.assert_allclose(plain.mean_m, np.nanmean(frames, axis=0), atol=1e-12)
    np.testing.assert_allclose(plain.var_m2, np.nanvar(frames, axis=0, ddof=1), atol=1e-15)
    assert plain.count[2, 3] == 39
    acc = OnlineBackground((6, 7), min_sigma_m=0.0)
    for f in frames:
        acc.update(f)
    online = acc.result()
    np.testing.assert_allclose(online.mean_m, plain.mean_m, atol=1e-12)
    np.testing.assert_allclose(online.var_m2, plain.var_m2, atol=1e-15)


def test_sigma_clipped_background_ignores_a_person_standing_a_third_of_the_time():
    rng = np.random.default_rng(1)
    frames = 5.0 + 0.01 * rng.standard_normal((30, 4, 4))
    frames[:10, 1, 1] = 3.0  # a person in front of the wall for 10 of 30 frames
    plain = background_from_frames(frames, BackgroundParams(clip_sigma=None))
    clipped = background_from_frames(frames)
    assert abs(plain.mean_m[1, 1] - 5.0) > 0.5  # the seed's plain mean is pulled towards the person
    assert abs(clipped.mean_m[1, 1] - 5.0) < 3 * 0.01 / np.sqrt(20) + 1e-3
    assert clipped.sigma_m[1, 1] == pytest.approx(0.01, rel=0.5)
    fg = foreground_mask(frames[0], clipped)
    assert fg[1, 1] and fg.sum() == 1


def test_cleaning_removes_speckle_and_keeps_thin_limbs_and_bodies_cut_by_the_border():
    fg = np.zeros((40, 50), bool)
    fg[10:35, 20:28] = True          # a body
    fg[15, 28:36] = True             # a one-pixel-thin arm attached to it
    fg[4:7, 4:6] = True              # speckle: a 3x2 blob
    fg[12:30, 0:2] = True            # two columns of a person entering at the left border
    fg[2, 40] = True                 # a single pixel
    plain = clean_mask(fg, ClusterParams(reconstruct=False))
    kept = clean_mask(fg)
    assert not plain[15, 30:36].any() and not plain[12:30, 0:2].any()   # the plain opening loses both
    assert kept[10:35, 20:28].all() and kept[15, 28:36].all()          # the arm grows back with its body
    assert kept[12:30, 0:2].all()                                       # the border strip stays
    assert not kept[4:7, 4:6].any() and not kept[2, 40]                 # the speckle goes
    assert not (kept & ~fg).any()                                       # nothing is added


def _part(u0, u1, v0, v1, range_m, extra=()):
    from rimproc.track.threshold import Cluster

    vv, uu = np.mgrid[v0:v1 + 1, u0:u1 + 1]
    pix = np.column_stack([vv.ravel(), uu.ravel()])
    if len(extra):
        pix = np.vstack([pix, np.asarray(extra)])
    box = np.array([pix[:, 1].min(), pix[:, 0].min(), pix[:, 1].max(), pix[:, 0].max()], float)
    return Cluster(box, pix, range_m, np.zeros(3))


def test_parts_join_by_the_width_of_their_mass_not_of_a_thin_arm():
    from rimproc.track.threshold import _merge_parts

    fx = 200.0   # at 4 m a pixel is 2 cm: a body 0.45 m is 22 px, 0.85 m is 42.5 px
    arm = [(30, u) for u in range(62, 76)] + [(31, 95)]           # a one-pixel arm and a stray pixel
    upper, lower = _part(40, 61, 10, 40, 4.0, arm), _part(40, 61, 42, 80, 4.1)
    assert (max(upper.box_px[2], lower.box_px[2]) - 40 + 1) * 4.0 / fx > 0.85   # the boxes are too wide
    joined = _merge_parts([upper, lower], np.full((100, 120), 4.0), ClusterParams(), fx)
    assert len(joined) == 1 and joined[0].size == upper.size + lower.size
    # two people side by side, 4 px (8 cm) apart at the same range, stay two
    left, right = _part(20, 41, 10, 80, 4.0), _part(46, 67, 10, 80, 4.05)
    assert len(_merge_parts([left, right], np.full((100, 120), 4.0), ClusterParams(), fx)) == 2


def _room_two_people(n=24, seed=0):
    room = SyntheticRoom()
    people = [SyntheticPerson(1, straight_walk((-1.6, 4.5), (1.6, 3.5), n)),
              SyntheticPerson(2, straight_walk((1.6, 5.2), (-1.6, 4.6), n))]
    return room, people, render_sequence(room, people, np.random.default_rng(seed))


def test_clusters_separate_people_by_range_continuity_and_give_their_boxes():
    room, people, data = _room_two_people()
    t = 12  # the two overlap in the image, the far one partly hidden
    bg = background_from_frames(data["distance"])
    d = data["distance"][t].astype(float)
    fg = clean_mask(foreground_mask(d, bg))
    rays = pixel_rays(room.width, room.height, room.intrinsics, room.distortion)[:, :, 0, :]
    clusters, labels = find_clusters(d, fg, rays, room.intrinsics.fy)
    truth = data["instance"][t]
    boxes = data["box_px"][t]
    assert len(clusters) == 2
    for k, cl in enumerate(clusters):
        ids, counts = np.unique(truth[labels == k], return_counts=True)
        pid = ids[np.argmax(counts)]
        assert counts.max() / counts.sum() > 0.97  # one person per cluster
        # the detectable part of the person: pixels further than the minimum difference from the background
        # (the feet touch the floor), by the true ranges
        sep = np.abs(data["range_m"][t] - bg.mean_m) > BackgroundParams().min_difference_m
        vv, uu = np.nonzero((truth == pid) & sep)
        np.testing.assert_allclose(cl.box_px, [uu.min(), vv.min(), uu.max(), vv.max()], atol=1.5)
        np.testing.assert_allclose(cl.box_px[:3], boxes[pid - 1][:3], atol=1.5)
    # without range continuity (a huge jump allowed) the touching people merge into one cluster
    merged, _ = find_clusters(d, fg, rays, room.intrinsics.fy, ClusterParams(range_jump_m=10.0, range_gap_m=0.0))
    assert len(merged) == 1


def test_a_tracks_window_adds_only_the_foreground_attached_to_its_cluster():
    """Foreground no cluster took inside a Condensation track's window: an arm touching the cluster (also
    diagonally) belongs to its person; flying pixels at the edge of someone nearer, two columns off, do not."""
    from rimproc.track.boxes import connected_to

    own = np.zeros((20, 30), bool)
    own[4:16, 10:16] = True                      # the track's cluster
    mask = own.copy()
    mask[8:10, 16:20] = True                     # an arm, touching it
    mask[16, 16] = mask[17, 17] = True           # a hand, touching it diagonally
    mask[3:17, 5:8] = True                       # flying pixels two columns off
    got = connected_to(mask, own)
    want = np.zeros_like(own)
    want[8:10, 16:20] = True
    want[16, 16] = want[17, 17] = True
    np.testing.assert_array_equal(got, want)
    assert not connected_to(own, own).any()


def test_pixel_to_camera_inverts_projection_and_body_centre_hits_the_axis():
    room = SyntheticRoom()
    rng = np.random.default_rng(2)
    pts = np.column_stack([rng.uniform(-1, 1, 20), rng.uniform(-0.5, 0.8, 20), rng.uniform(2, 6, 20)])
    uv = project(pts, room.intrinsics, room.distortion)
    back = pixel_to_camera(uv, np.linalg.norm(pts, axis=1), room.intrinsics, room.distortion)
    np.testing.assert_allclose(back, pts, atol=1e-9)
    # a person standing still: the body centre from its visible points is near the cylinder's axis
    person = SyntheticPerson(1, np.tile([[0.4, 4.0, 0.88]], (1, 1)))
    data = render_sequence(SyntheticRoom(noise_m=0.0), [person], rng)
    vv, uu = np.nonzero(data["instance"][0] == 1)
    rays = pixel_rays(room.width, room.height, room.intrinsics, room.distortion)[:, :, 0, :]
    p_cam = rays[vv, uu] * data["range_m"][0][vv, uu][:, None]
    # the cylinder's centre is at half its height (a real body's pelvis at 0.53 of it, the default)
    centre = body_centre_world(p_cam, camera_pose(room), body_depth_m=0.1, centre_height_fraction=0.5)
    np.testing.assert_allclose(camera_to_world(p_cam, camera_pose(room))[:, 2].max(), 1.76, atol=0.01)
    assert np.linalg.norm(centre[:2] - [0.4, 4.0]) < 0.05
    assert abs(centre[2] - 0.88) < 0.05


def test_hungarian_assignment_respects_the_gate():
    cost = np.array([[0.1, 2.0], [0.2, 0.3], [np.inf, 5.0]])
    assert sorted(assign(cost, 0.5)) == [(0, 0), (1, 1)]
    assert assign(np.zeros((0, 3)), 1.0) == []


@pytest.fixture(scope="module")
def crossing_recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "cross.h5"
    n = 30
    room = SyntheticRoom()
    people = [SyntheticPerson(1, straight_walk((-1.8, 4.6), (1.8, 3.6), n)),
              SyntheticPerson(2, straight_walk((1.8, 5.3), (-1.8, 4.5), n))]
    write_recording(path, room, people, 5.0, np.random.default_rng(4))
    return path


@pytest.mark.parametrize("method", ["condensation", "threshold"])
def test_two_people_crossing_end_to_end_through_the_cli(crossing_recording, tmp_path, method):
    from rimproc.cli import COMMANDS, build_parser, run_cli

    parser = build_parser({k: COMMANDS[k] for k in ("track", "score")})
    out = tmp_path / method
    assert run_cli(["track", str(crossing_recording), "--method", method, "-o", str(out), "--quiet"], parser) == 0
    for name in ("tracks.csv", "trajectories_3d.csv", "trajectories.png", "overlay.gif"):
        assert (out / name).stat().st_size > 0
    rows = list(csv.reader(open(out / "tracks.csv")))
    assert all(len(r) == 10 for r in rows) and min(int(r[0]) for r in rows) == 1  # 1-based frames
    scores_path = tmp_path / "scores.json"
    assert run_cli(["score", str(crossing_recording), "--tracks", str(out), "-o", str(scores_path)], parser) == 0
    s = json.loads(scores_path.read_text())["tracking"]
    assert set(s) == {"mota", "motp", "idf1", "hota", "id_switches", "num_frames", "num_gt_tracks",
                      "trajectory_rmse_m"}
    assert s["num_frames"] == 30 and s["num_gt_tracks"] == 2
    assert s["id_switches"] <= 1 and s["idf1"] >= 0.9 and s["mota"] >= 0.9
    assert s["trajectory_rmse_m"] < 0.15


def test_track_command_bad_input(tmp_path, capsys):
    from rimproc.cli import COMMANDS, build_parser, run_cli

    parser = build_parser({"track": COMMANDS["track"]})
    bad = tmp_path / "x.h5"
    bad.write_text("not hdf5")
    assert run_cli(["track", str(bad), "-o", str(tmp_path / "o")], parser) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "x.h5" in err
    assert not (tmp_path / "o" / "tracks.csv").exists()


@pytest.mark.parametrize("method", ["condensation", "threshold"])
def test_a_person_who_sits_down_keeps_one_identity(tmp_path, method):
    from rimproc.io import open_recording
    from rimproc.score.tracking import score_tracking
    from rimproc.track.multi import TrackerParams
    from rimproc.track.runner import run_tracker, write_track_files

    n_walk, n_sit, n_stay = 12, 5, 13
    walk = straight_walk((-1.6, 4.3), (0.2, 4.0), n_walk)
    half_h = np.concatenate([np.full(n_walk, 0.88), np.linspace(0.88, 0.62, n_sit + 1)[1:], np.full(n_stay, 0.62)])
    xy = np.vstack([walk[:, :2], np.repeat(walk[-1:, :2], n_sit + n_stay, axis=0)])
    centre = np.column_stack([xy, half_h])  # feet stay on the floor while the body lowers
    axes = np.column_stack([np.full_like(half_h, 0.22), np.where(half_h < 0.8, 0.3, 0.14), half_h])
    path = tmp_path / "sit.h5"
    write_recording(path, SyntheticRoom(), [SyntheticPerson(1, centre, axes)], 5.0, np.random.default_rng(1))
    with open_recording(path) as rec:
        rows, _ = run_tracker(rec, TrackerParams(method=method), np.random.default_rng(0))
        write_track_files(rows, tmp_path / "t")
        s = score_tracking(rec, tmp_path / "t")
    assert {r.id for r in rows} == {1}  # one identity, through the sit and while sitting still
    assert s["id_switches"] == 0 and s["mota"] >= 0.9 and s["idf1"] >= 0.9
    assert max(r.frame for r in rows) == n_walk + n_sit + n_stay - 1  # still tracked in the last frame


def test_track_a_raw_recording_without_truth_with_a_calibration_file(tmp_path):
    """Real-recording path: /raw only (decoded on the fly), no truth or pose, intrinsics from CAL.yaml,
    background from the first (empty) frames; positions come out in the camera frame."""
    from rimproc.calibration import write_calibration_sections
    from rimproc.cli import COMMANDS, build_parser, run_cli
    from rimproc.io import RecordingWriter
    from rimproc.model import SPEED_OF_LIGHT_M_S, Distortion
    from tests.support.helpers import synth_taps

    room = SyntheticRoom(wall_y_m=6.0)  # every range inside the 7.49 m unambiguous range of 20 MHz
    n_empty, n_walk = 6, 12
    centre = np.vstack([np.full((n_empty, 3), np.nan), straight_walk((-1.2, 4.0), (1.2, 4.0), n_walk)])
    data = render_sequence(room, [SyntheticPerson(1, centre)], np.random.default_rng(3))
    f_mod = 20e6
    phase = 4 * np.pi * f_mod * data["distance"].astype(float) / SPEED_OF_LIGHT_M_S
    taps = np.round(synth_taps(phase, 800.0, 1500.0)).astype(np.uint16)
    sensor = room.sensor(5.0)
    from dataclasses import replace

    sensor = replace(sensor, intrinsics=None, distortion=Distortion())  # the file carries no camera model
    rec = tmp_path / "raw.h5"
    with RecordingWriter(rec, sensor, attrs={"source": "import:test"}) as w:
        w.append(np.arange(len(taps)) / 5.0, {"raw": taps})
    cal = tmp_path / "cal.yaml"
    write_calibration_sections(cal, {"intrinsics": room.intrinsics.as_dict(),
                                     "distortion": {k: v for k, v in room.distortion.as_dict().items()
                                                    if k in ("k1", "k2", "p1", "p2", "k3")}})
    parser = build_parser({"track": COMMANDS["track"]})
    out = tmp_path / "tracks"
    assert run_cli(["track", str(rec), "-o", str(out), "--quiet"], parser) == 2  # no intrinsics: one-line error
    assert run_cli(["track", str(rec), "-o", str(out), "--quiet", "--calibration", str(cal),
                    "--background-frames", str(n_empty)], parser) == 0
    rows = list(csv.DictReader(open(out / "trajectories_3d.csv")))
    assert {r["frame_name"] for r in rows} == {"camera"} and {r["id"] for r in rows} == {"1"}
    assert len(rows) >= n_walk - 1
    # camera frame: the ray through the box centre at the person's range (plus half a body depth)
    p = np.array([[float(r[k]) for k in ("x_m", "y_m", "z_m")] for r in rows])
    frames = np.array([int(r["frame"]) - 1 - n_empty for r in rows])
    truth_cam = (np.linalg.inv(camera_pose(room)) @ np.column_stack([centre[n_empty:], np.ones(n_walk)]).T).T[:, :3]
    err = np.linalg.norm(p - truth_cam[frames], axis=1)
    assert np.all(err < 0.3), err  # the box centre is not the body centre: a coarser estimate than with a pose


def test_rts_smoother_keeps_a_straight_walk_and_reduces_white_noise():
    from rimproc.track.trajectory import smooth_trajectory

    t = np.arange(60) / 5.0
    truth = np.column_stack([1.0 + 1.2 * t, 2.0 - 0.3 * t, np.full_like(t, 0.95)])
    np.testing.assert_allclose(smooth_trajectory(t, truth), truth, atol=1e-9)  # constant velocity: unchanged
    rng = np.random.default_rng(0)
    noisy = truth + 0.06 * rng.standard_normal(truth.shape)
    sm = smooth_trajectory(t, noisy, accel_sigma_m_s2=0.5, meas_sigma_m=0.06)
    rms_in = np.sqrt(np.mean((noisy - truth) ** 2))
    rms_out = np.sqrt(np.mean((sm - truth) ** 2))
    assert rms_out < 0.6 * rms_in  # a smoother over many frames of a straight line averages the noise down
    # gaps in time are handled: drop a block of frames
    keep = np.r_[0:20, 30:60]
    sm2 = smooth_trajectory(t[keep], noisy[keep], 0.5, 0.06)
    assert np.sqrt(np.mean((sm2 - truth[keep]) ** 2)) < 0.6 * rms_in


def test_reported_box_covers_the_person_when_the_particle_box_is_small_and_offset():
    """The Condensation estimate is a noisy box (at 5 Hz at times a third of a person's height off); the box
    reported for a track with its own cluster is the person's whole extent, not what a window around the
    particles' box happens to cut out of it (the head lost when the particles sit low)."""
    from rimproc.track.condensation import CondensationParams
    from rimproc.track.motion import MotionNoise
    from rimproc.track.multi import MultiTracker, TrackerParams, _iou

    n_empty, n_walk = 5, 4
    room = SyntheticRoom()
    centre = np.vstack([np.full((n_empty, 3), np.nan), straight_walk((-0.3, 4.2), (0.0, 4.2), n_walk)])
    data = render_sequence(room, [SyntheticPerson(1, centre)], np.random.default_rng(5))
    bg = background_from_frames(data["distance"][:n_empty])
    still = CondensationParams(noise=MotionNoise(*([0.0] * 8)))  # the particles stay where they are put
    params = TrackerParams(condensation=still, median_px=1, smooth_accel_m_s2=None)
    tracker = MultiTracker(bg, room.intrinsics, room.distortion, params, np.random.default_rng(0))
    pose = camera_pose(room)
    t0, t1 = n_empty, n_empty + 1
    assert [o.id for o in tracker.step(t0 / 5.0, data["distance"][t0].astype(float), pose)] == [1]
    (track,) = tracker.tracks
    filt = track.filt
    # every particle on one box: 0.8 of the person's height, its top 0.45 of the height below the head
    # (the lower body and the floor in front of the feet), the person's width, centred on the person
    d = data["distance"][t1].astype(float)
    u0, v0, u1, v1 = data["box_px"][t1, 0]
    height = v1 - v0
    x, y = 0.5 * (u0 + u1), v0 + 0.45 * height + 0.4 * height
    r_c = d[int(np.floor(y + 0.5)), int(np.floor(x + 0.5))]
    state = np.array([x, y, 0, 0, 0, 0, 0.5 * (u1 - u0) * r_c / room.intrinsics.fx,
                      0.4 * height * r_c / room.intrinsics.fy])
    filt.particles = np.tile(state, (len(filt.particles), 1))
    (out,) = tracker.step(t1 / 5.0, d, pose)
    assert tracker.tracks[0].filt is filt  # not re-initialised from the cluster: the box is the reported one
    # the window (the particles' box grown by refine_margin = 0.15 of its size) reaches up to
    # 0.45 - 0.15 * 0.8 = 0.33 of the height below the head: a box inside it has IoU <= 0.67 with the truth
    window_bound = 1.0 - (0.45 - params.refine_margin * 0.8)
    # the person's detectable pixels (further than the foreground threshold from the background, by the true
    # ranges: the feet touch the floor), the independent truth of the extent
    sep = np.abs(data["range_m"][t1] - bg.mean_m) > BackgroundParams().min_difference_m
    vv, uu = np.nonzero((data["instance"][t1] == 1) & sep)
    np.testing.assert_allclose(out.box_px, [uu.min(), vv.min(), uu.max(), vv.max()], atol=1.5)
    # edges within 1.5 px of the truth's: IoU at least that of the box shrunk or grown by 1.5 px a side, which
    # no box inside the window reaches
    w, h = u1 - u0 + 1, v1 - v0 + 1
    edge_bound = min((w - 3) * (h - 3) / (w * h), w * h / ((w + 3) * (h + 3)))
    assert edge_bound > window_bound
    assert _iou(out.box_px, data["box_px"][t1, 0]) >= edge_bound
