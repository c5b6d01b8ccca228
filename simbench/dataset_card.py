"""The card and the truth files of a calibration benchmark dataset (``simbench generate --units``).

``DIR/README.md`` says what is inside, how it was made, the unit distribution,
the split and the licence; ``DIR/truth/<unit>.yaml`` (+ ``.npz``) holds each
unit's true camera and distance model as a rim CAL.yaml
(:func:`simbench.unit_truth.truth_calibration`). Both are rewritten only when
their content changes, so a resumed or repeated run leaves them as they are.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from rimproc.atomic import atomic_output
from simbench.units import DEFAULT_DISTRIBUTION, unit_label

__all__ = ["write_unit_truths", "write_card", "write_baselines", "card_text", "LICENCE", "BASELINES_MARK"]

#: Licence of the generated data (the recordings are made by this software from its own scene files).
LICENCE = "CC-BY-4.0 (Creative Commons Attribution 4.0 International)"

#: Line of the card under which ``simbench score-dataset`` baselines are kept (see README).
BASELINES_MARK = "## Baselines"


def _same_calibration(path: Path, cal) -> bool:
    """Whether the calibration file at ``path`` already holds ``cal``'s sections and arrays."""
    from rimproc.calibration import Calibration

    if not path.is_file():
        return False
    try:
        old = Calibration.read(path)
    except Exception:  # noqa: BLE001 - a damaged truth file is rewritten
        return False
    if old.data != cal.data or set(old.arrays) != set(cal.arrays):
        return False
    return all(np.array_equal(old.arrays[k], cal.arrays[k]) for k in cal.arrays)


def write_unit_truths(out_dir, truths: dict) -> dict:
    """Write ``truth/<unit>.yaml`` for each unit -> true SensorModel; returns unit label -> relative path."""
    from simbench.unit_truth import truth_calibration

    folder = Path(out_dir) / "truth"
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for unit, sensor in sorted(truths.items()):
        label = unit_label(unit)
        path = folder / f"{label}.yaml"
        cal = truth_calibration(sensor, unit)
        if not _same_calibration(path, cal):
            cal.write(path)
        out[label] = f"truth/{label}.yaml"
    return out


def _distribution_table() -> str:
    rows = "\n".join(f"| `{k}` | {v:g} |" for k, v in DEFAULT_DISTRIBUTION.as_dict().items())
    return ("| spread (`simbench.units.UnitDistribution`) | value |\n| --- | --- |\n" + rows)


def _scale_text(manifest: dict) -> str:
    """Throughput of the run that wrote the manifest (when it rendered something)."""
    run = manifest.get("last_run") or {}
    if not run.get("rendered") or not run.get("wall_s"):
        return ""
    w = f", {run['workers']} workers" if run.get("workers") else ""
    return (f"\nThe last run rendered {run['rendered']} of them ({run['bytes_rendered'] / 1e6:.1f} MB) in "
            f"{run['wall_s']:.0f} s on {run['executor']}{w}: {run['rendered'] / run['wall_s']:.4f} recordings/s, "
            f"{run['bytes_rendered'] / 1e6 / run['wall_s']:.3f} MB/s ({run['skipped']} were done before). A "
            f"worker holds one recording's frame at a time (frames are appended as they are rendered).\n")


def card_text(suite, manifest: dict, baselines: str = "") -> str:
    """The dataset card (Markdown) of a manifest written by ``simbench generate --units``."""
    items = manifest["items"]
    units = sorted({e["unit"] for e in items})
    per_scene = Counter((e["scene"], e["split"]) for e in items)
    total_mb = sum(e["bytes"] for e in items) / 1e6
    scenes = "\n".join(f"| `{name}` | {split} | {n // max(len(units), 1)} |"
                       for (name, split), n in sorted(per_scene.items(), key=lambda x: (x[0][1], x[0][0])))
    seeds = manifest["seeds"]
    seeds_text = f"{seeds[0]}-{seeds[1]}" if len(seeds) == 2 else ",".join(map(str, seeds))
    u = manifest["units"]
    units_text = f"{u[0]}-{u[1]}" if len(u) == 2 else ",".join(map(str, u))
    return f"""# Calibration benchmark dataset: suite `{suite.name}`

Simulated time-of-flight recordings (four-tap raw data with ground truth) of {len(units)} camera
units, made by simbench {manifest['software_version']} (code version `{manifest['code_version']}`)
from the suite `{Path(suite.path).name}`:

    simbench generate {Path(suite.path).name} --units {units_text} --seeds {seeds_text} -o DIR

{len(items)} recordings, {total_mb:.1f} MB ({total_mb / max(len(units), 1):.1f} MB a unit).
{_scale_text(manifest)}

## What is inside

* `unitNNNN/<scene>/<scene>_seedNNNNN.h5`: one recording (rim HDF5 format, `/raw` taps, `/meta`,
  `/truth`) per unit, scene and seed. `/truth/sensor` holds the unit's true parameters; the root
  attribute `unit` its number.
* `truth/unitNNNN.yaml` (+ `.npz`): the unit's true camera model (intrinsics, Brown-Conrady
  distortion) and distance model (cyclic-error table, FPN map, reflectivity term, warm-up) as a
  rim CAL.yaml. `simbench score-dataset DIR --calibrations DIR/truth` scores it with zero
  camera-model errors.
* `manifest.json`: every recording with its unit, split, scene, seed, size and sha256.

## Split

A calibration method may fit on the `fit` recordings; it is scored on the `heldout` ones
(rendered at seed + 1000, never sharing the fit recordings' noise) and on the unit's truth.

| scene | split | recordings a unit |
| --- | --- | --- |
{scenes}

## How the units differ

Each unit is one draw of `simbench.units.draw_unit(preset, unit)` around the suite's sensor
preset: focal length, principal point, distortion k1/k2/p1/p2, the cyclic error's harmonic
amplitudes and phases, the FPN pattern (a new random map a unit) and scale, PRNU, warm-up
amplitude and time constant, reflectivity bias. The laws and their sources are in the
`simbench.units` module documentation; the spreads:

{_distribution_table()}

## Scoring a calibrator

Put one calibration a unit, named after the unit (`unit0000.yaml`, `.yml` or `.json`), in a
folder, as rim CAL.yaml, OpenCV FileStorage (`camera_matrix`, `distortion_coefficients`) or ROS
`camera_info` YAML, then

    simbench score-dataset DIR --calibrations CALS_DIR -o SCORES.json

## Licence

{LICENCE}. The scene files, the simulator and its presets are those of the rim project.
{baselines}"""


def write_card(out_dir, suite, manifest: dict) -> Path:
    """Write ``DIR/README.md`` (atomically; kept as it is when unchanged, baselines section included)."""
    path = Path(out_dir) / "README.md"
    baselines = ""
    if path.is_file():
        old = path.read_text()
        if BASELINES_MARK in old:
            baselines = "\n" + old[old.index(BASELINES_MARK):]
    text = card_text(suite, manifest, baselines)
    if path.is_file() and path.read_text() == text:
        return path
    with atomic_output(path) as tmp:
        tmp.write_text(text)
    return path


def write_baselines(out_dir, table: str, commands: str = "") -> Path:
    """Put ``table`` (Markdown) under the card's :data:`BASELINES_MARK` heading, replacing an older one."""
    path = Path(out_dir) / "README.md"
    text = path.read_text() if path.is_file() else ""
    if BASELINES_MARK in text:
        text = text[:text.index(BASELINES_MARK)].rstrip("\n") + "\n"
    text += f"\n{BASELINES_MARK}\n\n{commands}{table}"
    with atomic_output(path) as tmp:
        tmp.write_text(text)
    return path
