"""LED extraction (threshold + centroid) and identification against exact synthetic projections."""

from __future__ import annotations

import numpy as np
import pytest

from tests.support.bundle_synth import draw_led_image, station_led_uv, synthetic_network
from rimproc.calib.targets import LedBoard, TargetParams, detect_blobs, extract_station, identify_board
from rimproc.calib.targets.identification import identify_board_among
from rimproc.calib.targets.station import choose_spot_model_by_fit, find_station, refine_station

BOARD = LedBoard.default()
IDS = BOARD.all_ids()


@pytest.fixture(scope="module")
def net():
    return synthetic_network(np.random.default_rng(11), 35, centroid_sigma_px=0.0, max_tilt_rad=np.deg2rad(60))


def test_board_layout_is_the_documented_one():
    assert BOARD.ids == tuple(str(i) for i in range(25))
    np.testing.assert_allclose(BOARD.points_m[0], [-0.2, 0.2, 0.0])
    np.testing.assert_allclose(BOARD.points_m[4], [0.2, 0.2, 0.0])
    np.testing.assert_allclose(BOARD.points_m[24], [0.2, -0.2, 0.0])
    np.testing.assert_allclose(BOARD.cue_point_m, [0.30, 0.15, 0.0])
    # the cue's grid position differs under all 8 symmetries of the square grid
    c = BOARD.cue_point_m[:2]
    images = set()
    for R in (np.eye(2), [[0, -1], [1, 0]], [[-1, 0], [0, -1]], [[0, 1], [-1, 0]]):
        for M in (np.eye(2), np.diag([-1, 1])):
            images.add(tuple(np.round(np.asarray(R) @ M @ c, 9)))
    assert len(images) == 8


def test_every_station_is_identified_with_subpixel_centroids(net):
    rng = np.random.default_rng(1)
    errs = []
    for s in range(net.observations.num_stations):
        uv = station_led_uv(net, s)
        img = draw_led_image(uv, net.observations.image_size, rng, noise=5.0)
        found = extract_station(img)
        assert found is not None, s
        got = np.array([found[i] for i in IDS])
        errs.append(got - uv)
    errs = np.concatenate(errs)
    # noise 5 DN on spots of 2000 DN peak: the centroid's own noise is ~0.003 px
    assert np.max(np.abs(errs)) < 0.03
    assert np.sqrt(np.mean(errs ** 2)) < 0.008


def test_close_spots_of_far_stations_are_deblended(net):
    # wide spots (sigma 1.2 px) 5-8 px apart: their tails pull plain centroids by up to ~0.2 px
    far = [s for s in range(net.observations.num_stations)
           if np.median(net.range_true_m[net.observations.station_index == s]) > 2.0]
    assert len(far) >= 5
    plain, refined = [], []
    for s in far:
        uv = station_led_uv(net, s)
        img = draw_led_image(uv, net.observations.image_size, np.random.default_rng(s), noise=0.0, sigma_px=1.2)
        for out, refine in ((plain, False), (refined, True)):
            found = extract_station(img, params=TargetParams(refine=refine))
            if found is not None:
                out.append(np.array([found[i] for i in IDS]) - uv)
    assert np.max(np.abs(np.concatenate(refined))) < 0.01
    assert np.max(np.abs(np.concatenate(plain))) > 0.05


def test_identification_ignores_blob_order(net):
    uv = station_led_uv(net, 3)
    perm = np.random.default_rng(4).permutation(len(uv))
    found = identify_board(uv[perm])
    for k, i in enumerate(IDS):
        np.testing.assert_allclose(found[i], uv[k])


def test_wrong_blob_sets_are_refused(net):
    uv = station_led_uv(net, 5)
    assert identify_board(uv[:-2]) is None          # the cue and a corner LED missing
    extra = np.vstack([uv, uv.mean(axis=0) + [0.5, 0.5]])
    assert identify_board(extra) is None            # a spurious blob
    # without the cue the labelling is ambiguous: swapping in a symmetric extra point
    mirror = uv.copy()
    mirror[-1] = uv[0] + (uv[0] - uv[6])  # beyond the top-left corner, on the diagonal
    assert identify_board(mirror) is None


def test_a_board_short_of_a_few_leds_or_an_edge_line_is_labelled_and_never_mislabelled(net):
    rng = np.random.default_rng(12)
    corners = {"0", "4", "20", "24"}
    inner = [k for k, i in enumerate(BOARD.ids) if i not in corners]
    labelled = 0
    for s in range(net.observations.num_stations):
        uv = station_led_uv(net, s)
        # LEDs cut by the border or too dim: up to 5 of the 25 left out, the corners kept
        drop = rng.choice(inner, size=int(rng.integers(1, 6)), replace=False)
        keep = np.setdiff1d(np.arange(len(IDS)), drop)
        found = identify_board(uv[keep][rng.permutation(len(keep))])
        assert found is not None, s
        assert set(found) == {IDS[k] for k in keep}
        for k in keep:
            np.testing.assert_allclose(found[IDS[k]], uv[k])
        labelled += 1
        # an edge column or row cut off by the border: the rest is labelled
        for gone in ([4, 9, 14, 19, 24], [0, 1, 2, 3, 4], [0, 5, 10, 15, 20], [20, 21, 22, 23, 24]):
            rest = np.setdiff1d(np.arange(len(IDS)), gone)
            got = identify_board(uv[rest][rng.permutation(len(rest))])
            assert got is not None and set(got) == {IDS[k] for k in rest}, (s, gone)
            assert all(np.allclose(got[IDS[k]], uv[k]) for k in rest), (s, gone)
        # a corner lost, or a row and a column: refused or labelled right, never labelled wrong
        for gone in ([0], [20, 21], [0, 1, 2, 3, 4, 5, 10, 15, 20]):
            rest = np.setdiff1d(np.arange(len(IDS)), gone)
            got = identify_board(uv[rest])
            assert got is None or all(np.allclose(got[IDS[k]], uv[k]) for k in rest if IDS[k] in got), (s, gone)
        # the whole board required: a board short of an LED is refused
        assert identify_board(uv[keep], params=TargetParams(min_board_leds=25)) is None
    assert labelled == net.observations.num_stations


def test_averaging_station_frames_reduces_centroid_noise(net):
    rng = np.random.default_rng(2)
    uv = station_led_uv(net, 0)
    size = net.observations.image_size
    single, mean = [], []
    for _ in range(6):
        frames = np.stack([draw_led_image(uv, size, rng, noise=40.0) for _ in range(9)])
        f1 = extract_station(frames[0])
        f9 = extract_station(frames)
        single.append(np.array([f1[i] for i in IDS]) - uv)
        mean.append(np.array([f9[i] for i in IDS]) - uv)
    r1, r9 = np.sqrt(np.mean(np.square(single))), np.sqrt(np.mean(np.square(mean)))
    assert r9 < 0.5 * r1  # sqrt(9) = 3 in theory; allow for centroid bias


def test_adaptive_threshold_copes_with_uneven_background(net):
    rng = np.random.default_rng(3)
    uv = station_led_uv(net, 7)
    img = draw_led_image(uv, net.observations.image_size, rng, noise=5.0, gradient=600.0)
    assert extract_station(img, params=TargetParams(threshold="adaptive")) is not None
    blobs = detect_blobs(img, TargetParams(threshold="global"))
    assert len(blobs.centroid_px) != len(uv)  # the ramp's bright half floods a global threshold


def test_shape_and_border_checks():
    rng = np.random.default_rng(5)
    img = draw_led_image([[40.0, 30.0]], (80, 60), rng, noise=2.0)
    img[10, 20:30] += 3000.0       # a streak: elongated
    img[50:53, 0:2] += 3000.0      # touching the border
    blobs = detect_blobs(img)
    assert len(blobs.centroid_px) == 1
    np.testing.assert_allclose(blobs.centroid_px[0], [40.0, 30.0], atol=0.05)


def test_a_saturated_spot_blooming_along_its_column_is_found_at_its_centre():
    # a sharp LED 8 full wells bright, its excess spilled only along the column (a CCD's transfer
    # direction): a streak of some 8 pixels, symmetric about the spot, so its centroid is the spot's
    from simbench.optics import bloom, point_source_image

    rng = np.random.default_rng(8)
    full_well = 1.0e4
    for uv in ([30.3, 25.6], [31.8, 24.1]):
        charge = point_source_image(np.array([uv]), 8.0 * full_well, 64, 48, 0.5, 0.2, 0.5)
        img = bloom(charge, full_well, column_fraction=1.0) + 500.0
        # the ADC's range ends just below a full pixel (as the presets' 65535 DN): a full pixel reads the clip
        img = np.minimum(img + rng.normal(0.0, 3.0, img.shape), full_well + 480.0)
        assert np.count_nonzero(img >= img.max()) >= 4          # a streak of clipped pixels
        blobs = detect_blobs(img)
        assert len(blobs.centroid_px) == 1
        np.testing.assert_allclose(blobs.centroid_px[0], uv, atol=0.3)
        # the same streak below the clip (noisy, not flat) is a scene edge's residual and refused
        streak = img.copy()
        streak[img >= img.max()] -= rng.uniform(0.0, 200.0, np.count_nonzero(img >= img.max()))
        assert len(detect_blobs(streak).centroid_px) == 0


def test_no_leds_gives_no_blobs():
    img = draw_led_image(np.zeros((0, 2)), (160, 124), np.random.default_rng(6), noise=5.0)
    assert len(detect_blobs(img).centroid_px) <= 1
    assert extract_station(img) is None


def test_faint_stray_spots_are_ignored(net):
    rng = np.random.default_rng(8)
    uv = station_led_uv(net, 9)
    img = draw_led_image(uv, net.observations.image_size, rng, noise=5.0)
    stray = draw_led_image([[10.0, 100.0], [150.0, 8.0]], net.observations.image_size, rng, noise=0.0,
                           background=0.0, peak=300.0)
    found = extract_station(img + stray)
    assert found is not None
    np.testing.assert_allclose(np.array([found[i] for i in IDS]), uv, atol=0.1)


def _blurred_station(uv, size, rng, peaks, strays=(), stray_peak=0.0, sigma_px=2.0):
    img = draw_led_image(np.zeros((0, 2)), size, rng, noise=5.0)
    for p, q in zip(uv, peaks):
        img += draw_led_image([p], size, rng, sigma_px=sigma_px, peak=q, background=0.0, noise=0.0)
    for p in strays:
        img += draw_led_image([p], size, rng, sigma_px=sigma_px, peak=stray_peak, background=0.0, noise=0.0)
    return img


def test_blurred_leds_dimmer_than_strays_off_the_board_are_found(net):
    """A blurred board seen obliquely (sigma 2 px, the far side ten times dimmer than the near one) with two
    spots of the LEDs' size off the board that are brighter than its dimmest LEDs (reflections): the
    brightest K are not the board, the board is still found and labelled."""
    uv = station_led_uv(net, 0)
    size = net.observations.image_size
    peaks = 3000.0 * 10.0 ** (-(uv[:, 0] - uv[:, 0].min()) / np.ptp(uv[:, 0]))
    strays = [[146.0, 40.0], [148.0, 90.0]]
    img = _blurred_station(uv, size, np.random.default_rng(21), peaks, strays, stray_peak=2.0 * peaks.min())
    blobs = detect_blobs(img, TargetParams(refine=False))
    top = np.argsort(blobs.peak)[::-1][:len(uv)]
    assert identify_board(blobs.centroid_px[top]) is None  # the brightest K hold the strays
    found = extract_station(img, params=TargetParams(refine=False))
    assert found is not None
    np.testing.assert_allclose(np.array([found[i] for i in IDS]), uv, atol=0.2)


def test_a_stray_does_not_stand_in_for_a_cue_cut_off_by_the_border(net):
    """The cue is lost (cut by the image border) and a stray lies 0.25 pitch from where the cue would be
    with the grid turned by 180 degrees: a labelling would be wrong, so the station is refused."""
    import cv2

    uv = station_led_uv(net, 0)
    gc = BOARD.points_m[:, :2] / BOARD.pitch_m
    cue = np.asarray(BOARD.cue_point_m)[:2] / BOARD.pitch_m
    grid_uv = np.array([uv[IDS.index(i)] for i in BOARD.ids])
    H, _ = cv2.findHomography(gc, grid_uv, 0)
    turned = -cue + [0.25, 0.0]  # the board's centre is the origin of gc: a half turn negates
    stray = cv2.perspectiveTransform(turned.reshape(1, 1, 2), H).reshape(1, 2)
    pts = np.vstack([grid_uv, stray])
    assert identify_board(pts) is None
    assert identify_board_among(pts) is None
    # with the true cue among them, it is found whatever the stray
    found = identify_board_among(np.vstack([uv, stray]))
    assert found is not None
    np.testing.assert_allclose(np.array([found[i] for i in IDS]), uv)


def test_the_spot_model_is_the_one_whose_centres_fit_the_planar_board(net):
    """Ideal Gaussian spots (sigma 1.2 px): the rule, which sees no truth, picks the Gaussian window, and the
    Gaussian window's centres are indeed the nearer to the true projections (the plain centroid is pulled by
    the tails of close spots)."""
    rng = np.random.default_rng(5)
    stations, truth = [], []
    for s in range(0, 35, 3):
        uv = station_led_uv(net, s)
        img = draw_led_image(uv, net.observations.image_size, rng, noise=5.0, sigma_px=1.2)
        spots = find_station(img, BOARD)
        assert spots is not None
        stations.append((img, spots))
        truth.append(np.array([uv[IDS.index(t)] for t in BOARD.ids]))
    err = {}
    for m in ("centroid", "gaussian"):
        e = np.concatenate([np.array([refine_station(img, sp, m)[t] for t in BOARD.ids]) - tr
                            for (img, sp), tr in zip(stations, truth)])
        err[m] = float(np.sqrt(np.mean(np.sum(e ** 2, axis=1))))
    assert choose_spot_model_by_fit(stations, BOARD) == "gaussian"
    assert err["gaussian"] < 0.5 * err["centroid"]


def test_station_of_frames_reads_the_acquisition_metadata_never_the_truth(tmp_path):
    """Stations from frames_per_station, else /meta/station, else one a frame; /truth/station is ignored."""
    from rimproc.calib.targets import station_of_frames
    from rimproc.io import RecordingWriter, open_recording
    from rimproc.model import SensorInfo

    sensor = SensorInfo("SR2", 8, 6, 20e6, 2e-3, 10.0, None)

    def write(name, attrs, frames):
        path = tmp_path / name
        with RecordingWriter(path, sensor, attrs=attrs) as w:
            w.append(np.arange(6) * 0.1, {"distance": np.ones((6, 6, 8), np.float32), **frames})
        return path

    meta = {"meta/station": np.array([0, 0, 1, 1, 2, 2], np.int32)}
    truth = {"truth/station": np.array([5, 5, 5, 6, 6, 6], np.int32)}
    cases = [(write("fps.h5", {"frames_per_station": 3}, meta), [0, 0, 0, 1, 1, 1]),
             (write("meta.h5", {}, {**meta, **truth}), [0, 0, 1, 1, 2, 2]),
             (write("truth.h5", {}, truth), [0, 1, 2, 3, 4, 5])]
    for path, expected in cases:
        with open_recording(path) as rec:
            assert list(station_of_frames(rec)) == expected, path.name
