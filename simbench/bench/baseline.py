"""Baselines and the verdict: judged metrics of a results document against stored distributions.

A baseline (``scenes/baseline.json``) holds judged metrics as
``"<scene>.<section>[.<method>].<metric>": {"value", "values", "seeds", "tolerance", "better"}``
(see :data:`METRICS`): ``value`` is the median, ``values`` the metric at each of ``seeds``
(older baselines have ``value`` only). Derived metrics are ``<param>_abs_error``
(geometry, ``|est - true|``) and ``stable_after_abs_error_s`` (warm-up).

The verdict (:func:`compare_distributions`): a metric regresses when its
current values are worse than the baseline's by more than the tolerance
under the one-sided test of :mod:`simbench.bench.stats` (Wilcoxon signed-rank
paired by seed when both ran at the same seeds, Mann-Whitney U otherwise) at
level :data:`~simbench.bench.stats.VERDICT_LEVEL`; with a single value on
either side, when the median is worse by more than the tolerance. It
improves when the current values are better (no tolerance) under the mirror test.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

from rimproc.errors import input_error
from rimproc.io import atomic_output

__all__ = ["MetricSpec", "METRICS", "Regression", "Comparison", "flatten_metrics", "compare_baseline",
           "compare_distributions", "compare_results", "make_baseline", "metric_spec", "load_baseline",
           "write_baseline", "write_json"]


def _json_safe(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if hasattr(obj, "item") and hasattr(obj, "dtype"):
        return _json_safe(obj.item()) if getattr(obj, "ndim", 0) == 0 else _json_safe(obj.tolist())
    return obj


def write_json(path: str | os.PathLike, obj) -> None:
    """Write JSON atomically (non-finite floats as null)."""
    with atomic_output(path) as tmp:
        Path(tmp).write_text(json.dumps(_json_safe(obj), indent=2, sort_keys=False) + "\n")


@dataclass(frozen=True)
class MetricSpec:
    """How a metric is judged: which direction is better and the default tolerance.

    The tolerance of a new baseline entry is ``max(abs_tol, rel_tol * |value|)``.
    """

    better: str  # "lower" or "higher"
    abs_tol: float
    rel_tol: float = 0.1


#: section -> metric -> how it is judged. Only these enter a baseline.
METRICS: dict[str, dict[str, MetricSpec]] = {
    "decode": {"rms_error_m": MetricSpec("lower", 0.002), "valid_fraction": MetricSpec("higher", 0.01, 0.0),
               "precision_m": MetricSpec("lower", 0.001)},
    # tolerances of what matters to a user (the seed paper's mm level); the test over seeds handles the noise
    "distance": {"rms_corrected_m": MetricSpec("lower", 0.0005), "max_abs_corrected_m": MetricSpec("lower", 0.0015),
                 "fpn_residual_rms_m": MetricSpec("lower", 0.0005)},
    "warmup": {"drift_residual_rms_m": MetricSpec("lower", 0.001),
               "stable_after_abs_error_s": MetricSpec("lower", 60.0)},
    "geometry": {"reprojection_rms_px": MetricSpec("lower", 0.02),
                 **{f"{p}_abs_error": MetricSpec("lower", tol) for p, tol in
                    (("fx", 0.5), ("fy", 0.5), ("cx", 0.5), ("cy", 0.5),
                     ("k1", 0.01), ("k2", 0.01), ("p1", 0.001), ("p2", 0.001))}},
    "tracking": {"mota": MetricSpec("higher", 0.02, 0.0), "idf1": MetricSpec("higher", 0.02, 0.0),
                 "hota": MetricSpec("higher", 0.02, 0.0), "id_switches": MetricSpec("lower", 1.0, 0.2),
                 "trajectory_rmse_m": MetricSpec("lower", 0.02)},
}


def _num(v) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v)


def _section_metrics(section: str, data: dict) -> dict[str, float]:
    """The judged metrics of one result section, with derived errors (geometry, warm-up)."""
    out: dict[str, float] = {}
    for name in METRICS[section]:
        v = _num(data.get(name))
        if v is not None:
            out[name] = v
    if section == "geometry":
        for p in ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"):
            d = data.get(p)
            if isinstance(d, dict) and _num(d.get("est")) is not None and _num(d.get("true")) is not None:
                out[f"{p}_abs_error"] = abs(float(d["est"]) - float(d["true"]))
    if section == "warmup":
        a, b = _num(data.get("stable_after_s_est")), _num(data.get("stable_after_s_true"))
        if a is not None and b is not None:
            out["stable_after_abs_error_s"] = abs(a - b)
    return out


def flatten_metrics(results: dict) -> dict[str, float]:
    """Judged metrics of a results document as ``{"<scene>.<section>[.<method>].<metric>": value}``."""
    flat: dict[str, float] = {}
    for scene, entry in results.get("scenes", {}).items():
        for section in METRICS:
            data = entry.get(section)
            if not isinstance(data, dict):
                continue
            if section == "tracking":
                for method, sub in data.items():
                    if isinstance(sub, dict):
                        for m, v in _section_metrics(section, sub).items():
                            flat[f"{scene}.tracking.{method}.{m}"] = v
            else:
                for m, v in _section_metrics(section, data).items():
                    flat[f"{scene}.{section}.{m}"] = v
    return flat


def metric_spec(metric_path: str) -> MetricSpec:
    """How ``"<scene>.<section>[.<method>].<metric>"`` is judged."""
    parts = metric_path.split(".")
    return METRICS[parts[1]][parts[-1]]


_spec_of = metric_spec


@dataclass(frozen=True)
class Regression:
    """One metric worse than its baseline by more than its tolerance (or gone); ``test`` when it was tested."""

    metric: str
    baseline: float
    value: float | None
    tolerance: float
    better: str
    test: object = None  # simbench.bench.stats.TestResult

    def __str__(self) -> str:
        if self.value is None or not math.isfinite(self.value):
            return f"{self.metric}: missing (baseline {self.baseline:.6g})"
        text = (f"{self.metric}: {self.value:.6g} vs baseline {self.baseline:.6g} "
                f"({self.better} is better, tolerance {self.tolerance:.3g})")
        return text + (f"; {self.test}" if self.test is not None else "")


@dataclass(frozen=True)
class Comparison:
    """Two distributions of one metric compared: ``kind`` is "regression", "improvement" or "same"."""

    metric: str
    kind: str
    baseline: float | None
    value: float | None
    tolerance: float
    better: str
    n_baseline: int
    n_current: int
    test: object = None  # simbench.bench.stats.TestResult, None without one

    def __str__(self) -> str:
        if self.value is None:
            return f"{self.metric}: missing (baseline median {self.baseline:.6g})"
        how = f"; {self.test}" if self.test is not None else "; one value a side, medians compared"
        return (f"{self.metric}: median {self.value:.6g} (n={self.n_current}) vs {self.baseline:.6g} "
                f"(n={self.n_baseline}), {self.better} is better, tolerance {self.tolerance:.3g}{how}")

    def as_regression(self) -> Regression:
        return Regression(self.metric, self.baseline, self.value, self.tolerance, self.better, self.test)


def _read_json(path: Path, kind: str):
    """The JSON document in ``path`` (InputError naming the file when it is missing or not JSON)."""
    if not path.is_file():
        raise input_error(path, f"no such {kind} file")
    try:
        return json.loads(path.read_text())
    except ValueError as exc:
        raise input_error(path, f"not valid JSON ({exc})") from None


def load_baseline(path: str | os.PathLike) -> dict:
    """Read a baseline file: ``{"metrics": {path: {"value", "tolerance", "better"}}}``."""
    path = Path(path)
    doc = _read_json(path, "baseline")
    metrics = doc.get("metrics") if isinstance(doc, dict) else None
    if not isinstance(metrics, dict):
        raise input_error(path, "a baseline is a JSON object with a 'metrics' mapping")
    for name, m in metrics.items():
        if not isinstance(m, dict) or _num(m.get("value")) is None or _num(m.get("tolerance")) is None \
                or m.get("better") not in ("lower", "higher") or float(m["tolerance"]) < 0:
            raise input_error(path, f"metric {name!r} needs numeric 'value', 'tolerance' >= 0 and "
                                    f"'better': 'lower'|'higher'")
    return doc


def _samples(results: dict) -> dict[str, tuple[list[float], list[int] | None]]:
    """Each judged metric's values and seeds: from ``distributions`` when present, else the one value."""
    dist = results.get("distributions")
    if isinstance(dist, dict) and dist:
        return {k: ([float(v) for v in d.get("values", [])], [int(x) for x in d.get("seeds", [])] or None)
                for k, d in dist.items() if isinstance(d, dict)}
    return {k: ([v], None) for k, v in flatten_metrics(results).items() if math.isfinite(v)}


def _baseline_samples(m: dict) -> tuple[list[float], list[int] | None]:
    vals = m.get("values")
    if isinstance(vals, list) and vals and all(_num(v) is not None for v in vals):
        seeds = m.get("seeds")
        return [float(v) for v in vals], ([int(x) for x in seeds] if isinstance(seeds, list) else None)
    return [float(m["value"])], None


def _median(v: list[float]) -> float:
    import numpy as np

    return float(np.median(v))


def _compare_one(name: str, cur: list[float], cur_seeds, base: list[float], base_seeds, tol: float,
                 better: str, level: float) -> Comparison:
    from simbench.bench.stats import better_test, worse_test

    bmed = _median(base)
    if not cur:
        return Comparison(name, "regression", bmed, None, tol, better, len(base), 0)
    cmed = _median(cur)
    test = worse_test(cur, base, tol, better, cur_seeds, base_seeds, level)
    if test is None:  # one value on a side: the medians against the tolerance
        worse = cmed > bmed + tol if better == "lower" else cmed < bmed - tol
        gain = cmed < bmed - tol if better == "lower" else cmed > bmed + tol
        kind = "regression" if worse else "improvement" if gain else "same"
        return Comparison(name, kind, bmed, cmed, tol, better, len(base), len(cur))
    if test.significant:
        return Comparison(name, "regression", bmed, cmed, tol, better, len(base), len(cur), test)
    gain = better_test(cur, base, better, cur_seeds, base_seeds, level)
    if gain is not None and gain.significant:
        return Comparison(name, "improvement", bmed, cmed, tol, better, len(base), len(cur), gain)
    return Comparison(name, "same", bmed, cmed, tol, better, len(base), len(cur), test)


def compare_distributions(results: dict, baseline: dict, level: float | None = None) -> list[Comparison]:
    """Every baseline metric compared with the results' distribution (see the module's notes).

    A metric that a stage no longer produces (failed or not available) is a
    regression: the baseline only holds metrics that were measured.
    """
    from simbench.bench.stats import VERDICT_LEVEL

    level = VERDICT_LEVEL if level is None else level
    samples = _samples(results)
    out = []
    for name, m in sorted(baseline["metrics"].items()):
        base, base_seeds = _baseline_samples(m)
        cur, cur_seeds = samples.get(name, ([], None))
        cur_ok = [(v, s) for v, s in zip(cur, cur_seeds or [None] * len(cur)) if math.isfinite(v)]
        out.append(_compare_one(name, [v for v, _ in cur_ok], [s for _, s in cur_ok] if cur_seeds else None,
                                base, base_seeds, float(m["tolerance"]), m["better"], level))
    return out


def compare_baseline(results: dict, baseline: dict) -> list[Regression]:
    """The regressions of :func:`compare_distributions` (a missing metric is one)."""
    return [c.as_regression() for c in compare_distributions(results, baseline) if c.kind == "regression"]


def compare_results(current: dict, reference: dict, level: float | None = None) -> list[Comparison]:
    """Two results documents (of any two builds) compared as a baseline would be: ``reference`` is the baseline.

    Tolerances and directions are those of :data:`METRICS` at the reference's medians.
    """
    return compare_distributions(current, make_baseline(reference), level)


def make_baseline(results: dict, previous: dict | None = None) -> dict:
    """A baseline from results: every judged metric's distribution with its direction and tolerance.

    Tolerances and directions of metrics already in ``previous`` are kept;
    new ones get ``max(abs_tol, rel_tol * |median|)`` from :data:`METRICS`.
    """
    prev = (previous or {}).get("metrics", {})
    metrics = {}
    for name, (vals, seeds) in sorted(_samples(results).items()):
        keep = [(v, s) for v, s in zip(vals, seeds or [None] * len(vals)) if math.isfinite(v)]
        if not keep:
            continue
        med = _median([v for v, _ in keep])
        spec = metric_spec(name)
        old = prev.get(name)
        entry = {"value": med, "values": [v for v, _ in keep]}
        if seeds:
            entry["seeds"] = [s for _, s in keep]
        if old:
            entry.update(tolerance=float(old["tolerance"]), better=old["better"])
        else:
            entry.update(tolerance=max(spec.abs_tol, spec.rel_tol * abs(med)), better=spec.better)
        metrics[name] = entry
    return {"suite": results.get("suite"), "format": 2, "metrics": metrics}


def write_baseline(path: str | os.PathLike, baseline: dict) -> None:
    """Write a baseline (atomically)."""
    write_json(path, baseline)


def baseline_for_suite(suite_path, explicit=None):
    """The baseline a suite is judged against: ``explicit`` when given, else ``baseline.json`` beside the
    suite when it is that suite's (its ``suite`` name matches), else None."""
    import yaml

    if explicit is not None:
        return Path(explicit)
    suite_path = Path(suite_path)
    cand = suite_path.parent / "baseline.json"
    if not cand.is_file():
        return None
    try:
        name = (yaml.safe_load(suite_path.read_text()) or {}).get("name", suite_path.stem)
        return cand if json.loads(cand.read_text()).get("suite") == name else None
    except (ValueError, AttributeError, OSError):
        return cand


def read_results(path) -> dict:
    """A bench ``results.json`` (InputError naming the file when it is missing or not one)."""
    path = Path(path)
    doc = _read_json(path, "results")
    if not isinstance(doc, dict) or not isinstance(doc.get("scenes"), dict):
        raise input_error(path, "not a bench results.json (no 'scenes' mapping)")
    return doc
