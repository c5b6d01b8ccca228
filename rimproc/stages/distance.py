"""Stage: fit the distance calibration (cyclic error, FPN, reflectivity) from a track line and a wall."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from rimproc.calibration import CameraModel, Calibration, provenance_entry
from rimproc.errors import input_error
from rimproc.io import as_recording

from rimproc.flags import DEFAULT_SKIP

__all__ = ["DistanceOptions", "DistanceFit", "calibrate_distance", "read_reference_csv", "reference_distances"]


@dataclass(frozen=True)
class DistanceOptions:
    """Options of :func:`calibrate_distance`.

    Attributes
    ----------
    wall_mode : {"fpn", "joint"}
        ``fpn``: the FPN map is the wall's residual (the seed paper); ``joint``:
        the wall is one more step of the track-line fit.
    wall_distance_m : float or None
        Perpendicular wall distance [m]; default the wall's ``/meta/reference_distance_m``.
    models : tuple of str or None
        Cyclic-model variants to compare (default all of
        :data:`rimproc.calib.distance.CYCLIC_VARIANTS`).
    reflectivity : bool
        Try a reflectivity term in ln(amplitude).
    skip_flags : int
        Pixels of a recording's ``/flags`` with any of these bits are left out
        (default :data:`rimproc.flags.DEFAULT_SKIP`; 0 keeps every pixel).
    """

    wall_mode: str = "fpn"
    wall_distance_m: float | None = None
    models: tuple[str, ...] | None = None
    reflectivity: bool = True
    skip_flags: int = DEFAULT_SKIP


@dataclass(frozen=True)
class DistanceFit:
    """What :func:`calibrate_distance` gives.

    Attributes
    ----------
    model : rimproc.calib.distance.DistanceCalibration
        The fitted distance model.
    calibration : Calibration
        The ``distance`` section (and ``sensor`` / ``image_size``) to merge into a calibration file.
    data : rimproc.calib.distance.StepData
        The per-step, per-pixel averages the model was fitted to (for plots).
    """

    model: Any
    calibration: Calibration
    data: Any

    def write_plots(self, directory) -> Path:
        """Error against distance, the cyclic model and the FPN map as PNGs in ``directory``."""
        from rimproc.plots_distance import plot_distance_calibration
        plot_distance_calibration(directory, self.data, self.model)
        return Path(directory)


def read_reference_csv(path, num_frames: int) -> np.ndarray:
    """Reference distance per frame from ``frame,reference_distance_m`` (InputError on any mismatch)."""
    import csv

    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except OSError as exc:
        raise input_error(path, f"cannot read reference CSV ({exc.strerror})") from None
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows or [c.strip() for c in rows[0]] != ["frame", "reference_distance_m"]:
        raise input_error(path, "reference CSV must start with the header 'frame,reference_distance_m'")
    ref = np.full(num_frames, np.nan)
    for line, r in enumerate(rows[1:], start=2):
        if len(r) != 2:
            raise input_error(path, f"line {line}: expected 2 columns, got {len(r)}")
        try:
            frame, dist = int(r[0]), float(r[1])
        except ValueError:
            raise input_error(path, f"line {line}: not a frame number and a distance: {','.join(r)!r}") from None
        if not 0 <= frame < num_frames:
            raise input_error(path, f"line {line}: frame {frame} outside the recording's frames 0..{num_frames - 1}")
        if not np.isnan(ref[frame]):
            raise input_error(path, f"line {line}: frame {frame} listed twice")
        if not (np.isfinite(dist) and dist > 0):
            raise input_error(path, f"line {line}: reference distance must be a positive number, got {r[1]!r}")
        ref[frame] = dist
    missing = np.flatnonzero(np.isnan(ref))
    if missing.size:
        raise input_error(path, f"reference CSV lists {num_frames - missing.size} of the recording's {num_frames} "
                                f"frames (first missing: {missing[0]})")
    return ref


def reference_distances(rec, reference=None) -> tuple[np.ndarray, str]:
    """Perpendicular reference distance of every frame [m], and its source.

    ``reference``: None (the recording's ``/meta/reference_distance_m``), a
    path to a reference CSV (:func:`read_reference_csv`), or an array of one
    distance a frame.
    """
    if reference is None:
        if not rec.has_meta("reference_distance_m"):
            raise input_error(rec.path, "has no /meta/reference_distance_m: give the reference distances "
                                        "(--reference CSV)")
        ref, source = np.asarray(rec.read("meta/reference_distance_m"), dtype=float), "meta/reference_distance_m"
    elif isinstance(reference, (str, Path)):
        ref, source = read_reference_csv(reference, rec.num_frames), str(reference)
    else:
        ref, source = np.asarray(reference, dtype=float), "given"
    if ref.shape != (rec.num_frames,) or not np.all(np.isfinite(ref) & (ref > 0)):
        raise input_error(rec.path, f"reference distances ({source}) must be one positive number a frame")
    return ref, source


def _camera(rec, camera) -> tuple[CameraModel, str]:
    """The camera model that turns perpendicular distances into per-pixel ranges, and its source."""
    if isinstance(camera, Calibration):
        camera = camera.camera
    if camera is not None:
        if camera.image_size is not None and tuple(camera.image_size) != (rec.width, rec.height):
            raise input_error(rec.path, f"is {rec.width}x{rec.height} pixels, the camera model "
                                        f"{camera.image_size[0]}x{camera.image_size[1]}")
        return camera, "calibration intrinsics"
    own = CameraModel.from_sensor(rec.sensor)
    if own is None:
        raise input_error(rec.path, "has no /camera intrinsics and no calibrated camera was given "
                                    "(needed to turn the perpendicular reference into per-pixel ranges)")
    return own, "recording /camera intrinsics"


def _wall_data(wall, rec, camera, opts: DistanceOptions):
    from rimproc.calib.trackline import aggregate_wall, ray_z

    with as_recording(wall) as wrec:
        if (wrec.width, wrec.height) != (rec.width, rec.height):
            raise input_error(wrec.path, f"wall recording is {wrec.width}x{wrec.height} pixels, the "
                                         f"track line {rec.width}x{rec.height}")
        if wrec.sensor.modulation_hz != rec.sensor.modulation_hz:
            raise input_error(wrec.path, f"wall modulation {wrec.sensor.modulation_hz:g} Hz differs from "
                                         f"the track line's {rec.sensor.modulation_hz:g} Hz")
        if opts.wall_distance_m is not None:
            d_wall = float(opts.wall_distance_m)
        elif wrec.has_meta("reference_distance_m"):
            d_wall = float(np.median(wrec.read("meta/reference_distance_m")))
        else:
            raise input_error(wrec.path, "has no /meta/reference_distance_m: give the wall distance "
                                         "(--wall-distance-m)")
        if not (np.isfinite(d_wall) and d_wall > 0):
            raise input_error(wrec.path, f"wall distance must be positive, got {d_wall}")
        cam, _ = _camera(wrec, camera)
        data = aggregate_wall(wrec, d_wall, ray_z(wrec.width, wrec.height, cam.intrinsics, cam.distortion),
                              opts.skip_flags)
        return data, d_wall, str(wrec.path)


def calibrate_distance(trackline, wall=None, reference=None, *, camera: CameraModel | Calibration | None = None,
                       options: DistanceOptions | None = None,
                       progress: Callable[[int], None] | None = None) -> DistanceFit:
    """Fit the distance calibration of a range camera from a track line (and a wall).

    Parameters
    ----------
    trackline : path-like or Recording
        A plane perpendicular to the optical axis stepped through the range,
        several frames a step (``/raw`` or ``/distance``).
    wall : path-like or Recording, optional
        A wall at a known perpendicular distance (same sensor and size) for the FPN map.
    reference : None, path-like or (T,) array
        The track line's perpendicular reference distances (see :func:`reference_distances`).
    camera : CameraModel or Calibration, optional
        Calibrated intrinsics and distortion for the per-pixel ranges ``d / z``;
        default the recording's own ``/camera`` (nominal: its error grows
        towards the image edges, so calibrate the geometry first).
    options : DistanceOptions, optional
    progress : callable, optional
        Called with the number of track-line frames done.

    Returns
    -------
    DistanceFit

    Raises
    ------
    InputError
        Missing reference distances, mismatched recordings, too few steps.
    """
    from rimproc.calib.distance import CYCLIC_VARIANTS, fit_from_steps
    from rimproc.calib.trackline import aggregate_trackline, ray_z

    opts = options or DistanceOptions()
    kinds = tuple(CYCLIC_VARIANTS) if opts.models is None else tuple(opts.models)
    unknown = [k for k in kinds if k not in CYCLIC_VARIANTS]
    if unknown or not kinds:
        raise input_error(None, f"unknown variant(s) {', '.join(unknown) or '(none given)'}; "
                                f"choose from {', '.join(CYCLIC_VARIANTS)}")
    if opts.wall_mode not in ("fpn", "joint"):
        raise input_error(None, f"wall mode must be 'fpn' or 'joint', got {opts.wall_mode!r}")
    with as_recording(trackline) as rec:
        ref, ref_source = reference_distances(rec, reference)
        cam, cam_source = _camera(rec, camera)
        wall_data, d_wall, wall_source = _wall_data(wall, rec, camera, opts) if wall is not None else (None, None, None)
        data = aggregate_trackline(rec, ref, ray_z(rec.width, rec.height, cam.intrinsics, cam.distortion),
                                   progress=progress, skip_flags=opts.skip_flags)
        if len(np.unique(data.step)) < 2:
            raise input_error(rec.path, "a track line needs valid data at two or more reference distances")
        model = fit_from_steps(data, rec.sensor.modulation_hz, wall=wall_data, reflectivity=opts.reflectivity,
                               kinds=kinds, wall_mode=opts.wall_mode,
                               wall_distance_m=d_wall if wall_data is not None else float("nan"))
        sensor, size, source = rec.sensor.sensor, [rec.width, rec.height], str(rec.path)
    section, arrays = model.to_section()
    section.update({"reference_source": ref_source, "range_source": f"plane d/z, {cam_source}",
                    "wall_distance_m": d_wall})
    inputs = [source] + ([wall_source] if wall_source else []) + \
             ([str(reference)] if isinstance(reference, (str, Path)) else [])
    cal = Calibration.from_sections({"sensor": sensor, "image_size": size, "distance": section,
                                     "provenance": [provenance_entry("calibrate distance", inputs,
                                                                     selected=model.info.get("selected"))]},
                                    arrays)
    return DistanceFit(model, cal, data)
