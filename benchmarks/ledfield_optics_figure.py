"""Figure: object-point precision and centroid error of the LED field as the optics vary.

Reads the last JSON lines of :mod:`benchmarks.ledfield_optics` runs, each
prefixed by a label (``LABEL {json}``, one run a line), and draws the
centroid error of each spot model and the object-point precision (x, y,
depth) per run beside the seed's 1.4 / 1.3 / 1.8 mm and half of them (the
lower edge of the issue's factor-2 band).

Usage: python -m benchmarks.ledfield_optics_figure RUNS.txt -o FIGURE.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

SEED_MM = (1.4, 1.3, 1.8)


def read_runs(path: Path) -> list[tuple[str, dict]]:
    """(label, benchmark JSON) of every line ``LABEL {json}``."""
    runs = []
    for line in Path(path).read_text().splitlines():
        label, _, js = line.partition(" ")
        if js.strip().startswith("{"):
            runs.append((label, json.loads(js)))
    return runs


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", type=Path)
    ap.add_argument("-o", "--output", type=Path, required=True)
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = read_runs(args.runs)
    labels = [r[0] for r in runs]
    x = np.arange(len(runs))
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 5))
    for k, model in enumerate(("centroid", "gaussian", "disc")):
        med = [np.median([s["centroid_rms_px"][model] for s in r["per_seed"].values()]) for _, r in runs]
        a.bar(x + (k - 1) * 0.27, med, 0.27, label=model)
    a.set_yscale("log")
    a.set_xticks(x, labels, rotation=30, ha="right")
    a.set_ylabel("centroid error RMS per axis [px]")
    a.legend(title="spot model")
    for k, axis in enumerate(("x", "y", "depth")):
        vals = [r["object_point_std_mm"]["median"][k] for _, r in runs]
        b.bar(x + (k - 1) * 0.27, vals, 0.27, label=f"{axis}")
        b.axhline(SEED_MM[k], color=f"C{k}", ls="--", lw=1)
        b.axhline(SEED_MM[k] / 2, color=f"C{k}", ls=":", lw=1)
    b.set_yscale("log")
    b.set_xticks(x, labels, rotation=30, ha="right")
    b.set_ylabel("object-point std [mm]")
    b.set_title("dashed: seed paper; dotted: half of it", fontsize=9)
    b.legend(loc="upper left")
    fig.tight_layout()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.output, dpi=90)


if __name__ == "__main__":
    main()
