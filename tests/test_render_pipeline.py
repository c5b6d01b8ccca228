"""End to end: scene file -> `simbench render` -> a valid recording with the truth of the design;
same scene and seed -> identical bytes; `simbench preview` draws PNG and GIF."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rimproc.io import open_recording
from simbench.cli import main as simbench_main
from simbench.scene import load_scene


SCENES = Path(__file__).resolve().parents[1] / "scenes"
ALL = sorted(p.stem for p in SCENES.glob("*.yaml") if not p.stem.startswith("suite"))
CREATED = "2026-01-01T00:00:00+00:00"


def _render(tmp_path, name, *extra, out="rec.h5"):
    out = tmp_path / out
    rc = simbench_main(["render", str(SCENES / f"{name}.yaml"), "-o", str(out), "--quiet", *extra])
    assert rc == 0
    return out


@pytest.mark.parametrize("name", ALL)
def test_every_scene_renders(tmp_path, name):
    out = _render(tmp_path, name, "--frames", "1")
    scene = load_scene(SCENES / f"{name}.yaml")
    with open_recording(out) as rec:
        per = scene.ledfield.stations.frames_per_station if scene.kind == "ledfield" else 1
        assert rec.num_frames == per
        assert rec.attrs["scene_kind"] == scene.kind and rec.attrs["scene"] == name
        t = rec.truth
        for ds in ("range_m", "instance", "reflectance", "camera_pose", "time_since_power_on_s"):
            assert ds in t, ds
        assert rec.raw.shape == (per, 4, rec.height, rec.width) and rec.raw.dtype == np.uint16
        assert t["instance"].dtype == np.uint16 and t["range_m"].dtype == np.float32
        assert "sensor" in t and len(t["sensor"].attrs) > 0
        if scene.kind in ("trackline", "wall", "warmup"):
            ref = rec.read("truth/reference_distance_m")
            pose = rec.read("truth/camera_pose")[0]
            r = rec.read("truth/range_m", 0)
            # the central pixel sees the plate at about its perpendicular distance
            assert abs(r[rec.height // 2, rec.width // 2] - ref[0]) < 0.01 * ref[0]
            assert np.allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3))
        if scene.kind == "people":
            ids = rec.read("truth/people/ids")
            assert list(ids) == [p.id for p in scene.people]
            assert rec.read("truth/people/box_px").shape == (1, len(ids), 4)
        if scene.kind == "ledfield":
            assert rec.attrs["frames_per_station"] == per
            assert rec.read("truth/targets/visible").all()
            assert list(rec.read("truth/station")) == [0] * per


@pytest.fixture(scope="module")
def cross_rec(tmp_path_factory):
    """Two frames of the crossing scene with a fixed `created` (shared by several tests)."""
    return _render(tmp_path_factory.mktemp("cross"), "walk_cross", "--frames", "2", "--created", CREATED,
                   out="a.h5")


def test_same_scene_and_seed_give_identical_bytes(tmp_path, cross_rec):
    a = cross_rec
    b = _render(tmp_path, "walk_cross", "--frames", "2", "--created", CREATED, out="b.h5")
    assert a.read_bytes() == b.read_bytes()
    c = _render(tmp_path, "walk_cross", "--frames", "2", "--created", CREATED, "--seed", "5", out="c.h5")
    with open_recording(a) as ra, open_recording(c) as rc:
        assert rc.attrs["seed"] == 5
        np.testing.assert_array_equal(ra.read("truth/range_m"), rc.read("truth/range_m"))


def test_frames_limit_stations_of_the_led_field(tmp_path):
    out = _render(tmp_path, "ledfield_sr2", "--frames", "2")
    with open_recording(out) as rec:
        per = rec.attrs["frames_per_station"]
        assert rec.num_frames == 2 * per
        assert list(rec.read("truth/station")) == [0] * per + [1] * per
        assert rec.read("truth/targets/center_px").shape == (2 * per, 26, 2)


def test_led_pixels_stand_out_in_intensity(tmp_path):
    from rimproc.decode import DecodeParams, decode

    out = _render(tmp_path, "ledfield_sr2", "--frames", "1")
    with open_recording(out) as rec:
        dec = decode(rec.read("raw", 0), DecodeParams(modulation_hz=rec.sensor.modulation_hz))
        c = np.round(rec.read("truth/targets/center_px", 0)).astype(int)
        board = rec.read("truth/instance", 0) == 200
        led = dec.offset[c[:, 1], c[:, 0]]
        plate = np.median(dec.offset[board])
        assert np.all(led > plate * 1.5)


def test_preview_png_and_gif(tmp_path, cross_rec):
    from PIL import Image

    for suffix in ("png", "gif"):
        out = tmp_path / f"p.{suffix}"
        assert simbench_main(["preview", str(cross_rec), "-o", str(out)]) == 0
        with Image.open(out) as im:
            assert im.size[0] > 400
            if suffix == "gif":
                assert im.n_frames == 2


def test_preview_rejects_other_suffix(tmp_path, capsys):
    rec = _render(tmp_path, "wall_sr2", "--frames", "1")
    assert simbench_main(["preview", str(rec), "-o", str(tmp_path / "p.jpg")]) == 2
    assert "p.jpg" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["wall_sr3000", "wall_sr2"])
def test_wall_with_effects_off_decodes_to_true_range(tmp_path, name):
    """Preset intrinsics and distortion: truth = closed form (OpenCV rays), and with every
    effect off the decoded distance equals it up to the taps' 1 DN rounding."""
    import cv2
    import yaml

    from rimproc.decode import DecodeParams, decode

    data = yaml.safe_load((SCENES / f"{name}.yaml").read_text())
    data["sensor"]["effects"] = False
    data["frames"] = 1
    scene_file = tmp_path / "wall.yaml"
    scene_file.write_text(yaml.safe_dump(data))
    out = tmp_path / "wall.h5"
    assert simbench_main(["render", str(scene_file), "-o", str(out), "--quiet"]) == 0
    with open_recording(out) as rec:
        sens = rec.truth["sensor"].attrs
        K = np.array([[sens["fx"], sens.get("skew", 0.0), sens["cx"]], [0, sens["fy"], sens["cy"]], [0, 0, 1]])
        dist = np.array([sens[k] for k in ("k1", "k2", "p1", "p2", "k3")])
        v, u = np.mgrid[0:rec.height, 0:rec.width].astype(float)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
        xy = cv2.undistortPoints(np.stack([u.ravel(), v.ravel()], 1)[:, None], K, dist, None, None, None,
                                 crit)[:, 0]
        closed = data["wall"]["distance_m"] * np.sqrt(1.0 + (xy ** 2).sum(1)).reshape(rec.height, rec.width)
        truth = rec.read("truth/range_m", 0)
        np.testing.assert_allclose(truth, closed, atol=1e-4, rtol=0)
        dec = decode(rec.read("raw", 0), DecodeParams(modulation_hz=rec.sensor.modulation_hz))
        # rounding each tap to 1 DN moves I = c0 - c2 and Q = c3 - c1 by <= 1 DN each
        bound_m = DecodeParams(rec.sensor.modulation_hz).distance_per_rad_m * np.sqrt(2.0) / (2.0 * dec.amplitude)
        err = np.abs(dec.distance_m - truth)
        assert np.all(dec.valid) and np.all(err <= bound_m * 1.01 + 1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("name", ALL)
def test_every_scene_renders_in_full(tmp_path, name):
    out = _render(tmp_path, name)
    with open_recording(out) as rec:
        assert rec.num_frames == load_scene(SCENES / f"{name}.yaml").num_frames()
        assert np.all(np.diff(rec.time_s) > 0)


def test_source_date_epoch_fixes_created(tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1767225600")
    a = _render(tmp_path, "wall_sr2", "--frames", "1", out="a.h5")
    b = _render(tmp_path, "wall_sr2", "--frames", "1", out="b.h5")
    assert a.read_bytes() == b.read_bytes()
    with open_recording(a) as rec:
        assert rec.attrs["created"] == "2026-01-01T00:00:00+00:00"
