"""PNG / TIFF sequences and NumPy files imported back through the CLI."""

from __future__ import annotations

import numpy as np
from PIL import Image

from rimproc.cli import main
from rimproc.io import open_recording
from tests.support.import_scene import W, H, make_scene


def _png16(path, arr: np.ndarray) -> None:
    """Write a 16-bit grey PNG with Pillow (a different library from the importer's OpenCV)."""
    Image.fromarray(arr.astype(np.uint16)).save(path)


def _refused(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    return err


def test_tum_png_sequence_with_timestamps_and_zdepth(tmp_path):
    sc = make_scene(frames=12)
    folder = tmp_path / "depth"
    folder.mkdir()
    counts = np.round(np.nan_to_num(sc.zdepth_m) * 5000).astype(np.uint16)    # TUM: 5000 counts per metre
    lines = ["# depth maps", "# timestamp filename"]
    for k in range(len(sc.time_s)):
        name = f"{sc.time_s[k]:.6f}.png"
        _png16(folder / name, counts[k])
        lines.append(f"{sc.time_s[k]:.6f} depth/{name}")
    (tmp_path / "depth.txt").write_text("\n".join(lines) + "\n")
    i = sc.intr
    d = sc.dist
    out = tmp_path / "rec.h5"
    assert main(["import", "images", str(folder), "-o", str(out), "--scale", "tum", "--z-depth", "--modulation-hz", "30e6",
                 "--timestamps", str(tmp_path / "depth.txt"), f"--intrinsics={i.fx},{i.fy},{i.cx},{i.cy}",
                 f"--distortion={d.k1},{d.k2},{d.p1},{d.p2},{d.k3}", "--quiet"]) == 0
    with open_recording(out) as rec:
        assert rec.attrs["source"] == "import:images" and rec.raw is None
        np.testing.assert_allclose(rec.time_s, np.round(sc.time_s, 6), rtol=0, atol=1e-6)
        want = np.where(counts > 0, counts / 5000.0 / sc.ray_z, np.nan)
        np.testing.assert_allclose(rec.distance[:], want, rtol=3e-6, equal_nan=True)
        # within half a quantisation step (0.1 mm of z) of the ray-cast truth, plus float32 rounding
        assert np.nanmax(np.abs(rec.distance[:] - sc.distance_m) * sc.ray_z) <= 0.1e-3 + 1e-6
        assert rec.sensor.intrinsics == sc.intr
        assert rec.sensor.modulation_hz == 30e6


def test_radial_png_with_amplitude_natural_order(tmp_path):
    sc = make_scene(frames=11)
    mm = np.round(np.nan_to_num(sc.distance_m) * 1000).astype(np.uint16)
    for k in range(11):                       # names 0..10 so that lexical order would be wrong
        _png16(tmp_path / f"dist_{k}.png", mm[k])
        _png16(tmp_path / f"amp_{k}.png", sc.amplitude[k])
    out = tmp_path / "out" / "rec.h5"
    assert main(["import", "images", str(tmp_path), "-o", str(out), "--distance-glob", "dist_*.png",
                 "--amplitude-glob", "amp_*.png", "--frame-rate", "25", "--quiet"]) == 0
    with open_recording(out) as rec:
        np.testing.assert_allclose(rec.distance[:], np.where(mm > 0, mm / 1000.0, np.nan), rtol=1e-7, equal_nan=True)
        np.testing.assert_array_equal(rec.amplitude[:], sc.amplitude.astype(np.float32))
        np.testing.assert_allclose(rec.time_s, np.arange(11) / 25.0)
        assert rec.sensor.frame_rate_hz == 25.0


def test_float_tiff_metres(tmp_path):
    import cv2
    sc = make_scene(frames=3)
    for k in range(3):
        assert cv2.imwrite(str(tmp_path / f"f{k}.tiff"), sc.distance_m[k].astype(np.float32))
    out = tmp_path / "rec.h5"
    assert main(["import", "images", str(tmp_path), "-o", str(out), "--distance-glob", "*.tiff", "--quiet"]) == 0
    with open_recording(out) as rec:
        np.testing.assert_array_equal(rec.distance[:], sc.distance_m.astype(np.float32))


def test_bad_image_folders(tmp_path, capsys):
    sc = make_scene(frames=4)
    mm = np.round(np.nan_to_num(sc.distance_m) * 1000).astype(np.uint16)
    out = str(tmp_path / "x.h5")
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    for k in range(4):
        _png16(mixed / f"{k}.png", mm[k] if k != 2 else mm[k][:, :-3])
    assert "mixed sizes" in _refused(capsys, ["import", "images", str(mixed), "-o", out])
    assert "2.png" in _refused(capsys, ["import", "images", str(mixed), "-o", out])
    rgb = tmp_path / "rgb"
    rgb.mkdir()
    Image.fromarray(np.zeros((H, W, 3), np.uint8)).save(rgb / "0.png")
    assert "channels" in _refused(capsys, ["import", "images", str(rgb), "-o", out])
    grey8 = tmp_path / "grey8"
    grey8.mkdir()
    Image.fromarray(np.full((H, W), 9, np.uint8)).save(grey8 / "0.png")
    assert "8-bit image" in _refused(capsys, ["import", "images", str(grey8), "-o", out])
    assert "no images match" in _refused(capsys, ["import", "images", str(tmp_path / "rgb"), "-o", out,
                                                  "--distance-glob", "*.tif"])
    ts = tmp_path / "t.txt"
    ts.write_text("0.0\n0.1\n0.1\n0.3\n")
    ok = tmp_path / "ok"
    ok.mkdir()
    for k in range(4):
        _png16(ok / f"{k}.png", mm[k])
    assert "non-monotonic" in _refused(capsys, ["import", "images", str(ok), "-o", out, "--timestamps", str(ts)])
    ts.write_text("0.0\n0.1\n")
    assert "2 timestamps for 4 images" in _refused(capsys, ["import", "images", str(ok), "-o", out,
                                                            "--timestamps", str(ts)])
    assert "--z-depth needs the intrinsics" in _refused(capsys, ["import", "images", str(ok), "-o", out, "--z-depth"])
    assert "--scale" in _refused(capsys, ["import", "images", str(ok), "-o", out, "--scale", "abc"])
    (ok / "3.png").write_bytes((ok / "3.png").read_bytes()[:40])
    assert "3.png" in _refused(capsys, ["import", "images", str(ok), "-o", out])


def test_npz_taps_and_distance(tmp_path):
    rng = np.random.default_rng(3)
    taps = rng.integers(0, 4000, size=(5, 4, H, W), dtype=np.uint16)
    t = 0.5 + np.arange(5) * 0.04
    f = tmp_path / "taps.npz"
    np.savez(f, taps=taps, time_s=t, modulation_hz=20e6, sensor="SR3000", fx=40.0, fy=41.0, cx=23.3, cy=17.6,
             k1=-0.2)
    out = tmp_path / "taps.h5"
    assert main(["import", "npz", str(f), "-o", str(out), "--quiet"]) == 0
    with open_recording(out) as rec:
        np.testing.assert_array_equal(rec.raw[:], taps)
        np.testing.assert_array_equal(rec.time_s, t)
        assert rec.sensor.modulation_hz == 20e6 and rec.attrs["sensor"] == "SR3000"
        assert rec.sensor.intrinsics.fx == 40.0 and rec.sensor.distortion.k1 == -0.2
        assert rec.attrs["source"] == "import:npz"
    sc = make_scene(frames=4)
    g = tmp_path / "dist.npy"
    np.save(g, np.nan_to_num(sc.distance_m).astype(np.float32))
    out2 = tmp_path / "dist.h5"
    assert main(["import", "npz", str(g), "-o", str(out2), "--frame-rate", "10", "--quiet"]) == 0
    with open_recording(out2) as rec:
        np.testing.assert_array_equal(rec.distance[:], sc.distance_m.astype(np.float32))  # zeros became NaN
        assert rec.raw is None
        # what the source gives: no return = invalid, bits named in the dataset's attributes
        assert rec.flag_bits()["invalid"] == 16
        np.testing.assert_array_equal(rec.flags[:] == 16, np.isnan(sc.distance_m))
        assert np.isnan(sc.distance_m).any() and not np.any(rec.flags[:] & ~np.uint8(16))


def test_bad_npz(tmp_path, capsys):
    out = str(tmp_path / "x.h5")
    f = tmp_path / "a.npz"
    np.savez(f, taps=np.zeros((2, 3, 4, 5), np.uint16), modulation_hz=20e6, frame_rate_hz=10.0)
    assert "[T, 4, H, W]" in _refused(capsys, ["import", "npz", str(f), "-o", out])
    np.savez(f, taps=np.zeros((2, 4, 4, 5), np.uint16), frame_rate_hz=10.0)
    assert "modulation frequency" in _refused(capsys, ["import", "npz", str(f), "-o", out])
    np.savez(f, distance=np.ones((3, 4, 5)), time_s=[0.0, 0.2, 0.1])
    assert "non-monotonic" in _refused(capsys, ["import", "npz", str(f), "-o", out])
    np.savez(f, distance=np.ones((3, 4, 5)), taps=np.zeros((3, 4, 4, 5), np.uint16))
    assert "exactly one" in _refused(capsys, ["import", "npz", str(f), "-o", out])
    np.savez(f, distance=np.ones((3, 4, 5)), amplitude=np.ones((3, 4, 6)), frame_rate_hz=5.0)
    assert "amplitude has shape" in _refused(capsys, ["import", "npz", str(f), "-o", out])
    np.savez(f, distance=np.full((2, 4, 5), 1500, np.uint16), frame_rate_hz=5.0)
    assert "give --scale" in _refused(capsys, ["import", "npz", str(f), "-o", out])
    assert main(["import", "npz", str(f), "-o", out, "--scale", "1/1000", "--quiet"]) == 0
    with open_recording(out) as rec:
        np.testing.assert_allclose(rec.distance[:], 1.5, rtol=1e-7)
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])
    assert "truncated or corrupt" in _refused(capsys, ["import", "npz", str(f), "-o", out])


def test_zdepth_npz_with_calibration_file(tmp_path):
    from rimproc.calibration import write_calibration_sections
    sc = make_scene(frames=3)
    cal = tmp_path / "cal.yaml"
    write_calibration_sections(cal, {"intrinsics": sc.intr.as_dict(),
                                     "distortion": {k: v for k, v in sc.dist.as_dict().items()
                                                    if k in ("k1", "k2", "p1", "p2", "k3")}})
    f = tmp_path / "z.npz"
    np.savez(f, distance=sc.zdepth_m, time_s=sc.time_s)
    out = tmp_path / "z.h5"
    assert main(["import", "npz", str(f), "-o", str(out), "--z-depth", "--calibration", str(cal), "--quiet"]) == 0
    with open_recording(out) as rec:
        np.testing.assert_allclose(rec.distance[:], sc.distance_m, rtol=2e-6, equal_nan=True)


def test_scale_forms():
    from rimproc.errors import InputError
    from rimproc.importers.common import parse_scale
    assert parse_scale("1/5000") == parse_scale("tum") == parse_scale("0.0002") == 0.0002
    for bad in ("0", "-1/10", "1/0", "mm"):
        try:
            parse_scale(bad)
        except InputError as exc:
            assert "--scale" in str(exc)
        else:
            raise AssertionError(f"{bad!r} accepted")
