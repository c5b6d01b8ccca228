"""The SR-3000 distance calibration over 10 pairs of seeds: good in every pair, and its own estimate honest.

Fit on ``scenes/trackline_sr3000.yaml`` at seed S with ``scenes/wall_sr3000.yaml`` at S + 100,
score on the track line at S + 1000, for S = 101..110 (renders come from the bench's cache).
"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SEEDS = range(101, 111)


@pytest.mark.slow
def test_distance_calibration_holds_over_ten_pairs_of_seeds():
    from rimproc import calibrate_distance, score_distance
    from simbench.bench.cache import code_version, default_cache_dir, render_cached
    from simbench.bench.stages import true_camera

    version = code_version()

    def rec(name: str, seed: int) -> str:
        return render_cached(ROOT / "scenes" / f"{name}_sr3000.yaml", seed, None, default_cache_dir(),
                             version=version)["path"]

    rows = []
    for s in SEEDS:
        tl = rec("trackline", s)
        fit = calibrate_distance(tl, wall=rec("wall", s + 100), camera=true_camera(tl))
        score = score_distance(rec("trackline", s + 1000), fit.calibration)
        info = fit.model.info
        rows.append((s, info["selected"], info["selection_estimate_m"], score["rms_corrected_m"],
                     score["max_abs_corrected_m"]))
    table = "\n".join(f"seed {s}: {sel:<22s} estimate {est * 1e3:.3f} mm, rms {rms * 1e3:.3f} mm, "
                      f"max {mx * 1e3:.3f} mm" for s, sel, est, rms, mx in rows)
    for s, sel, est, rms, mx in rows:
        assert rms <= 0.001 and mx <= 0.004, table
        assert 1 / 1.5 <= est / rms <= 1.5, table
