"""The bench report: one self-contained HTML file (tables + base64-embedded PNG plots) and a text summary.

Plots are drawn from what the run left behind: the results sections, the
recordings' ground truth (``/truth/sensor`` cyclic error, FPN, drift; people
positions), the stages' outputs (decode error maps, calibration files, track
CSVs) and every PNG a rimproc stage wrote into its work directory.
"""

from __future__ import annotations

import base64
import csv
import html
import math
from pathlib import Path
from typing import Mapping

from simbench.bench.report_html import img as _img, png as _png, table as _table

__all__ = ["write_report", "summary_table", "summary_rows"]

#: Metrics shown in the summary table, per section (name, label, format).
_SUMMARY = {
    "decode": [("rms_error_m", "rms err [m]", ".4f"), ("precision_m", "precision [m]", ".4f"),
               ("valid_fraction", "valid", ".3f")],
    "distance": [("rms_raw_m", "rms raw [m]", ".4f"), ("rms_corrected_m", "rms corr [m]", ".4f"),
                 ("selection_estimate_m", "est [m]", ".4f"), ("fpn_residual_rms_m", "FPN res [m]", ".4f"),
                 ("precision_m", "precision [m]", ".4f")],
    "warmup": [("stable_after_s_true", "stable true [s]", ".0f"), ("stable_after_s_est", "stable est [s]", ".0f"),
               ("drift_residual_rms_m", "drift res [m]", ".4f")],
    "geometry": [("reprojection_rms_px", "reproj rms [px]", ".3f")],
    "tracking": [("mota", "MOTA", ".3f"), ("idf1", "IDF1", ".3f"), ("hota", "HOTA", ".3f"),
                 ("id_switches", "IDsw", "d"), ("trajectory_rmse_m", "traj rmse [m]", ".3f")],
}


def _fmt(v, spec: str) -> str:
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return "nan"
    try:
        return format(int(v) if spec == "d" else float(v), spec)
    except (TypeError, ValueError):
        return str(v)


def summary_rows(results: dict) -> list[list[str]]:
    """Rows ``[scene, stage, status, metrics]`` of the summary (one per stage run)."""
    rows = []
    for scene, entry in results["scenes"].items():
        if entry["recording"]["status"] != "ok" and not entry["stages"]:
            rows.append([scene, "render", entry["recording"]["status"], entry["recording"].get("reason", "")])
        for label, st in entry["stages"].items():
            if "@" in label and st["status"] == "ok":
                continue  # further seeds: their scores are in the distributions
            section, _, method = label.split("@")[0].partition("/")
            data = entry.get(section, {})
            if method:
                data = data.get(method, {}) if isinstance(data, dict) else {}
            if st["status"] == "ok":
                text = ", ".join(f"{lab} {_fmt(data.get(k), f)}" for k, lab, f in _SUMMARY[section] if k in data)
            else:
                text = st.get("reason", "")
            rows.append([scene, label, st["status"], text])
    return rows


def summary_table(results: dict) -> str:
    """The summary as a fixed-width text table (printed by ``simbench bench``)."""
    rows = [["scene", "stage", "status", "scores"]] + summary_rows(results)
    w = [max(len(r[i]) for r in rows) for i in range(3)]
    lines = []
    for i, r in enumerate(rows):
        lines.append("  ".join(r[j].ljust(w[j]) for j in range(3)) + "  " + r[3])
        if i == 0:
            lines.append("  ".join("-" * w[j] for j in range(3)) + "  " + "-" * 6)
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------------------------


def _figure(nrows=1, ncols=1, size=(5.0, 3.4)):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt.subplots(nrows, ncols, figsize=size, squeeze=False, layout="constrained")


def _map_pair(a, b, titles, label, cmap="coolwarm", symmetric=True):
    import numpy as np

    fig, axes = _figure(1, 2, (8.6, 3.2))
    arrays = [x for x in (a, b) if x is not None]
    finite = np.concatenate([x[np.isfinite(x)].ravel() for x in arrays]) if arrays else np.array([0.0])
    if finite.size == 0:
        finite = np.array([0.0])
    if symmetric:
        lim = float(np.nanpercentile(np.abs(finite), 99)) or 1e-6
        vmin, vmax = -lim, lim
    else:
        vmin, vmax = float(np.nanpercentile(finite, 1)), float(np.nanpercentile(finite, 99))
        vmax = vmax if vmax > vmin else vmin + 1e-6
    for ax, x, t in zip(axes[0], (a, b), titles):
        if x is None:
            ax.set_axis_off()
            ax.set_title(f"{t}: none")
            continue
        im = ax.imshow(x, cmap=cmap, vmin=vmin, vmax=vmax)
        ax.set_title(t, fontsize=9)
        ax.set_xlabel("u [px]")
        ax.set_ylabel("v [px]")
        fig.colorbar(im, ax=ax, label=label, shrink=0.85)
    return fig


def _truth(rec_path, name):
    """A dataset of a recording's truth (None when absent or unreadable)."""
    from rimproc.errors import InputError
    from rimproc.io import open_recording

    if rec_path is None:
        return None
    try:
        with open_recording(rec_path) as rec:
            return rec.read(name) if f"{name}" in rec.datasets() else None
    except InputError:
        return None


def _calibration_array(cal_path, *needles):
    """First array of a calibration's sidecar whose name contains every needle."""
    from rimproc.calibration import read_calibration
    from rimproc.errors import InputError

    if cal_path is None or not Path(cal_path).is_file():
        return None
    try:
        cal = read_calibration(cal_path)
    except InputError:
        return None
    for k, v in cal.arrays.items():
        if all(n in k.lower() for n in needles):
            return v
    return None


def _decode_figures(entry, art, out_dir: Path) -> list[str]:
    import numpy as np

    maps = art.get("maps")
    if not maps or not (out_dir / maps).is_file():
        return []
    with np.load(out_dir / maps) as z:
        err, std = z["mean_error_m"], z["std_m"]
    fig, axes = _figure(1, 1, (4.6, 3.2))
    lim = float(np.nanpercentile(np.abs(err), 99)) * 1e3 if np.isfinite(err).any() else 1.0
    im = axes[0, 0].imshow(err * 1e3, cmap="coolwarm", vmin=-lim, vmax=lim)
    axes[0, 0].set_title("mean error, decoded - true [mm]", fontsize=9)
    axes[0, 0].set_xlabel("u [px]")
    axes[0, 0].set_ylabel("v [px]")
    fig.colorbar(im, ax=axes[0, 0], label="mm")
    figs = [_img(_png(fig), "Decoded distance minus true range, mean over frames (systematic error map)")]
    fig, axes = _figure(1, 1, (4.6, 3.2))
    im = axes[0, 0].imshow(std * 1e3, cmap="viridis")
    axes[0, 0].set_title("single-frame std of decoded distance [mm]", fontsize=9)
    axes[0, 0].set_xlabel("u [px]")
    axes[0, 0].set_ylabel("v [px]")
    fig.colorbar(im, ax=axes[0, 0], label="mm")
    figs.append(_img(_png(fig), f"Precision map (median {entry['decode'].get('precision_m', float('nan')) * 1e3:.2f} mm)"))
    return figs


def _distance_figures(entry, art, rec, out_dir) -> list[str]:
    import numpy as np

    figs = []
    sec = entry.get("distance", {})
    per = np.asarray(sec.get("per_distance") or [], dtype=float)
    cyc = _truth(rec, "truth/sensor/cyclic_error_m")
    if per.size or cyc is not None:
        fig, axes = _figure(1, 1, (6.4, 4.2))
        ax = axes[0, 0]
        if cyc is not None:
            ax.plot(cyc[:, 0], cyc[:, 1] * 1e3, color="0.6", lw=1, label="true cyclic error at the pixel's range")
            steps = _image_mean_truth(rec, cyc, per[:, 0]) if per.size else None
            if steps is not None:
                ax.plot(per[:, 0], steps * 1e3, "k--", lw=1,
                        label="true cyclic error, mean over the image at each step")
        raw = np.asarray(sec.get("per_distance_raw_mean_m") or [], dtype=float)
        if per.size and raw.shape == (per.shape[0],):
            ax.plot(per[:, 0], raw * 1e3, "s", ms=3, color="tab:red", label="raw, held-out: mean error (with FPN mean and amplitude term)")
        if per.size:
            ax.errorbar(per[:, 0], per[:, 1] * 1e3, yerr=per[:, 2] * 1e3, fmt="o-", ms=3, capsize=2,
                        label="corrected, held-out: mean error +/- std")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlabel("reference distance [m]")
        ax.set_ylabel("error [mm]")
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2)
        figs.append(_img(_png(fig), "Cyclic (systematic) distance error against distance"))
    fpn_true = _truth(rec, "truth/sensor/fpn_m")
    fpn_est = _calibration_array(art.get("calibration") and out_dir / art["calibration"], "fpn")
    if fpn_true is not None or fpn_est is not None:
        fig = _map_pair(None if fpn_true is None else fpn_true * 1e3, None if fpn_est is None else fpn_est * 1e3,
                        ("true FPN [mm]", "estimated FPN [mm]"), "mm")
        figs.append(_img(_png(fig), "Fixed-pattern noise: truth and calibration"))
    return figs


def _image_mean_truth(rec, cyc, distances_m):
    """Mean over pixels of the true cyclic error at each pixel's true range, per track-line step.

    A step's pixels see the plate at ranges ``d / cos(theta)`` (up to ~15 % beyond the
    perpendicular distance ``d`` in the corners), so the image mean of the error is the
    cyclic curve smeared over that span, which is what the per-step means measure.
    """
    import numpy as np

    from rimproc.errors import InputError
    from rimproc.io import open_recording

    try:
        with open_recording(rec) as r:
            if not r.has_truth or "reference_distance_m" not in r.truth or "range_m" not in r.truth:
                return None
            ref = r.read("truth/reference_distance_m")
            out = np.full(len(distances_m), np.nan)
            for i, d in enumerate(distances_m):
                idx = np.flatnonzero(np.isclose(ref, d, atol=1e-3))
                if idx.size:
                    rng_m = r.read("truth/range_m", int(idx[0]))
                    ok = np.isfinite(rng_m)
                    out[i] = np.interp(rng_m[ok], cyc[:, 0], cyc[:, 1]).mean() if ok.any() else np.nan
            return out
    except InputError:
        return None


def _warmup_figures(entry, art, rec) -> list[str]:
    import numpy as np

    drift = _truth(rec, "truth/sensor/drift_m")
    if drift is None:
        return []
    sec = entry.get("warmup", {})
    fig, axes = _figure(1, 1, (6.4, 3.4))
    ax = axes[0, 0]
    ax.plot(np.asarray(drift)[:, 0] / 60, np.asarray(drift)[:, 1] * 1e3, label="true drift (sensor model)")
    for key, style in (("stable_after_s_true", "--"), ("stable_after_s_est", ":")):
        v = sec.get(key)
        if isinstance(v, (int, float)) and math.isfinite(v):
            ax.axvline(v / 60, ls=style, color="k", label=key.replace("_", " "))
    ax.set_xlabel("time since power-on [min]")
    ax.set_ylabel("distance offset [mm]")
    ax.legend(fontsize=8)
    return [_img(_png(fig), "Warm-up drift and the stable time")]


def _read_trajectories(path: Path):
    """Tracker 3D trajectories: {id: (frames, xyz)} from a CSV with id and x/y/z columns."""
    import numpy as np

    if not path.is_file():
        return {}
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return {}
    keys = {k.lower().strip(): k for k in rows[0]}
    idk = next((keys[k] for k in ("id", "track_id", "track") if k in keys), None)
    cols = [next((keys[k] for k in (f"{c}_m", c, f"{c}_world_m") if k in keys), None) for c in "xyz"]
    if idk is None or None in cols[:2]:
        return {}
    out: dict = {}
    for r in rows:
        try:
            out.setdefault(r[idk], []).append([float(r[c]) for c in cols if c is not None])
        except ValueError:
            continue
    return {k: np.asarray(v) for k, v in out.items()}


def _tracking_figures(entry, stages, rec, out_dir) -> list[str]:
    truth = _truth(rec, "truth/people/position_m")
    figs = []
    for label, st in stages.items():
        if not label.startswith("tracking/") or st["status"] != "ok":
            continue
        tracks = _read_trajectories(out_dir / st["artifacts"]["tracks"] / "trajectories_3d.csv")
        if truth is None and not tracks:
            continue
        fig, axes = _figure(1, 1, (5.2, 4.2))
        ax = axes[0, 0]
        if truth is not None:
            for j in range(truth.shape[1]):
                ax.plot(truth[:, j, 0], truth[:, j, 1], "k-", lw=2, alpha=0.35,
                        label="truth (body centre)" if j == 0 else None)
        for i, (tid, xyz) in enumerate(sorted(tracks.items())):
            ax.plot(xyz[:, 0], xyz[:, 1], ".-", ms=2, lw=0.8, label=f"track {tid}" if i < 8 else None)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x world [m]")
        ax.set_ylabel("y world [m]")
        ax.legend(fontsize=7)
        figs.append(_img(_png(fig), f"Trajectories against truth, top view ({label.split('/')[1]})"))
    return figs


def _stage_pngs(stages, out_dir: Path) -> list[str]:
    """Every PNG a rimproc stage wrote (its --plots and track plots), embedded as is."""
    figs = []
    for label, st in stages.items():
        if st["status"] != "ok":
            continue
        seen = set()
        for rel in st.get("artifacts", {}).values():
            root = out_dir / rel
            base = root if root.is_dir() else root.parent
            for png in sorted(base.rglob("*.png")):
                if png in seen:
                    continue
                seen.add(png)
                figs.append(_img(base64.b64encode(png.read_bytes()).decode(),
                                 f"{label}: {png.relative_to(out_dir / 'work').as_posix()} (from rimproc)"))
    return figs


def _tracking_bars(results) -> str | None:
    import numpy as np

    labels, vals = [], []
    for scene, e in results["scenes"].items():
        for method, sec in (e.get("tracking") or {}).items():
            labels.append(f"{scene}\n{method}")
            vals.append([sec.get(k, np.nan) if sec.get(k) is not None else np.nan for k in ("mota", "idf1", "hota")])
    if not labels:
        return None
    vals = np.asarray(vals, dtype=float)
    fig, axes = _figure(1, 1, (max(5.0, 1.1 * len(labels) + 2), 3.4))
    ax = axes[0, 0]
    x = np.arange(len(labels))
    for i, name in enumerate(("MOTA", "IDF1", "HOTA")):
        ax.bar(x + (i - 1) * 0.27, vals[:, i], 0.27, label=name)
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylim(min(0.0, float(np.nanmin(vals)) if np.isfinite(vals).any() else 0.0), 1.0)
    ax.axhline(0, color="k", lw=0.5)
    ax.legend(fontsize=8)
    return _img(_png(fig), "MOTA / IDF1 / HOTA per scene and method")


def _timing_bars(results) -> str | None:
    import numpy as np

    scenes = list(results["scenes"])
    stages = sorted({k for e in results["scenes"].values() for k in e["timing"]})
    if not stages:
        return None
    fig, axes = _figure(1, 1, (max(5.0, 0.8 * len(scenes) + 3), 3.4))
    ax = axes[0, 0]
    bottom = np.zeros(len(scenes))
    for st in stages:
        v = np.array([results["scenes"][s]["timing"].get(st, 0.0) for s in scenes])
        if not v.any():
            continue
        ax.bar(scenes, v, bottom=bottom, label=st)
        bottom += v
    ax.set_ylabel("seconds")
    ax.tick_params(axis="x", labelrotation=45, labelsize=7)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return _img(_png(fig), "Timings per scene (render and each stage's steps; cached renders take 0 s)")


def _sensor_model_figures(recordings: Mapping[str, str]) -> list[str]:
    """The true cyclic-error curve of each sensor preset the suite used (simbench.sensor_plots)."""
    import tempfile

    from rimproc.errors import InputError
    from rimproc.io import open_recording

    try:
        from simbench.sensor import PRESETS
        from simbench.sensor_plots import plot_cyclic_error
    except ImportError:
        return []
    names = set()
    for rec in recordings.values():
        if rec is None:
            continue
        try:
            with open_recording(rec) as r:
                names.add(str(r.attrs["sensor"]).upper().replace("-", ""))
        except InputError:
            continue
    figs = []
    with tempfile.TemporaryDirectory() as d:
        for name in sorted(n for n in names if n in PRESETS):
            png = plot_cyclic_error(PRESETS[name], Path(d) / f"{name}.png")
            figs.append(_img(base64.b64encode(Path(png).read_bytes()).decode(),
                             f"{name}: the sensor model's cyclic error (truth; simbench.sensor_plots)"))
    return figs


# ---------------------------------------------------------------------------------------------
# HTML
# ---------------------------------------------------------------------------------------------
_CSS = """
body{font-family:system-ui,sans-serif;margin:24px;max-width:1150px;color:#222}
table{border-collapse:collapse;margin:8px 0 16px}td,th{border:1px solid #ccc;padding:3px 8px;font-size:13px}
th{background:#f0f0f0}span{white-space:nowrap}.ok{color:#060}.failed{color:#b00;font-weight:bold}.na{color:#888}
.pass{background:#dfd;padding:8px}.fail{background:#fdd;padding:8px}
figure{display:inline-block;margin:6px;vertical-align:top}figcaption{font-size:12px;color:#555;max-width:560px}
img{max-width:560px}h2{border-bottom:1px solid #ccc;margin-top:28px}code{font-size:12px}
"""


def _more_seeds(entry: dict) -> str:
    seeds = entry.get("seeds") or []
    return f" (figures and tables; {len(seeds)} seeds in all: {seeds[0]}..{seeds[-1]})" if len(seeds) > 1 else ""


def _status_cell(s: str) -> str:
    cls = {"ok": "ok", "failed": "failed"}.get(s, "na")
    return f'<span class="{cls}">{html.escape(s)}</span>'


def _section_table(name, data) -> str:
    rows = []
    for k, v in data.items():
        if isinstance(v, dict) and {"est", "true"} & set(v):
            rows.append([html.escape(k), *(_fmt(v.get(x), ".6g") for x in ("est", "std", "true"))])
        elif isinstance(v, (int, float)) or v is None:
            rows.append([html.escape(k), _fmt(v, ".6g"), "", ""])
        elif isinstance(v, str):
            rows.append([html.escape(k), html.escape(v), "", ""])
    return _table([name, "value / est", "std", "true"], rows) if rows else ""


def write_report(out_dir, results: dict, run_info: Mapping, baseline: dict | None = None,
                 recordings: Mapping[str, str] | None = None) -> Path:
    """Write ``out_dir/report.html`` (atomically) and return its path.

    Parameters
    ----------
    out_dir : path-like
        The bench output directory (artifact paths in ``results`` are relative to it).
    results : dict
        ``results.json`` content.
    run_info : mapping
        Verdict, regressions, failures, executor, code version, wall time.
    baseline : dict, optional
        The baseline judged against (its values are shown beside the results).
    recordings : mapping of scene name to recording path, optional
        Where the truth plots read from.
    """
    from rimproc.io import atomic_output

    out_dir = Path(out_dir)
    recordings = recordings or {}
    parts = [f"<h1>rim bench: suite {html.escape(str(results['suite']))}</h1>"]
    regs, fails = run_info.get("regressions", []), run_info.get("failures", [])
    if run_info.get("updated_baseline"):
        verdict = '<p class="pass">Baseline updated from this run.</p>'
    elif regs or fails:
        items = "".join(f"<li>{html.escape(x)}</li>" for x in [*(f"regression {r}" for r in regs),
                                                                 *(f"failed stage {f}" for f in fails)])
        verdict = f'<div class="fail"><b>FAIL</b><ul>{items}</ul></div>'
    else:
        verdict = f'<p class="pass"><b>PASS</b>{"" if baseline else " (no baseline to compare with)"}</p>'
    parts.append(verdict)
    parts.append(f"<p>code version <code>{html.escape(str(run_info.get('code_version')))}</code>, executor "
                 f"{html.escape(str(run_info.get('executor')))}, wall time {run_info.get('wall_s', 0):.1f} s</p>")
    parts.append("<h2>Summary</h2>")
    parts.append(_table(["scene", "stage", "status", "scores / reason"],
                        [[html.escape(r[0]), html.escape(r[1]), _status_cell(r[2]), html.escape(r[3])]
                         for r in summary_rows(results)]))
    if baseline:
        from simbench.bench.report_seeds import baseline_rows

        parts.append("<h2>Against the baseline</h2>")
        parts.append(_table(["metric", "median (n) [95 % CI]", "baseline", "tolerance", "better", "test", "verdict"],
                            baseline_rows(results, baseline)))
    overview = [f for f in (_tracking_bars(results), _timing_bars(results)) if f]
    if overview:
        parts.append("<h2>Overview</h2>" + "".join(overview))
    from simbench.bench.report_seeds import seeds_section

    parts.append(seeds_section(results, baseline))
    models = _sensor_model_figures(recordings)
    if models:
        parts.append("<h2>Sensor models</h2>" + "".join(models))
    for scene, entry in results["scenes"].items():
        parts.append(f"<h2>{html.escape(scene)}</h2><p>scene <code>{html.escape(str(entry['scene']))}</code>, "
                     f"seed {entry['seed']}{_more_seeds(entry)}, frames {entry['frames'] if entry['frames'] else 'all'}</p>")
        st_rows = [[html.escape(k), _status_cell(v["status"]), html.escape(v.get("reason", ""))]
                   for k, v in entry["stages"].items()]
        parts.append(_table(["stage", "status", "reason"], st_rows))
        for sec in ("decode", "distance", "warmup", "geometry"):
            if isinstance(entry.get(sec), dict):
                parts.append(_section_table(sec, entry[sec]))
        for method, sec in (entry.get("tracking") or {}).items():
            parts.append(_section_table(f"tracking ({method})", sec))
        rec = recordings.get(scene)
        figs: list[str] = []
        st = {k: v for k, v in entry["stages"].items() if "@" not in k}  # figures of the first seed
        for label, s in st.items():
            if s["status"] != "ok":
                continue
            art = s.get("artifacts", {})
            if label == "decode":
                figs += _decode_figures(entry, art, out_dir)
            elif label == "distance":
                figs += _distance_figures(entry, art, rec, out_dir)
            elif label == "warmup":
                figs += _warmup_figures(entry, art, rec)
        figs += _tracking_figures(entry, st, rec, out_dir)
        figs += _stage_pngs(st, out_dir)
        parts.extend(figs)
        if entry["timing"]:
            rows = [[html.escape(k), f"{v:.2f}"] for k, v in entry["timing"].items()]
            rows += [[html.escape(f"{lab}: {k}"), f"{v:.2f}"] for lab, steps in entry.get("timing_steps", {}).items()
                     for k, v in steps.items()]
            parts.append(_table(["timing", "s"], rows))
    doc = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>rim bench {html.escape(str(results['suite']))}"
           f"</title><style>{_CSS}</style></head><body>{''.join(parts)}</body></html>")
    path = out_dir / "report.html"
    with atomic_output(path) as tmp:
        Path(tmp).write_text(doc)
    return path
