"""Materials: skin's range bias, dark hair, the retro-reflective lobe saturating (flags), body parts."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from scipy.ndimage import binary_erosion

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def test_retro_lobe_is_the_peak_gain_at_normal_incidence_and_fades_with_angle():
    from simbench.materials import MATERIALS, effective_reflectance

    tape = MATERIALS["retroreflector"]
    cos = np.cos([0.0, tape.retro_width_rad, 1.2])
    eff = effective_reflectance(tape, cos) * cos             # what the sensor gets: rho_eff cos
    np.testing.assert_allclose(eff[0], tape.reflectance + tape.retro_gain)
    np.testing.assert_allclose(eff[1], tape.reflectance * cos[1] + tape.retro_gain * np.exp(-1.0))
    assert eff[2] < 0.2 * tape.retro_gain * np.exp(-1.0)
    np.testing.assert_allclose(effective_reflectance(MATERIALS["skin"], cos), MATERIALS["skin"].reflectance)


def _decoded(scene, tmp_path, frames=1):
    from rimproc.stages.decode import decode_recording
    from simbench.render import render_scene

    rec = render_scene(scene, tmp_path / "r.h5", frames=frames, created="1970-01-01T00:00:00+00:00")
    return decode_recording(rec, tmp_path / "d.h5")


def test_skin_reads_long_by_its_bias_and_a_grey_plate_beside_it_does_not(tmp_path):
    import h5py

    from simbench.scene import PlaneSpec, load_scene

    wall = load_scene(SCENES / "wall_sr3000.yaml")
    plates = (PlaneSpec("plane", 5, (-0.3, 1.6, 1.2), (0.0, -1.0, 0.0), (0.4, 0.4), material="skin"),
              PlaneSpec("plane", 6, (0.3, 1.6, 1.2), (0.0, -1.0, 0.0), (0.4, 0.4), reflectance=0.5))
    scene = dataclasses.replace(wall, objects=plates, sensor=dataclasses.replace(wall.sensor, effects=False))
    with h5py.File(_decoded(scene, tmp_path), "r") as f:
        err = f["distance"][0] - f["truth/range_m"][0]
        inst, bias = f["truth/instance"][0], f["truth/material_bias_m"][0]
    skin, grey = binary_erosion(inst == 5, iterations=2), binary_erosion(inst == 6, iterations=2)
    assert skin.sum() > 200 and grey.sum() > 200
    np.testing.assert_array_equal(bias[inst == 5], np.float32(0.010))
    assert not bias[inst != 5].any()
    # ideal sensor: whole-DN taps only (a few 0.1 mm at this signal)
    assert abs(np.median(err[skin]) - 0.010) < 5e-4 and abs(np.median(err[grey])) < 5e-4


def test_retroreflective_stripes_saturate_and_exactly_the_saturated_taps_are_flagged(tmp_path):
    import h5py

    from rimproc.flags import INVALID, SATURATED
    from simbench.scene import load_scene

    with h5py.File(_decoded(load_scene(SCENES / "retroboard_sr3000.yaml"), tmp_path, frames=2), "r") as f:
        raw, flags, inst = f["raw"][()], f["flags"][()], f["truth/instance"][()]
    top = np.any(raw == 65535, axis=1)
    np.testing.assert_array_equal((flags & SATURATED) != 0, top)          # every saturated tap, nothing else
    assert np.all(flags[top] & INVALID)
    for k in range(2):
        for stripe in (301, 302):                                         # facing, and turned 0.3 rad
            inside = binary_erosion(inst[k] == stripe, iterations=1)
            assert inside.sum() > 50 and top[k][inside].all()
        assert not top[k][inst[k] == 300].any()                           # the grey board never saturates
        assert not top[k][inst[k] == 0].any()


def test_the_humanoid_has_skin_hair_and_clothes_and_hair_is_on_top():
    from simbench.humans import Humanoid
    from simbench.person_path import PersonSpec

    with Humanoid(PersonSpec(id=1, waypoints_m=((0.0, 0.0),), materials=True)) as h:
        parts = h.face_body_parts()
        head = h.vertex_link[h.faces[:, 0]] == h.link_names.index("neck")
        up = h._local_vertices[h.faces].mean(axis=1)[:, 1]
    assert set(np.unique(parts)) == {0, 1, 2}
    assert np.all(parts[head] > 0) and np.mean(up[head & (parts == 2)]) > np.mean(up[head & (parts == 1)])
    assert 0.3 < np.mean(parts[head] == 2) < 0.8


def test_an_unknown_material_is_refused_with_its_key(tmp_path):
    from rimproc.errors import InputError
    from simbench.scene import load_scene

    text = (SCENES / "retroboard_sr3000.yaml").read_text().replace("material: retroreflector", "material: gold", 1)
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(InputError, match=r"objects\[1\].material: unknown material 'gold'"):
        load_scene(p)
