"""Small valid input files (recording, calibration, POINTS.json) that the reliability tests mutate."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tests.support.helpers import small_sensor, synth_taps


def write_valid_recording(path: Path, frames: int = 3) -> Path:
    """A small valid raw recording (sensor TEST, 8x6, ``frames`` frames, a plane at 1-2 m)."""
    from rimproc.io import RecordingWriter

    sensor = small_sensor()
    d = np.linspace(1.0, 2.0, 48).reshape(6, 8)
    phase = 4 * np.pi * 20e6 * d / 299_792_458.0
    taps = np.round(synth_taps(phase, 2000.0, 20000.0)).astype(np.uint16)
    with RecordingWriter(path, sensor, attrs={"created": "2020-01-01T00:00:00+00:00"}) as w:
        for i in range(frames):
            w.append([0.1 * i], {"raw": taps[None]})
    return path


def valid_calibration(path: Path) -> Path:
    """A calibration for :func:`write_valid_recording`: intrinsics, a harmonic distance model, warm-up."""
    from rimproc.calib.distance.models import CyclicModel, DistanceCalibration
    from rimproc.calib.warmup import ExpDrift, WarmupModel
    from rimproc.calibration import Calibration

    path.parent.mkdir(parents=True, exist_ok=True)
    cyc = CyclicModel("harmonic", {"modulation_hz": 20e6, "orders": [1, 2], "cos_m": [0.01, 0.002],
                                   "sin_m": [-0.02, 0.001], "offset_m": 0.01, "slope": 0.001}, (0.5, 7.0))
    dist_sec, arrays = DistanceCalibration(cyc, np.zeros((6, 8)), None, 20e6, {}).to_section()
    warm = WarmupModel(ExpDrift(0.0, 0.01, 600.0), None).as_section()
    s = small_sensor()
    secs = {"sensor": "TEST", "image_size": [8, 6], "intrinsics": s.intrinsics.as_dict(),
            "distortion": s.distortion.as_dict(), "distance": dist_sec, "warmup": warm}
    Calibration.from_sections(secs, arrays).write(path)
    return path


def valid_points(num_stations: int = 6, seed: int = 3) -> dict:
    """A POINTS.json document of a synthetic LED-board network."""
    from rimproc.calib.bundle.observations import observations_to_mapping
    from tests.support.bundle_synth import synthetic_network

    net = synthetic_network(np.random.default_rng(seed), num_stations=num_stations)
    return observations_to_mapping(net.observations)
