"""Tracking scores: CLEAR MOT and IDF1 with motmetrics, HOTA with TrackEval, 3D trajectory RMSE.

Conventions (MOTChallenge): boxes (left, top, width, height); a ground-truth
box and a track box match when their IoU >= 0.5; ground-truth rows whose
confidence column is 0 are ignored (the MOT15 rule, no class filtering); HOTA
is averaged over the 19 alphas 0.05..0.95. The IoU matrices are computed here
(with motmetrics' ``boxiou``) because motmetrics 1.4's ``iou_matrix`` needs
NumPy < 2; the matching, the event bookkeeping and the metrics are the peer
libraries' own.

``motp`` is the MOTChallenge / TrackEval MOTP: the mean IoU of the matched
pairs (motmetrics reports the mean ``1 - IoU``; ``motp = 1 -`` that).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from rimproc.errors import input_error

__all__ = ["IOU_THRESHOLD", "score_frames", "score_mot_files", "score_tracking", "mot_frames_from_array",
           "truth_frames"]

#: Matching threshold on IoU (MOTChallenge).
IOU_THRESHOLD = 0.5


def _iou(gt_boxes: np.ndarray, trk_boxes: np.ndarray) -> np.ndarray:
    from motmetrics.distances import boxiou

    if len(gt_boxes) == 0 or len(trk_boxes) == 0:
        return np.zeros((len(gt_boxes), len(trk_boxes)))
    return boxiou(np.asarray(gt_boxes, float)[:, None, :], np.asarray(trk_boxes, float)[None, :, :])


def mot_frames_from_array(rows: np.ndarray, is_gt: bool) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Group MOTChallenge rows by frame: ``{frame: (ids (n,), boxes (n, 4) xywh)}``.

    Ground-truth rows with confidence 0 (column 7) are dropped.
    """
    out: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    if rows.size == 0:
        return out
    if is_gt:
        rows = rows[rows[:, 6] != 0]
    rows = rows[np.argsort(rows[:, 0], kind="stable")]       # file order within a frame
    frames, starts = np.unique(rows[:, 0], return_index=True)
    for f, a, b in zip(frames.astype(np.int64), starts, list(starts[1:]) + [len(rows)]):
        sel = rows[a:b]
        out[int(f)] = (sel[:, 1].astype(np.int64), sel[:, 2:6].astype(float))
    return out


def score_frames(gt: dict, trk: dict, frames: list[int] | None = None,
                 positions: tuple[dict, dict] | None = None) -> dict:
    """Score per-frame ground truth against per-frame tracks.

    Parameters
    ----------
    gt, trk : dict
        ``{frame: (ids (n,), boxes (n, 4) left, top, width, height [px])}``.
    frames : list of int, optional
        Frames to evaluate (default: every frame in either, ascending).
    positions : (dict, dict), optional
        ``({(frame, gt_id): xyz}, {(frame, track_id): xyz})`` world positions
        [m] for the 3D RMSE over matched pairs.

    Returns
    -------
    dict
        ``mota, motp, idf1, hota, id_switches, num_frames, num_gt_tracks`` and,
        with positions, ``trajectory_rmse_m`` (None when no matched pair has both).

    Notes
    -----
    ``MOTA = 1 - (FN + FP + IDSW) / num_gt_dets``, ``IDF1 = 2 IDTP / (2 IDTP +
    IDFP + IDFN)`` (motmetrics); ``HOTA = mean_alpha sqrt(DetA_alpha AssA_alpha)``
    (TrackEval); ``rmse = sqrt(mean |p_track - p_truth|^2)``.
    """
    import motmetrics as mm
    from trackeval.metrics import HOTA

    if frames is None:
        frames = sorted(set(gt) | set(trk))
    empty = (np.zeros(0, np.int64), np.zeros((0, 4)))
    acc = mm.MOTAccumulator(auto_id=False)
    gt_ids_all = sorted({int(i) for f in frames for i in gt.get(f, empty)[0]})
    trk_ids_all = sorted({int(i) for f in frames for i in trk.get(f, empty)[0]})
    gmap = {g: k for k, g in enumerate(gt_ids_all)}
    tmap = {t: k for k, t in enumerate(trk_ids_all)}
    te = {"num_timesteps": len(frames), "num_gt_ids": len(gt_ids_all), "num_tracker_ids": len(trk_ids_all),
          "num_gt_dets": 0, "num_tracker_dets": 0, "gt_ids": [], "tracker_ids": [], "similarity_scores": []}
    for f in frames:
        g_ids, g_boxes = gt.get(f, empty)
        t_ids, t_boxes = trk.get(f, empty)
        if len(set(t_ids.tolist())) != len(t_ids):
            raise ValueError(f"frame {f}: a track id occurs twice")
        iou = _iou(g_boxes, t_boxes)
        dist = np.where(iou >= IOU_THRESHOLD, 1.0 - iou, np.nan)
        acc.update(g_ids.tolist(), t_ids.tolist(), dist, frameid=f)
        te["gt_ids"].append(np.array([gmap[int(i)] for i in g_ids], dtype=int))
        te["tracker_ids"].append(np.array([tmap[int(i)] for i in t_ids], dtype=int))
        te["similarity_scores"].append(iou)
        te["num_gt_dets"] += len(g_ids)
        te["num_tracker_dets"] += len(t_ids)
    mh = mm.metrics.create()
    summary = mh.compute(acc, metrics=["mota", "motp", "idf1", "num_switches", "num_unique_objects"],
                         name="all")
    row = summary.loc["all"]

    def fnum(x):
        x = float(x)
        return x if np.isfinite(x) else None

    hota = HOTA().eval_sequence(te)
    motp_dist = fnum(row["motp"])
    out = {"mota": fnum(row["mota"]), "motp": None if motp_dist is None else 1.0 - motp_dist,
           "idf1": fnum(row["idf1"]), "hota": float(np.mean(hota["HOTA"])),
           "id_switches": int(row["num_switches"]), "num_frames": len(frames),
           "num_gt_tracks": int(row["num_unique_objects"])}
    if positions is not None:
        gpos, tpos = positions
        ev = acc.mot_events
        sq = []
        for (frame, _), e in ev[ev["Type"].isin(["MATCH", "SWITCH"])].iterrows():
            a = gpos.get((int(frame), int(e["OId"])))
            b = tpos.get((int(frame), int(e["HId"])))
            if a is not None and b is not None and np.all(np.isfinite(a)) and np.all(np.isfinite(b)):
                sq.append(float(np.sum((np.asarray(a) - np.asarray(b)) ** 2)))
        out["trajectory_rmse_m"] = float(np.sqrt(np.mean(sq))) if sq else None
    return out


def score_mot_files(gt_path, tracks_path) -> dict:
    """Score a MOTChallenge tracker file against a MOTChallenge ground-truth file.

    Parameters
    ----------
    gt_path, tracks_path : path-like
        Comma-separated ``frame,id,left,top,width,height,conf,...`` rows.

    Returns
    -------
    dict
        The ``tracking`` section without ``trajectory_rmse_m`` (see :func:`score_frames`).
    """
    from rimproc.track.runner import read_mot

    gt_rows, trk_rows = read_mot(gt_path), read_mot(tracks_path)
    gt = mot_frames_from_array(gt_rows, is_gt=True)
    trk = mot_frames_from_array(trk_rows, is_gt=False)
    last = int(max([0] + list(gt) + list(trk)))
    try:
        # frames with neither boxes nor tracks change no metric: only the frames in the files are
        # evaluated (memory proportional to the rows), the sequence still counts as frames 1..last
        out = score_frames(gt, trk, frames=sorted(set(gt) | set(trk)))
    except ValueError as exc:
        raise input_error(tracks_path, str(exc)) from None
    out["num_frames"] = last
    return out


def truth_frames(recording) -> tuple[dict, dict]:
    """Ground-truth boxes (1-based frames, xywh from inclusive box_px) and body centres from a recording."""
    if not recording.has_truth or "people" not in recording.truth:
        raise input_error(recording.path, "has no /truth/people: nothing to score tracks against")
    ids = np.asarray(recording.read("truth/people/ids")).astype(np.int64)
    boxes = np.asarray(recording.read("truth/people/box_px"), float)  # (T, N, 4)
    pos = np.asarray(recording.read("truth/people/position_m"), float)  # (T, N, 3)
    gt, gpos = {}, {}
    for t in range(boxes.shape[0]):
        ok = np.all(np.isfinite(boxes[t]), axis=1)
        b = boxes[t][ok]
        xywh = np.column_stack([b[:, 0], b[:, 1], b[:, 2] - b[:, 0] + 1, b[:, 3] - b[:, 1] + 1])
        gt[t + 1] = (ids[ok], xywh)
        for k in range(len(ids)):
            gpos[(t + 1, int(ids[k]))] = pos[t, k]
    return gt, gpos


def _tracks_arrays(tracks) -> tuple[np.ndarray, dict]:
    """MOTChallenge rows and ``{(frame, id): (xyz, frame_name)}`` of a :class:`rimproc.Tracks` (frames 1-based)."""
    rows = np.array([[r.frame + 1, r.id, r.box_px[0], r.box_px[1], r.box_px[2] - r.box_px[0] + 1,
                      r.box_px[3] - r.box_px[1] + 1, r.confidence, -1.0, -1.0, -1.0] for r in tracks.rows],
                    dtype=float).reshape(-1, 10)
    return rows, {(r.frame + 1, r.id): (np.asarray(r.position_m, float), r.frame_name) for r in tracks.rows}


def score_tracking(recording, tracks_dir) -> dict:
    """The ``tracking`` section for a recording with truth and tracks.

    Parameters
    ----------
    recording : path-like or rimproc.io.Recording
    tracks_dir : path-like or rimproc.Tracks
        A TRACKS_DIR from ``rimproc track`` (``tracks.csv``, MOTChallenge, x, y, z
        in the world frame, and ``trajectories_3d.csv``), or the tracks themselves.

    Returns
    -------
    dict
        ``mota, motp, idf1, hota, id_switches, num_frames, num_gt_tracks,
        trajectory_rmse_m`` (3D error against ``people/position_m`` over the
        matched frames).
    """
    from rimproc.io import as_recording

    with as_recording(recording) as rec:
        return _score_tracking(rec, tracks_dir)


def _score_tracking(recording, tracks_dir) -> dict:
    from rimproc.track.runner import read_mot

    if hasattr(tracks_dir, "rows"):
        rows, positions = _tracks_arrays(tracks_dir)
        path = Path(str(getattr(tracks_dir, "recording", "tracks")))
    else:
        tracks_dir = Path(tracks_dir)
        path = tracks_dir / "tracks.csv"
        rows = read_mot(path)
        positions = _trajectories(tracks_dir / "trajectories_3d.csv")
    if rows.size and rows[:, 0].max() > recording.num_frames:
        raise input_error(path, f"frame {int(rows[:, 0].max())} beyond the recording's {recording.num_frames}")
    trk = mot_frames_from_array(rows, is_gt=False)
    gt, gpos = truth_frames(recording)
    pose = None
    if any(name == "camera" for _, name in positions.values()) and "camera_pose" in recording.truth:
        pose = np.asarray(recording.read("truth/camera_pose"), float)
    tpos = {}
    for (f, i), (p, name) in positions.items():
        if name == "camera":
            if pose is None:
                continue
            p = pose[f - 1, :3, :3] @ p + pose[f - 1, :3, 3]
        tpos[(f, i)] = p
    try:
        return score_frames(gt, trk, frames=list(range(1, recording.num_frames + 1)), positions=(gpos, tpos))
    except ValueError as exc:
        raise input_error(path, str(exc)) from None


def _trajectories(path: Path) -> dict:
    """``{(frame, id): (xyz (3,), frame_name)}`` of a trajectories_3d.csv (empty when there is none)."""
    if not path.exists():
        return {}
    out = {}
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            try:
                xyz = np.array([float(row["x_m"]), float(row["y_m"]), float(row["z_m"])])
                out[(int(row["frame"]), int(row["id"]))] = (xyz, row.get("frame_name", "world"))
            except (KeyError, TypeError, ValueError):
                raise input_error(path, "not a trajectories_3d.csv (frame,time_s,id,x_m,y_m,z_m,frame_name)") from None
    return out
