"""Statistics of a metric over seeds: its distribution, and the one-sided test of the verdict.

A metric measured at N seeds is summarised by :func:`distribution` (the
values, their median, the worst value and a bootstrap 95 % interval of the
median). :func:`worse_test` asks whether one distribution is worse than
another by more than a tolerance, one-sided at :data:`VERDICT_LEVEL`:

* paired by seed (the same seeds on both sides): the Wilcoxon signed-rank
  test of the differences ``current - baseline - tolerance`` (``lower`` is
  better; the sign is turned for ``higher``), alternative "greater";
* otherwise the Mann-Whitney U test of ``current`` against ``baseline +
  tolerance``, alternative "greater".

Exact p-values where the samples are small and have no ties (scipy's
``method="exact"``), the normal approximation otherwise. With fewer than two
values on either side there is no test: the verdict falls back to comparing
the medians with the tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["VERDICT_LEVEL", "BOOTSTRAP_RESAMPLES", "distribution", "TestResult", "worse_test", "better_test"]

#: One-sided level of the verdict's test, per metric.
VERDICT_LEVEL = 0.05
#: Bootstrap resamples for the 95 % interval of the median (seeded: the same values give the same interval).
BOOTSTRAP_RESAMPLES = 2000


def distribution(values, seeds, better: str) -> dict:
    """``{"values", "seeds", "n", "median", "worst", "ci95_median": [lo, hi], "better"}`` of finite values.

    ``worst`` is the maximum when lower is better, the minimum otherwise; the
    interval is the 2.5 and 97.5 percentiles of the medians of
    :data:`BOOTSTRAP_RESAMPLES` resamples with replacement.
    """
    pairs = [(int(s), float(v)) for s, v in zip(seeds, values) if v is not None and math.isfinite(v)]
    vals = np.array([v for _, v in pairs])
    out = {"values": [v for _, v in pairs], "seeds": [s for s, _ in pairs], "n": len(pairs), "better": better}
    if not pairs:
        return {**out, "median": None, "worst": None, "ci95_median": [None, None]}
    rng = np.random.default_rng(12345)
    boot = np.median(vals[rng.integers(0, vals.size, (BOOTSTRAP_RESAMPLES, vals.size))], axis=1)
    lo, hi = np.percentile(boot, [2.5, 97.5])
    worst = float(vals.max() if better == "lower" else vals.min())
    return {**out, "median": float(np.median(vals)), "worst": worst, "ci95_median": [float(lo), float(hi)]}


@dataclass(frozen=True)
class TestResult:
    """A one-sided test: its name, statistic, p-value, and whether it rejects at ``level``."""

    test: str
    statistic: float
    p_value: float
    level: float
    shift: float  # median of current minus median of baseline, signed so that > 0 is worse

    @property
    def significant(self) -> bool:
        return self.p_value < self.level

    def __str__(self) -> str:
        return f"{self.test} {self.statistic:.4g}, p = {self.p_value:.3g} (one-sided, level {self.level:g})"


def _oriented(current, baseline, better: str) -> tuple[np.ndarray, np.ndarray]:
    """Both samples turned so that larger is worse."""
    sign = 1.0 if better == "lower" else -1.0
    return sign * np.asarray(current, dtype=float), sign * np.asarray(baseline, dtype=float)


def _greater(x: np.ndarray, y: np.ndarray, paired: bool, level: float, shift: float) -> TestResult:
    """One-sided test that ``x`` is greater than ``y`` (paired: Wilcoxon on x - y; else Mann-Whitney)."""
    from scipy import stats

    if paired:
        d = x - y
        if not np.any(d != 0):
            return TestResult("Wilcoxon W", 0.0, 1.0, level, shift)
        exact = d.size <= 25 and np.unique(np.abs(d[d != 0])).size == np.count_nonzero(d)
        r = stats.wilcoxon(d, alternative="greater", method="exact" if exact else "approx")
        return TestResult("Wilcoxon W", float(r.statistic), float(r.pvalue), level, shift)
    exact = x.size <= 20 and y.size <= 20 and np.unique(np.concatenate([x, y])).size == x.size + y.size
    r = stats.mannwhitneyu(x, y, alternative="greater", method="exact" if exact else "asymptotic")
    return TestResult("Mann-Whitney U", float(r.statistic), float(r.pvalue), level, shift)


def _paired(cur_seeds, base_seeds) -> bool:
    return cur_seeds is not None and base_seeds is not None and list(cur_seeds) == list(base_seeds)


def worse_test(current, baseline, tolerance: float, better: str, current_seeds=None, baseline_seeds=None,
               level: float = VERDICT_LEVEL) -> TestResult | None:
    """Is ``current`` worse than ``baseline`` by more than ``tolerance``? None with fewer than 2 values a side.

    Paired by seed when ``current_seeds == baseline_seeds``.
    """
    if len(current) < 2 or len(baseline) < 2:
        return None
    x, y = _oriented(current, baseline, better)
    shift = float(np.median(x) - np.median(y))
    return _greater(x, y + float(tolerance), _paired(current_seeds, baseline_seeds), level, shift)


def better_test(current, baseline, better: str, current_seeds=None, baseline_seeds=None,
                level: float = VERDICT_LEVEL) -> TestResult | None:
    """Is ``current`` better than ``baseline`` (no tolerance)? The mirror of :func:`worse_test`."""
    if len(current) < 2 or len(baseline) < 2:
        return None
    x, y = _oriented(current, baseline, better)
    shift = float(np.median(x) - np.median(y))
    return _greater(y, x, _paired(current_seeds, baseline_seeds), level, shift)
