"""The MOT-file scorer against motmetrics' and TrackEval's own end-to-end answers (handmade and real files)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from rimproc.score.tracking import score_mot_files

MM_DATA = Path(__import__("motmetrics").__file__).parent / "data"


def _write_mot(path: Path, rows) -> Path:
    path.write_text("".join(",".join(f"{v:g}" for v in r) + "\n" for r in rows))
    return path


def motmetrics_reference(gt_path: Path, trk_path: Path, monkeypatch) -> dict:
    """motmetrics' own pipeline (loadtxt + compare_to_groundtruth, its iou_matrix) on the two files.

    motmetrics 1.4 calls ``np.asfarray``, which NumPy 2 removed; the reference
    run gets it back for the duration of the test only.
    """
    import motmetrics as mm

    if not hasattr(np, "asfarray"):
        monkeypatch.setattr(np, "asfarray", lambda a: np.asarray(a, dtype=float), raising=False)
    gt = mm.io.loadtxt(str(gt_path), fmt="mot15-2D", min_confidence=1)
    ts = mm.io.loadtxt(str(trk_path), fmt="mot15-2D")
    acc = mm.utils.compare_to_groundtruth(gt, ts, "iou", distth=0.5)
    s = mm.metrics.create().compute(acc, metrics=["mota", "motp", "idf1", "num_switches"], name="x").loc["x"]
    return {"mota": float(s["mota"]), "motp": 1.0 - float(s["motp"]), "idf1": float(s["idf1"]),
            "id_switches": int(s["num_switches"])}


def trackeval_reference(gt_path: Path, trk_path: Path, tmp: Path, num_frames: int) -> dict:
    """TrackEval's own MOTChallenge evaluation (MOT15 benchmark rules) of the two files."""
    import trackeval

    gt_dir = tmp / "gt" / "seq" / "gt"
    gt_dir.mkdir(parents=True)
    shutil.copy(gt_path, gt_dir / "gt.txt")
    trk_dir = tmp / "trackers" / "mine" / "data"
    trk_dir.mkdir(parents=True)
    shutil.copy(trk_path, trk_dir / "seq.txt")
    ev = trackeval.Evaluator({"USE_PARALLEL": False, "PRINT_RESULTS": False, "PRINT_CONFIG": False,
                              "OUTPUT_SUMMARY": False, "OUTPUT_DETAILED": False, "PLOT_CURVES": False,
                              "TIME_PROGRESS": False, "DISPLAY_LESS_PROGRESS": True, "OUTPUT_EMPTY_CLASSES": False})
    ds = trackeval.datasets.MotChallenge2DBox({"GT_FOLDER": str(tmp / "gt"), "TRACKERS_FOLDER": str(tmp / "trackers"),
                                               "BENCHMARK": "MOT15", "SKIP_SPLIT_FOL": True,
                                               "SEQ_INFO": {"seq": num_frames}, "PRINT_CONFIG": False,
                                               "TRACKERS_TO_EVAL": ["mine"]})
    metrics = [trackeval.metrics.HOTA(), trackeval.metrics.CLEAR({"PRINT_CONFIG": False}),
               trackeval.metrics.Identity({"PRINT_CONFIG": False})]
    res, _ = ev.evaluate([ds], metrics)
    r = res["MotChallenge2DBox"]["mine"]["seq"]["pedestrian"]
    return {"hota": float(np.mean(r["HOTA"]["HOTA"])), "mota": float(r["CLEAR"]["MOTA"]),
            "motp": float(r["CLEAR"]["MOTP"]), "idf1": float(r["Identity"]["IDF1"]),
            "id_switches": int(r["CLEAR"]["IDSW"])}


def _max_frame(*paths) -> int:
    return int(max(np.loadtxt(p, delimiter=",", ndmin=2)[:, 0].max() for p in paths))


HANDMADE = {
    # perfect: two people, five frames
    "perfect": ([[f, i, 10 + 20 * i + f, 20, 10, 30, 1, -1, -1, -1] for f in range(1, 6) for i in (1, 2)],
                [[f, 7 + i, 10 + 20 * i + f, 20, 10, 30, 0.9, -1, -1, -1] for f in range(1, 6) for i in (1, 2)]),
    # an identity switch at frame 4, a miss at frame 2, a false positive at frame 5, loose boxes
    "switch_miss_fp": (
        [[f, i, 10 + 30 * i, 20, 10, 30, 1, -1, -1, -1] for f in range(1, 7) for i in (1, 2)],
        [[f, 1 if (i == 1) == (f < 4) else 2, 10 + 30 * i + 1.5, 21, 10, 29, 1, -1, -1, -1]
         for f in range(1, 7) for i in (1, 2) if not (f == 2 and i == 2)] + [[5, 9, 200, 100, 8, 8, 1, -1, -1, -1]]),
    # partial overlaps near the IoU = 0.5 threshold, one gt row ignored (conf 0), an empty frame in the middle
    "threshold_edges": (
        [[1, 1, 0, 0, 10, 10, 1, -1, -1, -1], [2, 1, 0, 0, 10, 10, 1, -1, -1, -1], [2, 2, 50, 50, 10, 10, 0, -1, -1, -1],
         [4, 1, 0, 0, 10, 10, 1, -1, -1, -1], [5, 1, 0, 0, 10, 10, 1, -1, -1, -1]],
        [[1, 3, 3, 0, 10, 10, 1, -1, -1, -1], [2, 3, 4, 0, 10, 10, 1, -1, -1, -1], [2, 4, 50, 50, 10, 10, 1, -1, -1, -1],
         [4, 3, 0, 5.1, 10, 10, 1, -1, -1, -1], [5, 5, 1, 1, 10, 10, 1, -1, -1, -1]]),
}


@pytest.mark.parametrize("case", sorted(HANDMADE))
def test_handmade_cases_equal_motmetrics_and_trackeval(case, tmp_path, monkeypatch):
    gt_rows, trk_rows = HANDMADE[case]
    gt = _write_mot(tmp_path / "gt.txt", gt_rows)
    trk = _write_mot(tmp_path / "trk.txt", trk_rows)
    ours = score_mot_files(gt, trk)
    mm_ref = motmetrics_reference(gt, trk, monkeypatch)
    te_ref = trackeval_reference(gt, trk, tmp_path / "te", _max_frame(gt, trk))
    for k, v in mm_ref.items():
        assert ours[k] == pytest.approx(v, abs=1e-6), (k, "motmetrics")
    for k, v in te_ref.items():
        assert ours[k] == pytest.approx(v, abs=1e-6), (k, "TrackEval")


def test_handmade_perfect_case_scores_one(tmp_path):
    gt_rows, trk_rows = HANDMADE["perfect"]
    s = score_mot_files(_write_mot(tmp_path / "g.txt", gt_rows), _write_mot(tmp_path / "t.txt", trk_rows))
    assert s["mota"] == 1.0 and s["idf1"] == 1.0 and s["hota"] == pytest.approx(1.0) and s["id_switches"] == 0
    assert s["num_gt_tracks"] == 2 and s["num_frames"] == 5


@pytest.mark.parametrize("seq", ["TUD-Campus", "TUD-Stadtmitte"])
def test_real_motchallenge_files_equal_motmetrics_and_trackeval(seq, tmp_path, monkeypatch):
    gt, trk = MM_DATA / seq / "gt.txt", MM_DATA / seq / "test.txt"
    ours = score_mot_files(gt, trk)
    mm_ref = motmetrics_reference(gt, trk, monkeypatch)
    te_ref = trackeval_reference(gt, trk, tmp_path / "te", _max_frame(gt, trk))
    for k, v in mm_ref.items():
        assert ours[k] == pytest.approx(v, abs=1e-6), (k, "motmetrics")
    for k, v in te_ref.items():
        assert ours[k] == pytest.approx(v, abs=1e-6), (k, "TrackEval")
    assert 0.3 < ours["mota"] < 1.0  # a real tracker's output: not trivially perfect


def test_score_command_on_mot_files(tmp_path):
    from rimproc.cli import COMMANDS, build_parser, run_cli

    parser = build_parser({"score": COMMANDS["score"]})
    out = tmp_path / "s.json"
    gt, trk = MM_DATA / "TUD-Campus" / "gt.txt", MM_DATA / "TUD-Campus" / "test.txt"
    assert run_cli(["score", "--mot-gt", str(gt), "--mot-tracks", str(trk), "-o", str(out)], parser) == 0
    scores = json.loads(out.read_text())["tracking"]
    assert scores == pytest.approx(score_mot_files(gt, trk))
    assert set(scores) == {"mota", "motp", "idf1", "hota", "id_switches", "num_frames", "num_gt_tracks"}


def test_score_command_bad_input_is_one_line_exit_2(tmp_path, capsys):
    from rimproc.cli import COMMANDS, build_parser, run_cli

    parser = build_parser({"score": COMMANDS["score"]})
    bad = tmp_path / "bad.txt"
    bad.write_text("1,2,three,4,5,6\n")
    code = run_cli(["score", "--mot-gt", str(bad), "--mot-tracks", str(bad), "-o", str(tmp_path / "s.json")], parser)
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "bad.txt" in err and "line 1" in err
    code = run_cli(["score", "--mot-gt", str(tmp_path / "none.txt"), "--mot-tracks", str(bad), "-o",
                    str(tmp_path / "s.json")], parser)
    assert code == 2 and "no such file" in capsys.readouterr().err
    assert not (tmp_path / "s.json").exists()


def test_recording_scores_use_inclusive_boxes_and_the_3d_error_over_matches(tmp_path):
    """Tracks equal to the truth boxes, positions off by a known 3D offset: MOTA 1, RMSE = |offset|."""
    from rimproc.io import open_recording
    from tests.support.synthetic import SyntheticPerson, SyntheticRoom, straight_walk, write_recording

    rec_path = tmp_path / "r.h5"
    people = [SyntheticPerson(4, straight_walk((-1, 4), (1, 4), 8)), SyntheticPerson(9, straight_walk((1, 5), (0, 5), 8))]
    data = write_recording(rec_path, SyntheticRoom(), people, 5.0, np.random.default_rng(0))
    offset = np.array([0.03, -0.04, 0.12])
    tracks = tmp_path / "tracks"
    tracks.mkdir()
    lines, traj = [], ["frame,time_s,id,x_m,y_m,z_m,frame_name"]
    for t in range(8):
        for k, tid in enumerate((1, 2)):
            b = data["box_px"][t, k]
            if t == 3 and tid == 2:
                continue  # one miss
            p = data["position_m"][t, k] + offset
            lines.append(f"{t + 1},{tid},{b[0]},{b[1]},{b[2] - b[0] + 1},{b[3] - b[1] + 1},1,{p[0]},{p[1]},{p[2]}")
            traj.append(f"{t + 1},{t / 5},{tid},{p[0]},{p[1]},{p[2]},world")
    (tracks / "tracks.csv").write_text("\n".join(lines) + "\n")
    (tracks / "trajectories_3d.csv").write_text("\n".join(traj) + "\n")
    with open_recording(rec_path) as rec:
        from rimproc.score.tracking import score_tracking

        s = score_tracking(rec, tracks)
    assert s["mota"] == pytest.approx(1 - 1 / 16) and s["motp"] == pytest.approx(1.0)
    assert s["idf1"] == pytest.approx(2 * 15 / (2 * 15 + 1)) and s["id_switches"] == 0
    assert s["trajectory_rmse_m"] == pytest.approx(np.linalg.norm(offset), abs=1e-9)
    assert s["num_gt_tracks"] == 2 and s["num_frames"] == 8
    assert s["hota"] > 0.9
