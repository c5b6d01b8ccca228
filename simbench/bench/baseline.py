"""Baselines and the verdict: judged metrics of a results document against stored values and tolerances.

A baseline (``scenes/baseline.json``) holds judged metrics as
``"<scene>.<section>[.<method>].<metric>": {"value", "tolerance", "better"}``
(see :data:`METRICS`); derived metrics are ``<param>_abs_error`` (geometry,
``|est - true|``) and ``stable_after_abs_error_s`` (warm-up).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

from rimproc.errors import input_error
from rimproc.io import atomic_output

__all__ = ["MetricSpec", "METRICS", "Regression", "flatten_metrics", "compare_baseline", "make_baseline",
           "load_baseline", "write_baseline", "write_json"]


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
    "distance": {"rms_corrected_m": MetricSpec("lower", 0.002), "max_abs_corrected_m": MetricSpec("lower", 0.005),
                 "fpn_residual_rms_m": MetricSpec("lower", 0.002)},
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


def _spec_of(metric_path: str) -> MetricSpec:
    parts = metric_path.split(".")
    return METRICS[parts[1]][parts[-1]]


@dataclass(frozen=True)
class Regression:
    """One metric worse than its baseline by more than its tolerance (or gone)."""

    metric: str
    baseline: float
    value: float | None
    tolerance: float
    better: str

    def __str__(self) -> str:
        if self.value is None or not math.isfinite(self.value):
            return f"{self.metric}: missing (baseline {self.baseline:.6g})"
        return (f"{self.metric}: {self.value:.6g} vs baseline {self.baseline:.6g} "
                f"({self.better} is better, tolerance {self.tolerance:.3g})")


def load_baseline(path: str | os.PathLike) -> dict:
    """Read a baseline file: ``{"metrics": {path: {"value", "tolerance", "better"}}}``."""
    path = Path(path)
    if not path.is_file():
        raise input_error(path, "no such baseline file")
    try:
        doc = json.loads(path.read_text())
    except ValueError as exc:
        raise input_error(path, f"not valid JSON ({exc})") from None
    metrics = doc.get("metrics") if isinstance(doc, dict) else None
    if not isinstance(metrics, dict):
        raise input_error(path, "a baseline is a JSON object with a 'metrics' mapping")
    for name, m in metrics.items():
        if not isinstance(m, dict) or _num(m.get("value")) is None or _num(m.get("tolerance")) is None \
                or m.get("better") not in ("lower", "higher") or float(m["tolerance"]) < 0:
            raise input_error(path, f"metric {name!r} needs numeric 'value', 'tolerance' >= 0 and "
                                    f"'better': 'lower'|'higher'")
    return doc


def compare_baseline(results: dict, baseline: dict) -> list[Regression]:
    """Every baseline metric the results are worse on by more than its tolerance, or lack.

    A metric that a stage no longer produces (failed or not available) is a
    regression too: the baseline only holds metrics that were measured.
    """
    flat = flatten_metrics(results)
    regressions = []
    for name, m in sorted(baseline["metrics"].items()):
        base, tol, better = float(m["value"]), float(m["tolerance"]), m["better"]
        v = flat.get(name)
        if v is None or not math.isfinite(v):
            regressions.append(Regression(name, base, v, tol, better))
            continue
        worse = v > base + tol if better == "lower" else v < base - tol
        if worse:
            regressions.append(Regression(name, base, v, tol, better))
    return regressions


def make_baseline(results: dict, previous: dict | None = None) -> dict:
    """A baseline from results: every judged metric with its direction and tolerance.

    Tolerances and directions of metrics already in ``previous`` are kept;
    new ones get ``max(abs_tol, rel_tol * |value|)`` from :data:`METRICS`.
    """
    prev = (previous or {}).get("metrics", {})
    metrics = {}
    for name, v in sorted(flatten_metrics(results).items()):
        if not math.isfinite(v):
            continue
        spec = _spec_of(name)
        old = prev.get(name)
        if old:
            metrics[name] = {"value": v, "tolerance": float(old["tolerance"]), "better": old["better"]}
        else:
            metrics[name] = {"value": v, "tolerance": max(spec.abs_tol, spec.rel_tol * abs(v)),
                             "better": spec.better}
    return {"suite": results.get("suite"), "metrics": metrics}


def write_baseline(path: str | os.PathLike, baseline: dict) -> None:
    """Write a baseline (atomically)."""
    write_json(path, baseline)
