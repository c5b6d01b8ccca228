"""rimproc info REC.h5 [--json] -- summarise a recording.

Prints the sensor, image size, frame count, time span, the datasets with their
shapes, the camera model and where it comes from (nominal, a device's factory
calibration, ...), the acquisition metadata (/meta), whether ground truth is
present and, when the recording has /flags, how many pixels carry each flag. With --json, strict JSON (unknown numbers are null). Exit 2 with one
line when the file is not a valid recording.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``rimproc info``."""
    parser.add_argument("recording", help="recording (HDF5, rim-recording format)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--quiet", action="store_true",
                        help="print nothing: only check that the file is a valid recording (exit 0 or 2)")


def _num(v, unit: str, scale: float = 1.0) -> str:
    return "unknown " + unit.strip() if v is None else f"{v / scale:g} {unit.strip()}"


def run(args: argparse.Namespace) -> int:
    """Print the summary."""
    from rimproc.io import open_recording

    with open_recording(args.recording) as rec:
        info = rec.summary()
    if args.quiet:
        return 0
    if args.json:
        import json
        print(json.dumps(info, indent=2, allow_nan=False))
        return 0
    span = info["time_span_s"]
    print(f"file       {info['file']}")
    print(f"sensor     {info['sensor']}  {info['width']}x{info['height']} px, "
          f"{_num(info['modulation_hz'], 'MHz', 1e6)}, {_num(info['frame_rate_hz'], 'Hz')}")
    print(f"frames     {info['frames']}" + (f"  ({span[0]:.3f} .. {span[1]:.3f} s)" if span else ""))
    print(f"source     {info['source']}" + (f"  scene {info['scene']}" if "scene" in info else ""))
    if info["camera"]:
        c = info["camera"]
        print(f"camera     fx {c['fx']:.2f}  fy {c['fy']:.2f}  cx {c['cx']:.2f}  cy {c['cy']:.2f} "
              f"({info['camera_source']})")
    if info["meta"]:
        print(f"meta       {', '.join(info['meta'])}")
    print(f"truth      {'yes' if info['ground_truth'] else 'no ground truth'}")
    if info["flags"] is not None:
        total = info["frames"] * info["width"] * info["height"]
        print("flags      " + "  ".join(f"{k} {v} ({100.0 * v / total:.3g} %)" for k, v in info["flags"].items()))
    print("datasets")
    for name, shape in info["datasets"].items():
        print(f"  /{name:<28} {shape}")
    return 0
