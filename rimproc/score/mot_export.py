"""A recording's people truth as a MOTChallenge (MOT17 layout) sequence: ``<seq>/gt/gt.txt`` + ``seqinfo.ini``.

So TrackEval, motmetrics or any MOTChallenge tool scores ``tracks.csv``
against our truth without rim: ``gt.txt`` rows are
``frame,id,bb_left,bb_top,bb_w,bb_h,1,1,visibility`` (frames 1-based; the
box of the visible pixels, inclusive pixel extents as ``tracks.csv`` has them;
``1,1``: an active pedestrian; visibility the fraction of the body's pixels
seen), one row a person and frame where the person is visible.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rimproc.errors import input_error
from rimproc.io import as_recording, atomic_output

__all__ = ["export_mot_truth"]


def export_mot_truth(recording, out_dir) -> Path:
    """Write ``out_dir/<seq>/gt/gt.txt`` and ``out_dir/<seq>/seqinfo.ini``; returns the sequence folder.

    ``<seq>`` is the recording's scene name (its file stem when it has none).

    Raises
    ------
    InputError
        When the recording has no ``/truth/people``.
    """
    with as_recording(recording) as rec:
        if rec.truth is None or "people" not in rec.truth:
            raise input_error(rec.path, "has no /truth/people to export as MOTChallenge ground truth")
        ids = np.asarray(rec.read("truth/people/ids")).astype(np.int64)
        boxes = np.asarray(rec.read("truth/people/box_px"), float)
        visible = (np.asarray(rec.read("truth/people/visible"), float) if "visible" in rec.truth["people"]
                   else np.ones(boxes.shape[:2]))
        seq = str(rec.attrs.get("scene") or rec.path.stem)
        rate = float(rec.sensor.frame_rate_hz)
        if not (np.isfinite(rate) and rate > 0):
            rate = 1.0 / float(np.median(np.diff(rec.time_s))) if rec.num_frames > 1 else 1.0
        width, height, n = rec.width, rec.height, rec.num_frames
    lines = []
    for t in range(boxes.shape[0]):
        for k, pid in enumerate(ids):
            b = boxes[t, k]
            if not np.all(np.isfinite(b)):
                continue
            lines.append(f"{t + 1},{pid},{b[0]:.3f},{b[1]:.3f},{b[2] - b[0] + 1:.3f},{b[3] - b[1] + 1:.3f},1,1,"
                         f"{float(np.clip(visible[t, k], 0, 1)):.4f}")
    folder = Path(out_dir) / seq
    (folder / "gt").mkdir(parents=True, exist_ok=True)
    with atomic_output(folder / "gt" / "gt.txt") as tmp:
        Path(tmp).write_text("\n".join(lines) + ("\n" if lines else ""))
    ini = (f"[Sequence]\nname={seq}\nimDir=img1\nframeRate={rate:g}\nseqLength={n}\n"
           f"imWidth={width}\nimHeight={height}\nimExt=.png\n")
    with atomic_output(folder / "seqinfo.ini") as tmp:
        Path(tmp).write_text(ini)
    return folder
