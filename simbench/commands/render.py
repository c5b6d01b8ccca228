"""simbench render SCENE.yaml -o REC.h5 [--frames N] [--seed S] -- render a scene to raw four-tap data.

Casts a ray through every pixel (k x k sub-rays for mixed pixels, lens
distortion included) against the scene's meshes, feeds range, incidence,
reflectance and LED light to the sensor model, and writes the taps (/raw) with
full ground truth (/truth: range, instance mask, camera pose, sensor truth,
people boxes and positions, LED centres, reference distances). The schema of
scene files is in scenes/README.md.

--frames N keeps the first N frames (for the LED field: the first N stations).
--unit N renders camera unit N of the scene's preset (simbench.units: its own
intrinsics, distortion, cyclic error, fixed pattern, warm-up, reflectivity bias).
--created fixes the root `created` attribute (default: now, or the time given
by the SOURCE_DATE_EPOCH environment variable when it is set, as reproducible
builds do), so the same scene and seed give byte-identical files.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``simbench render``."""
    parser.add_argument("scene", help="scene file (YAML)")
    parser.add_argument("-o", "--output", required=True, help="recording to write (HDF5, written atomically)")
    parser.add_argument("--frames", type=int, default=None,
                        help="render only the first N frames (LED field: stations)")
    parser.add_argument("--seed", type=int, default=None, help="random seed (overrides the scene's)")
    parser.add_argument("--unit", type=int, default=None, metavar="N",
                        help="render camera unit N (>= 0) of the scene's sensor preset instead of the preset itself")
    parser.add_argument("--created", default=None,
                        help="fixed ISO 8601 value of the `created` attribute (reproducible bytes); "
                             "default now, or SOURCE_DATE_EPOCH when set")
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no summary line")


def run(args: argparse.Namespace) -> int:
    """Load, validate and render the scene."""
    import os
    from datetime import datetime, timezone

    from rimproc.errors import input_error
    from rimproc.progress import progress_wanted
    from simbench.render import render_scene
    from simbench.scene import load_scene

    if args.unit is not None and args.unit < 0:
        raise input_error(None, f"--unit must be >= 0, got {args.unit}")
    if args.frames is not None and args.frames < 1:
        raise input_error(None, f"--frames must be at least 1, got {args.frames}")
    created = args.created
    if created is None and os.environ.get("SOURCE_DATE_EPOCH"):
        try:
            epoch = int(os.environ["SOURCE_DATE_EPOCH"])
        except ValueError:
            raise input_error(None, f"SOURCE_DATE_EPOCH must be an integer, got "
                                    f"{os.environ['SOURCE_DATE_EPOCH']!r}") from None
        created = datetime.fromtimestamp(epoch, timezone.utc).isoformat(timespec="seconds")
    from rimproc.commands._outputs import refuse_overwriting_inputs

    refuse_overwriting_inputs(args.output, args.scene)
    scene = load_scene(args.scene)
    out = render_scene(scene, args.output, frames=args.frames, seed=args.seed, created=created,
                       progress=progress_wanted(args.quiet), unit=args.unit)
    if not args.quiet:
        print(f"wrote {out}")
    return 0
