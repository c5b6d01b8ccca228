"""The report's view over seeds: each judged metric's values as strip plots beside the baseline's,
the verdict table with its tests, and the honesty of the geometry's sigmas (RMS of error / sigma)."""

from __future__ import annotations

import html

from simbench.bench.report_html import img as _img, png as _png, table as _table

__all__ = ["seeds_section", "baseline_rows"]


def _g(v) -> str:
    return "-" if v is None else format(float(v), ".4g")


def baseline_rows(results: dict, baseline: dict) -> list[list[str]]:
    """Rows of the verdict table: metric, median (n) [95 % CI], baseline median (n), tolerance, better, test, verdict."""
    from simbench.bench.baseline import compare_distributions

    dist = results.get("distributions", {})
    rows = []
    for c in compare_distributions(results, baseline):
        d = dist.get(c.metric, {})
        ci = d.get("ci95_median") or [None, None]
        cur = "missing" if c.value is None else f"{_g(c.value)} (n={c.n_current}) [{_g(ci[0])}, {_g(ci[1])}]"
        test = "medians (one value a side)" if c.test is None else html.escape(str(c.test))
        cls = {"regression": "failed", "improvement": "ok"}.get(c.kind, "na")
        rows.append([html.escape(c.metric), cur, f"{_g(c.baseline)} (n={c.n_baseline})", _g(c.tolerance), c.better,
                     test, f'<span class="{cls}">{c.kind}</span>'])
    return rows


def _strip_figure(scene: str, names: list[str], dist: dict, baseline: dict | None) -> str:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(len(names), 1, figsize=(6.2, 0.62 * len(names) + 0.5), squeeze=False,
                             layout="constrained")
    base = (baseline or {}).get("metrics", {})
    for ax, name in zip(axes[:, 0], names):
        d = dist[name]
        cur = np.asarray(d["values"], dtype=float)
        ax.plot(cur, np.full(cur.size, 0.0), "o", ms=4, color="tab:blue", alpha=0.7, label="this run")
        if d.get("median") is not None:
            ax.plot([d["median"]], [0.0], "|", ms=14, mew=2, color="tab:blue")
        b = base.get(name)
        if b:
            bv = np.asarray(b.get("values") or [b["value"]], dtype=float)
            ax.plot(bv, np.full(bv.size, 1.0), "o", ms=4, color="0.45", alpha=0.7, label="baseline")
            ax.plot([float(np.median(bv))], [1.0], "|", ms=14, mew=2, color="0.45")
            tol = float(b["tolerance"])
            edge = float(np.median(bv)) + (tol if b["better"] == "lower" else -tol)
            ax.axvline(edge, color="tab:red", lw=0.8, ls="--")
        ax.set_ylim(-0.7, 1.7)
        ax.set_yticks([0, 1], ["run", "base"] if b else ["run", ""], fontsize=7)
        ax.tick_params(axis="x", labelsize=7)
        ax.set_title(name.split(".", 1)[1] + f"  ({d['better']} is better)", fontsize=8, loc="left")
    fig.suptitle(f"{scene}: values over seeds (|: median; dashed: baseline median + tolerance)", fontsize=9)
    return _img(_png(fig), f"{scene}: each judged metric at every seed, this run (blue) beside the baseline (grey)")


def seeds_section(results: dict, baseline: dict | None) -> str:
    """HTML: per scene a strip plot of its judged metrics over seeds, and the geometry's error / sigma table."""
    dist = results.get("distributions") or {}
    if not dist:
        return ""
    parts = ["<h2>Over seeds</h2>",
             "<p>Every judged metric at each seed of this run beside the baseline's values. The verdict tests "
             "whether this run is worse than the baseline by more than the tolerance, one-sided (see the "
             "table above).</p>"]
    by_scene: dict[str, list[str]] = {}
    for name in dist:
        by_scene.setdefault(name.split(".", 1)[0], []).append(name)
    for scene, names in by_scene.items():
        names = [n for n in names if dist[n].get("values")]
        if names:
            parts.append(_strip_figure(scene, names, dist, baseline))
    for scene, entry in results.get("scenes", {}).items():
        geo = entry.get("geometry_over_seeds")
        if geo:
            rows = [[html.escape(p), f"{g['rms_error_over_sigma']:.2f}", str(g["n"]),
                     ", ".join(f"{z:+.2f}" for z in g["errors_over_sigma"])] for p, g in geo.items()]
            parts.append(f"<h3>{html.escape(scene)}: honesty of the reported sigmas</h3>"
                         "<p>RMS over seeds of (estimate - true) / reported sigma: 1 when the sigmas are honest, "
                         "above 1 when they are too small.</p>")
            parts.append(_table(["intrinsic", "RMS error / sigma", "seeds", "error / sigma at each seed"], rows))
    return "".join(parts)
