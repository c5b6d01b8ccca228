"""Point clouds of a recording: one PLY a frame, xyz in metres in the camera frame, amplitude as intensity.

The inverse of the camera model: a pixel's point is its radial distance along
its unit ray, the ray found by undistorting the pixel (:func:`rimproc.camera.pixel_rays`),
so projecting the point with the same model gives the pixel back.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rimproc.calibration import Calibration, CameraModel
from rimproc.errors import input_error
from rimproc.io import as_recording, atomic_directory

__all__ = ["frame_points", "export_ply", "parse_frames"]


def parse_frames(text: str | None, num_frames: int) -> range:
    """Frames ``A-B`` (inclusive, 0-based) or ``A``; None: every frame. InputError when outside the recording."""
    if text is None:
        return range(num_frames)
    try:
        a, _, b = str(text).partition("-")
        lo, hi = int(a), int(b) if b else int(a)
    except ValueError:
        raise input_error(None, f"frames must be A-B or A (0-based), got {text!r}") from None
    if not 0 <= lo <= hi < num_frames:
        raise input_error(None, f"frames {text} outside the recording's 0-{num_frames - 1}")
    return range(lo, hi + 1)


def frame_points(distance_m: np.ndarray, rays: np.ndarray, amplitude: np.ndarray | None = None):
    """Camera-frame points [m] of the valid pixels of one frame, and their intensity.

    Parameters
    ----------
    distance_m : (H, W) float
        Radial distance, NaN (or <= 0) where invalid.
    rays : (H, W, 3) float
        Unit rays of the pixels.
    amplitude : (H, W) float, optional

    Returns
    -------
    points : (n, 3) float32
    intensity : (n,) float32 or None
    """
    d = np.asarray(distance_m, dtype=np.float64)
    ok = np.isfinite(d) & (d > 0)
    pts = (rays[ok] * d[ok, None]).astype(np.float32)
    inten = None if amplitude is None else np.asarray(amplitude, dtype=np.float32)[ok]
    return pts, inten


def export_ply(recording, out_dir, *, frames: str | None = None, calibration=None) -> Path:
    """Write ``out_dir/frame_000000.ply`` and on: one binary PLY (open3d) a frame.

    Parameters
    ----------
    recording : path-like or Recording
        ``/distance`` (or ``/raw``, decoded); ``/amplitude`` becomes the ``intensity`` property.
    out_dir : path-like
        Built in a temporary sibling folder and swapped in whole.
    frames : str, optional
        ``A-B`` (inclusive, 0-based) or ``A``; default every frame. Files keep the frame's index.
    calibration : Calibration or path-like, optional
        Camera model for the rays (default the recording's ``/camera``).

    Returns
    -------
    Path
        ``out_dir``.
    """
    import open3d as o3d

    from rimproc.calib.trackline import read_frames
    from rimproc.camera import pixel_rays

    cal = Calibration.coerce(calibration)
    out = Path(out_dir)
    with as_recording(recording) as rec:
        if cal is not None:
            cal.check_recording(rec)
        cam = cal.camera if cal is not None and cal.camera is not None else CameraModel.from_sensor(rec.sensor)
        if cam is None:
            raise input_error(rec.path, "has no /camera intrinsics; give a calibration with a camera model")
        rays = pixel_rays(rec.width, rec.height, cam.intrinsics, cam.distortion)[:, :, 0, :]
        todo = parse_frames(frames, rec.num_frames)
        with atomic_directory(out) as tmp:
            for i in todo:
                dist, amp, _ = read_frames(rec, i, i + 1)
                pts, inten = frame_points(dist[0], rays, None if amp is None else amp[0])
                pc = o3d.t.geometry.PointCloud()
                pc.point.positions = o3d.core.Tensor(pts.reshape(-1, 3))
                if inten is not None:
                    pc.point.intensity = o3d.core.Tensor(inten.reshape(-1, 1))
                if not o3d.t.io.write_point_cloud(str(tmp / f"frame_{i:06d}.ply"), pc, write_ascii=False):
                    raise input_error(out, f"could not write the point cloud of frame {i}")
    return out
