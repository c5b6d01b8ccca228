"""Stage: detect and track people in a range recording; write TRACKS_DIR."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from rimproc.errors import input_error
from rimproc.calibration import Calibration
from rimproc.flags import TRACK_DEFAULT_SKIP
from rimproc.io import as_recording, atomic_directory

__all__ = ["TrackParams", "Tracks", "track_recording", "write_tracks"]

#: Frames a per-pixel background model needs at the least (mean and variance over time).
MIN_BACKGROUND_FRAMES = 2


@dataclass(frozen=True)
class TrackParams:
    """Parameters of :func:`track_recording`.

    Attributes
    ----------
    method : {"condensation", "threshold"}
        Tracker: the Condensation particle filter on reduced range histograms, or the threshold filter.
    particles : int
        Particles per person (Condensation).
    background_frames : int or None
        Background from the first N frames (an empty scene) instead of the whole sequence.
    seed : int
        Seed of the particle filter's random generator.
    tracker : rimproc.track.multi.TrackerParams or None
        Every other parameter of the tracker (default its defaults); ``method``
        and ``particles`` above override its fields.
    skip_flags : int
        Pixels of the recording's ``/flags`` with any of these bits are left out
        (default :data:`rimproc.flags.TRACK_DEFAULT_SKIP`: saturated, low amplitude,
        invalid; ``tap_inconsistent`` marks the moving edges a tracker needs; 0 keeps every pixel).
    """

    method: str = "condensation"
    particles: int = 1028
    background_frames: int | None = None
    seed: int = 0
    tracker: object | None = None
    skip_flags: int = TRACK_DEFAULT_SKIP

    def tracker_params(self):
        """The :class:`~rimproc.track.multi.TrackerParams` these parameters make."""
        from rimproc.track.condensation import CondensationParams
        from rimproc.track.multi import TrackerParams

        if self.method not in ("condensation", "threshold"):
            raise input_error(None, f"method must be 'condensation' or 'threshold', got {self.method!r}")
        if self.particles < 1:
            raise input_error(None, f"particles must be >= 1, got {self.particles}")
        base = self.tracker if self.tracker is not None else TrackerParams()
        cond = replace(getattr(base, "condensation", None) or CondensationParams(), particles=self.particles)
        return replace(base, method=self.method, condensation=cond)


@dataclass(frozen=True)
class Tracks:
    """What :func:`track_recording` gives.

    Attributes
    ----------
    rows : list of rimproc.track.runner.TrackRow
        One row a track and frame (frames 0-based).
    params : rimproc.track.multi.TrackerParams
    recording : Path
        The tracked recording.
    num_frames : int
    frame_rate_hz : float or None
        The recording's frame rate, None when unknown.
    calibration : Calibration or None
        The calibration that corrected the distances (kept for the overlay).
    """

    rows: list
    params: object
    recording: Path
    num_frames: int
    frame_rate_hz: float | None = None
    calibration: object | None = field(default=None, repr=False)

    @property
    def ids(self) -> list[int]:
        """Track ids, sorted."""
        return sorted({r.id for r in self.rows})

    def summary(self) -> str:
        """One line: tracks and boxes."""
        return f"{len(self.ids)} tracks, {len(self.rows)} boxes"


def _correction(rec, cal):
    """``(CorrectionTables, time since power-on)`` when ``cal`` corrects distances, else None."""
    if cal is None or not cal.has_correction:
        return None
    from rimproc.correct import correction_from_calibration, time_since_power_on_s

    if "corrected_with" in rec.attrs:
        raise input_error(rec.path, f"is already corrected (with {rec.attrs['corrected_with']}); "
                                    f"track it with a calibration without distance and warmup sections")
    return correction_from_calibration(cal, (rec.height, rec.width)), time_since_power_on_s(rec)


def track_recording(recording, calibration=None, params: TrackParams | None = None, *,
                    progress: Callable | None = None) -> Tracks:
    """Track the people of a recording: background subtraction, then the threshold filter or Condensation.

    Parameters
    ----------
    recording : path-like or Recording
        ``/distance`` or ``/raw``; world positions when it has ``/meta/camera_pose``.
    calibration : Calibration or path-like, optional
        Its camera model replaces the recording's ``/camera``; its distance and
        warm-up models, when present, correct every frame first.
    params : TrackParams, optional
    progress : callable, optional
        Wraps the frame iterator (e.g. tqdm).

    Returns
    -------
    Tracks

    Raises
    ------
    InputError
        A calibration for another camera, an already corrected recording with a
        correcting calibration, or fewer frames than a background model needs.
    """
    from rimproc.track.runner import run_tracker

    p = params or TrackParams()
    tp = p.tracker_params()
    cal = Calibration.coerce(calibration)
    with as_recording(recording) as rec:
        need = p.background_frames or MIN_BACKGROUND_FRAMES
        if rec.num_frames < max(need, MIN_BACKGROUND_FRAMES):
            raise input_error(rec.path, f"has {rec.num_frames} frame(s); the background model needs at least "
                                        f"{max(need, MIN_BACKGROUND_FRAMES)}")
        if cal is not None:
            cal.check_recording(rec)
        camera = cal.camera if cal is not None else None
        with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
            # pixels without a single valid reading have no background (NaN): that is what they should have
            warnings.filterwarnings("ignore", r"(All-NaN slice|Mean of empty slice|Degrees of freedom)",
                                    RuntimeWarning)
            rows, _ = run_tracker(rec, tp, np.random.default_rng(p.seed),
                                  camera.intrinsics if camera else None, camera.distortion if camera else None,
                                  background_frames=p.background_frames, progress=progress,
                                  correction=_correction(rec, cal), skip_flags=p.skip_flags)
        rate = float(rec.sensor.frame_rate_hz)
        return Tracks(rows, tp, Path(rec.path), rec.num_frames, rate if math.isfinite(rate) and rate > 0 else None,
                      cal)


def write_tracks(tracks: Tracks, out_dir, *, recording=None, plots: bool = True) -> Path:
    """Write TRACKS_DIR whole: built in a temporary sibling folder, then swapped in.

    Files: ``tracks.csv`` (MOTChallenge), ``trajectories_3d.csv``,
    ``params.json`` and, with ``plots``, ``trajectories.png`` and ``overlay.gif``
    (the range frames with the boxes; its rate the recording's, 5 fps when unknown).
    A failure leaves no folder under ``out_dir`` (and an existing one unchanged).

    Parameters
    ----------
    tracks : Tracks
    out_dir : path-like
    recording : path-like or Recording, optional
        For the overlay (default ``tracks.recording``).
    plots : bool

    Returns
    -------
    Path
        ``out_dir``.
    """
    from rimproc.track.runner import read_distance, write_track_files

    with atomic_directory(out_dir) as tmp:
        write_track_files(tracks.rows, tmp, tracks.params)
        if plots:
            from rimproc.plots_tracking import overlay_gif, plot_trajectories

            with as_recording(recording if recording is not None else tracks.recording) as rec:
                plot_trajectories(tracks.rows, tmp / "trajectories.png",
                                  title=f"{rec.path.name}: {tracks.params.method}")
                fps = min(max(tracks.frame_rate_hz or 5.0, 1.0), 25.0)
                overlay_gif(read_distance(rec, correction=_correction(rec, tracks.calibration)), tracks.rows,
                            tmp / "overlay.gif", fps=fps)
    return Path(out_dir)
