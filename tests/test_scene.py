"""Scene files: every shipped scene validates; bad files give one line naming the file and the key."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from rimproc.errors import InputError
from simbench.cli import main as simbench_main
from simbench.scene import SCENE_KINDS, load_scene, parse_scene

SCENES = Path(__file__).resolve().parents[1] / "scenes"
REQUIRED = ["trackline_sr3000", "trackline_sr2", "wall_sr2", "wall_sr3000", "warmup_sr2", "warmup_sr3000",
            "ledfield_sr2", "walk_one", "walk_one_25hz", "walk_cross", "walk_sit", "walk_three_25hz"]


@pytest.mark.parametrize("name", REQUIRED)
def test_required_scene_loads(name):
    s = load_scene(SCENES / f"{name}.yaml")
    assert s.name == name and s.kind in SCENE_KINDS and s.num_frames() >= 1


def test_scene_facts_of_the_design():
    tl = load_scene(SCENES / "trackline_sr3000.yaml").trackline
    assert (tl.start_m, tl.stop_m) == (0.5, 7.4) and tl.reflectance_left != tl.reflectance_right
    assert load_scene(SCENES / "wall_sr2.yaml").wall.distance_m == 2.453
    assert load_scene(SCENES / "wall_sr3000.yaml").wall.distance_m == 2.463
    w = load_scene(SCENES / "warmup_sr2.yaml")
    assert w.time_since_power_on_s == 0 and w.num_frames() == 181  # 30 min, a frame every 10 s
    lf = load_scene(SCENES / "ledfield_sr2.yaml")
    assert lf.ledfield.stations.count == 35 and lf.ledfield.layout == "default"
    one = load_scene(SCENES / "walk_one.yaml")
    assert one.sensor.preset == "SR3000" and one.frame_rate_hz == 5.0 and len(one.people) == 1
    assert load_scene(SCENES / "walk_one_25hz.yaml").frame_rate_hz == 25.0
    assert len(load_scene(SCENES / "walk_cross.yaml").people) == 2
    sit = load_scene(SCENES / "walk_sit.yaml")
    assert sit.people[0].sit_at_end and any(o.kind == "chair" for o in sit.objects)
    three = load_scene(SCENES / "walk_three_25hz.yaml")
    assert len(three.people) == 3 and three.frame_rate_hz == 25.0


def _base():
    return yaml.safe_load((SCENES / "walk_one.yaml").read_text())


def _error(tmp_path, data) -> str:
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError) as exc:
        load_scene(p)
    msg = str(exc.value)
    assert msg.startswith(str(p)) and "\n" not in msg
    return msg


def test_unknown_key_is_named(tmp_path):
    d = _base()
    d["people"][0]["sped_m_s"] = 1.0
    assert "people[0].sped_m_s: unknown key" in _error(tmp_path, d)
    d = _base()
    d["colour"] = "red"
    assert "colour: unknown key" in _error(tmp_path, d)


def test_missing_field_is_named(tmp_path):
    d = _base()
    del d["camera"]["look_at_m"]
    assert "camera.look_at_m: missing field" in _error(tmp_path, d)
    d = _base()
    del d["sensor"]
    assert "sensor: missing field" in _error(tmp_path, d)


def test_wrong_type_is_named(tmp_path):
    d = _base()
    d["people"][0]["speed_m_s"] = "fast"
    assert "people[0].speed_m_s: expected a number" in _error(tmp_path, d)
    d = _base()
    d["camera"]["position_m"] = [1.0, 2.0]
    assert "camera.position_m: expected a list of 3 values" in _error(tmp_path, d)
    d = _base()
    d["frame_rate_hz"] = True
    assert "frame_rate_hz: expected a number" in _error(tmp_path, d)
    d = _base()
    d["objects"][0]["kind"] = "pyramid"
    assert "objects[0].kind: expected one of" in _error(tmp_path, d)
    d = _base()
    d["kind"] = "party"
    assert "kind: expected one of" in _error(tmp_path, d)


def test_cross_field_rules(tmp_path):
    d = _base()
    d["frames"] = 10  # both frames and duration_s
    assert "frames" in _error(tmp_path, d)
    d = _base()
    d["objects"][1]["id"] = d["objects"][0]["id"]
    assert "objects[1].id" in _error(tmp_path, d)
    d = _base()
    d["kind"] = "trackline"
    assert "trackline: missing field" in _error(tmp_path, d)


def test_yaml_syntax_error_names_line(tmp_path):
    p = tmp_path / "broken.yaml"
    p.write_text("name: x\nkind: [people\n")
    with pytest.raises(InputError, match=r"broken.yaml: YAML syntax error at line"):
        load_scene(p)


def test_not_a_mapping():
    with pytest.raises(InputError, match="must be a YAML mapping"):
        parse_scene([1, 2], "list.yaml")


def test_cli_render_bad_scene_exit_2(tmp_path, capsys):
    d = _base()
    d["people"][0]["heigth_m"] = 1.8
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(d))
    rc = simbench_main(["render", str(p), "-o", str(tmp_path / "out.h5")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert str(p) in err and "people[0].heigth_m" in err
    assert not (tmp_path / "out.h5").exists()


def test_cli_missing_scene_exit_2(tmp_path, capsys):
    rc = simbench_main(["render", str(tmp_path / "nope.yaml"), "-o", str(tmp_path / "out.h5")])
    assert rc == 2 and "nope.yaml" in capsys.readouterr().err


def test_cli_render_unknown_clip_exit_2(tmp_path, capsys):
    d = _base()
    d["people"][0]["clip"] = "moonwalk"
    p = tmp_path / "clip.yaml"
    p.write_text(yaml.safe_dump(d))
    rc = simbench_main(["render", str(p), "-o", str(tmp_path / "out.h5"), "--frames", "1"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "people[0]" in err and str(p) in err
