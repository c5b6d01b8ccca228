"""MOTChallenge files as the ecosystem reads them: TrackEval's own evaluator and motmetrics on our exports."""

import json

import numpy as np
import pytest

from rimproc.cli import main
from tests.support.synthetic import SyntheticPerson, SyntheticRoom, straight_walk, write_recording


@pytest.fixture(scope="module")
def two_people(tmp_path_factory):
    d = tmp_path_factory.mktemp("mot")
    people = [SyntheticPerson(1, straight_walk((-1.9, 3.8), (1.9, 3.8), 30)),
              SyntheticPerson(2, straight_walk((1.9, 5.2), (-1.9, 5.2), 30))]
    rec = write_recording(d / "cross.h5", SyntheticRoom(), people, 5.0, np.random.default_rng(3))
    rec = d / "cross.h5"
    assert main(["track", str(rec), "-o", str(d / "tracks"), "--no-plots", "--quiet"]) == 0
    assert main(["score", str(rec), "--tracks", str(d / "tracks"), "-o", str(d / "scores.json")]) == 0
    assert main(["export", str(rec), "--format", "mot", "-o", str(d / "gt"), "--quiet"]) == 0
    return d, rec


def test_trackeval_on_the_exported_truth_and_our_tracks_agrees_with_rimproc_score(two_people):
    import shutil

    import trackeval

    d, rec = two_people
    seq = next((d / "gt").iterdir()).name
    ini = (d / "gt" / seq / "seqinfo.ini").read_text()
    assert "seqLength=30" in ini and "imWidth=176" in ini and "frameRate=5" in ini
    trk = d / "trackers" / "rim" / "data"
    trk.mkdir(parents=True)
    shutil.copy(d / "tracks" / "tracks.csv", trk / f"{seq}.txt")           # unchanged
    cfg = {"GT_FOLDER": str(d / "gt"), "TRACKERS_FOLDER": str(d / "trackers"), "TRACKERS_TO_EVAL": ["rim"],
           "BENCHMARK": "MOT17", "SKIP_SPLIT_FOL": True, "SEQ_INFO": {seq: None}, "PRINT_CONFIG": False,
           "OUTPUT_FOLDER": str(d / "te_out")}
    ev_cfg = {**trackeval.Evaluator.get_default_eval_config(), "PRINT_RESULTS": False, "PRINT_CONFIG": False,
              "OUTPUT_SUMMARY": False, "OUTPUT_DETAILED": False, "PLOT_CURVES": False, "USE_PARALLEL": False,
              "TIME_PROGRESS": False, "DISPLAY_LESS_PROGRESS": True}
    res, _ = trackeval.Evaluator(ev_cfg).evaluate(
        [trackeval.datasets.MotChallenge2DBox(cfg)],
        [trackeval.metrics.HOTA(), trackeval.metrics.CLEAR(), trackeval.metrics.Identity()])
    te = res["MotChallenge2DBox"]["rim"][seq]["pedestrian"]
    ours = json.loads((d / "scores.json").read_text())["tracking"]
    assert float(np.mean(te["HOTA"]["HOTA"])) == pytest.approx(ours["hota"], abs=1e-6)
    assert te["CLEAR"]["MOTA"] == pytest.approx(ours["mota"], abs=1e-6)
    assert te["Identity"]["IDF1"] == pytest.approx(ours["idf1"], abs=1e-6)
    assert te["CLEAR"]["IDSW"] == ours["id_switches"]


def test_motmetrics_reads_both_files(two_people):
    import motmetrics as mm

    d, rec = two_people
    seq = next((d / "gt").iterdir()).name
    gt = mm.io.loadtxt(str(d / "gt" / seq / "gt" / "gt.txt"), fmt="mot15-2D")
    ts = mm.io.loadtxt(str(d / "tracks" / "tracks.csv"), fmt="mot15-2D")
    assert len(gt) > 40 and len(ts) > 40
    assert set(gt.index.get_level_values("Id")) == {1, 2}
