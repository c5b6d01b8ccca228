"""The committed suites: they parse, name the design's scenes, and ask for every stage on both sensors."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from simbench.bench import load_suite

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def _sensor(scene_file: Path) -> str:
    return yaml.safe_load(scene_file.read_text())["sensor"]["preset"]


def test_default_suite_covers_calibration_on_both_sensors_and_people():
    suite = load_suite(SCENES / "suite.yaml")
    stages = {(s, _sensor(e.scene)) for e in suite.scenes for s in e.stages}
    for stage in ("distance", "warmup"):
        assert {(stage, "SR2"), (stage, "SR3000")} <= stages
    assert ("geometry", "SR2") in stages
    people = [e for e in suite.scenes if "tracking" in e.stages]
    assert len(people) >= 2 and all(set(e.methods) == {"condensation", "threshold"} for e in people)
    for e in suite.scenes:
        if e.wall:
            assert _sensor(suite.entry(e.wall).scene) == _sensor(e.scene)


def test_full_suite_has_every_design_scene_at_full_length():
    suite = load_suite(SCENES / "suite_full.yaml")
    names = {e.scene.name for e in suite.scenes}
    design = {p.name for p in SCENES.glob("*.yaml") if not p.name.startswith("suite")}
    assert design <= names
    assert all(e.frames is None for e in suite.scenes)


def test_baseline_is_the_default_suites_and_well_formed():
    from simbench.bench import METRICS, load_baseline

    doc = load_baseline(SCENES / "baseline.json")
    assert doc["suite"] == load_suite(SCENES / "suite.yaml").name
    names = {e.name for e in load_suite(SCENES / "suite.yaml").scenes}
    for metric in doc["metrics"]:
        scene, section, *_, leaf = metric.split(".")
        assert scene in names and leaf in METRICS[section]
    assert json.loads((SCENES / "baseline.json").read_text()) == doc
