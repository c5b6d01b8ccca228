"""ChArUco boards in images (rimproc.calib.targets.charuco), on images of OpenCV's own board.

The board image is OpenCV's (``CharucoBoard.generateImage``), warped into a 640 x 480 camera
of known intrinsics from 12 known poses (two of them showing only part of the board), blurred
as by a lens (Gaussian, 0.7 px) and given noise (2 grey levels, seeded). The corners' truth
is the board's corners projected by the same homographies. Each view is rendered 5 times finer
and averaged down, as a pixel integrates its area.
"""

from __future__ import annotations

import numpy as np
import pytest

from rimproc.cli import main
from rimproc.errors import InputError
from rimproc.stages.geometry import GeometryOptions, calibrate_geometry

cv2 = pytest.importorskip("cv2")

SPEC = "charuco:8x6:0.04:0.03:DICT_6X6_250"
K = np.array([[600.0, 0.0, 322.0], [0.0, 598.0, 237.0], [0.0, 0.0, 1.0]])
SIZE = (640, 480)
PX_PER_M = 5000.0  # the board image: 0.2 mm a pixel
SUPER = 5


def _rotation(rx, ry, rz):
    return cv2.Rodrigues(np.array([rx, ry, rz], float))[0]


def _poses():
    """(R, t) board -> camera: tilts up to 0.5 rad, 0.45-0.75 m; the last two run off the image."""
    rng = np.random.default_rng(7)
    out = []
    for k in range(12):
        R = _rotation(*rng.uniform(-0.5, 0.5, 2), rng.uniform(-0.3, 0.3))  # board x, y along the image's
        centre = np.array([0.16, 0.12, 0.0])  # the board's centre in its own frame
        shift = [0.22, -0.05] if k == 10 else [-0.2, 0.04] if k == 11 else rng.uniform(-0.06, 0.06, 2)
        t = np.array([*shift, rng.uniform(0.45, 0.75)]) - R @ centre
        out.append((R, t))
    return out


def _homography(R, t):
    """Board metres (x, y, 1) -> camera pixels."""
    return K @ np.column_stack([R[:, 0], R[:, 1], t])


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    from rimproc.calib.targets.charuco import CharucoBoard

    board = CharucoBoard.parse(SPEC)
    art = board.opencv().generateImage((int(8 * 0.04 * PX_PER_M), int(6 * 0.04 * PX_PER_M)))
    # board-image pixel centres sit at (u + 0.5) / PX_PER_M metres
    to_m = np.array([[1 / PX_PER_M, 0, 0.5 / PX_PER_M], [0, 1 / PX_PER_M, 0.5 / PX_PER_M], [0, 0, 1]])
    rng = np.random.default_rng(11)
    folder = tmp_path_factory.mktemp("charuco")
    truth = {}
    for k, (R, t) in enumerate(_poses()):
        H = _homography(R, t)
        # rendered 5x finer and averaged down (pixel area integration; no aliasing of the square edges)
        fine = np.array([[SUPER, 0, (SUPER - 1) / 2], [0, SUPER, (SUPER - 1) / 2], [0, 0, 1]])
        img = cv2.warpPerspective(art, fine @ H @ to_m, (SIZE[0] * SUPER, SIZE[1] * SUPER), flags=cv2.INTER_LINEAR,
                                  borderValue=128)
        img = cv2.resize(img, SIZE, interpolation=cv2.INTER_AREA)
        img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), 0.7)
        img = np.clip(img + rng.normal(0, 2.0, img.shape), 0, 255).astype(np.uint8)
        name = f"view{k:02d}.png"
        cv2.imwrite(str(folder / name), img)
        p = board.points_m
        uvw = np.column_stack([p[:, 0], p[:, 1], np.ones(len(p))]) @ H.T
        truth[name] = uvw[:, :2] / uvw[:, 2:]
    return folder, truth


def test_corners_are_found_at_their_true_projections(views):
    from rimproc.calib.targets.charuco import CharucoBoard, observations_from_charuco_images

    folder, truth = views
    obs, skipped = observations_from_charuco_images(str(folder / "*.png"), CharucoBoard.parse(SPEC))
    assert not skipped and obs.num_stations == 12
    err, counts = [], []
    for i, name in enumerate(obs.station_names):
        ti, uv = obs.station(i)
        err.append(uv - truth[name][ti])
        counts.append(len(ti))
    rms = float(np.sqrt(np.mean(np.concatenate(err) ** 2)))
    assert rms < 0.08, rms  # 0.035 measured
    assert min(counts[:10]) == 35 and max(counts[10:]) < 35  # the two partial views give part of the board


def test_calibration_recovers_the_camera_and_agrees_with_opencv(views, tmp_path):
    folder, _ = views
    res = calibrate_geometry(images=str(folder / "*.png"), options=GeometryOptions(board=SPEC))
    sol, obs = res.solution, res.observations
    truth = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]}
    for n, v in truth.items():
        assert abs(sol.params[n] - v) <= 3 * sol.std[n], (n, sol.params[n], v, sol.std[n])
    obj = [obs.object_points_m[obs.station(i)[0]].astype(np.float32) for i in range(obs.num_stations)]
    img = [obs.station(i)[1].astype(np.float32) for i in range(obs.num_stations)]
    rms, Kcv, _, _, _, std, _, _ = cv2.calibrateCameraExtended(obj, img, SIZE, None, None)
    std = np.asarray(std).ravel()
    for k, n in enumerate(("fx", "fy", "cx", "cy")):
        est = (Kcv[0, 0], Kcv[1, 1], Kcv[0, 2], Kcv[1, 2])[k]
        assert abs(sol.params[n] - est) <= 0.2 * std[k], (n, sol.params[n], est, std[k])
    out = tmp_path / "cal.yaml"
    assert main(["calibrate", "geometry", "--images", str(folder / "*.png"), "--board", SPEC, "-o", str(out),
                 "--quiet"]) == 0


@pytest.mark.parametrize("spec, problem", [("charuco:8x6:0.04:0.05:DICT_6X6_250", "marker side"),
                                           ("charuco:8x6:0.04:0.03:DICT_NOPE", "no dictionary"),
                                           ("charuco:8x6:0.04", "expected charuco")])
def test_bad_board_specs_are_refused(spec, problem):
    from rimproc.calib.targets.charuco import CharucoBoard

    with pytest.raises(InputError, match=problem):
        CharucoBoard.parse(spec)
