"""rimproc info REC.h5 -- summarise a recording.

Prints the sensor, image size, frame count, time span, the datasets with their
shapes, the nominal camera and whether ground truth is present. Exit 2 with
one line when the file is not a valid recording.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``rimproc info``."""
    parser.add_argument("recording", help="recording (HDF5, rim-recording format)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def summarise(path) -> dict:
    """Summary of a recording as a plain dict (what ``rimproc info`` prints)."""
    from rimproc.io import open_recording

    with open_recording(path) as rec:
        t = rec.time_s
        out = {
            "file": str(path),
            "sensor": rec.sensor.sensor,
            "width": rec.width,
            "height": rec.height,
            "frames": rec.num_frames,
            "time_span_s": [float(t[0]), float(t[-1])] if rec.num_frames else [],
            "modulation_hz": rec.sensor.modulation_hz,
            "frame_rate_hz": rec.sensor.frame_rate_hz,
            "source": rec.attrs.get("source", ""),
            "datasets": {n: list(rec._h5[n].shape) for n in rec.datasets()},
            "camera": rec.sensor.intrinsics.as_dict() if rec.sensor.intrinsics else None,
            "truth": rec.has_truth,
        }
        for key in ("scene", "scene_kind", "seed"):
            if key in rec.attrs:
                out[key] = rec.attrs[key]
    return out


def run(args: argparse.Namespace) -> int:
    """Print the summary."""
    info = summarise(args.recording)
    if args.json:
        import json
        print(json.dumps(info, indent=2))
        return 0
    span = info["time_span_s"]
    print(f"file       {info['file']}")
    print(f"sensor     {info['sensor']}  {info['width']}x{info['height']} px, "
          f"{info['modulation_hz'] / 1e6:g} MHz, {info['frame_rate_hz']:g} Hz")
    print(f"frames     {info['frames']}" + (f"  ({span[0]:.3f} .. {span[1]:.3f} s)" if span else ""))
    print(f"source     {info['source']}" + (f"  scene {info['scene']}" if "scene" in info else ""))
    if info["camera"]:
        c = info["camera"]
        print(f"camera     fx {c['fx']:.2f}  fy {c['fy']:.2f}  cx {c['cx']:.2f}  cy {c['cy']:.2f} (nominal)")
    print(f"truth      {'yes' if info['truth'] else 'no ground truth'}")
    print("datasets")
    for name, shape in info["datasets"].items():
        print(f"  /{name:<28} {shape}")
    return 0
