"""Scenes that describe the impossible are refused in one line when loaded, before anything renders."""

import pytest
import yaml

from simbench.cli import main as simbench_main
from tests.support.refusal import assert_refused

SCENES = __import__("pathlib").Path(__file__).resolve().parents[1] / "scenes"


def _edit(doc: dict, dotted: str, value):
    node = doc
    *parents, last = dotted.split(".")
    for k in parents:
        node = node.setdefault(k, {})
    node[last] = value
    return doc


@pytest.mark.parametrize("scene, field, value, needle", [
    ("wall_sr3000", "frame_rate_hz", float("nan"), "frame_rate_hz"),
    ("wall_sr3000", "frame_rate_hz", float("inf"), "frame_rate_hz"),
    ("wall_sr3000", "wall.distance_m", -2.0, "wall.distance_m"),
    ("wall_sr3000", "wall.reflectance", 7, "wall.reflectance"),
    ("walk_one", "room.size_m", [-6.0, 8.0, 3.0], "room.size_m"),
    ("wall_sr3000", "camera.position_m", [float("nan"), 0.0, 1.2], "camera.position_m"),
    ("wall_sr3000", "sensor.overrides.integration_time_s", -0.01, "integration_time_s"),
    ("wall_sr3000", "camera.look_at_m", [0.0, 0.0, 1.2], "look_at_m"),
    ("ledfield_sr2", "ledfield.led_radius_m", -0.005, "led_radius_m"),
    ("ledfield_sr2", "ledfield.layout", {"ids": [], "points_m": []}, "ledfield.layout"),
])
def test_impossible_scene_is_refused(scene, field, value, needle, tmp_path, capsys):
    doc = yaml.safe_load((SCENES / f"{scene}.yaml").read_text())
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(_edit(doc, field, value)))
    out = tmp_path / "out.h5"
    assert_refused(simbench_main, ["render", path, "-o", out, "--frames", "1"], capsys, names=path, problem=needle,
                   inputs=[path], output=out, folder=tmp_path)
