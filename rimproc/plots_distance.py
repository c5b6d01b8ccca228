"""Figures of the distance and warm-up calibrations (matplotlib, Agg backend, PNG files)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rimproc.plotting import pyplot, save_png

__all__ = ["plot_distance_calibration", "plot_warmup"]


def plot_distance_calibration(directory, data, cal, max_points: int = 20000, seed: int = 0) -> list[Path]:
    """Write ``distance_error.png`` (raw and corrected error vs distance with the cyclic model) and ``fpn_map.png``.

    Parameters
    ----------
    directory : path-like
    data : rimproc.calib.distance.StepData
        The track-line points the calibration was fitted on.
    cal : rimproc.calib.distance.DistanceCalibration
    max_points : int
        Points drawn in the scatter (a random subset).
    seed : int
        Seed of the subset.

    Returns
    -------
    list of Path
    """
    plt = pyplot()
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    amp = np.exp(data.log_amplitude) if data.log_amplitude is not None else None
    pred = cal.predict_error_m(data.distance_m, amp, data.pixel)
    fpn_pts = cal.fpn_m.ravel()[data.pixel]
    refl_pts = cal.reflectivity(amp) if (cal.reflectivity is not None and amp is not None) else 0.0
    steps = np.unique(data.step)
    ref = data.reference_m[steps]
    h, w = data.shape
    v, u = np.divmod(data.pixel, w)
    centre = (np.abs(u - (w - 1) / 2) <= max(1, w // 16)) & (np.abs(v - (h - 1) / 2) <= max(1, h // 16))
    cor = data.error_m - pred
    cor_mean = np.array([np.average(cor[data.step == s], weights=data.weight[data.step == s]) for s in steps])
    raw_c = [(np.average(data.distance_m[m], weights=data.weight[m]), np.average(data.error_m[m], weights=data.weight[m]))
             for m in (centre & (data.step == s) for s in steps) if m.any()]
    raw_c = np.array(raw_c) if raw_c else np.zeros((0, 2))
    rng = np.random.default_rng(seed)
    pick = rng.choice(data.step.size, size=min(max_points, data.step.size), replace=False)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 7.5), sharex=True, height_ratios=[3, 2])
    ax1.scatter(data.distance_m[pick], 1e3 * (data.error_m - fpn_pts - refl_pts)[pick], s=1, alpha=0.15,
                color="0.5", label="step mean of each pixel, its FPN and reflectivity term removed")
    ax1.plot(raw_c[:, 0], 1e3 * raw_c[:, 1], "o", ms=4, color="tab:red",
             label="raw error of the central pixels (step mean)")
    x = np.linspace(*cal.cyclic.domain_m, 2000)
    ax1.plot(x, 1e3 * cal.cyclic(x), color="tab:blue", lw=1.5,
             label=f"cyclic model g(D) ({cal.info.get('selected', cal.cyclic.kind)})")
    if cal.cyclic.kind == "lut":
        ax1.plot(cal.cyclic.params["knots_m"], 1e3 * np.asarray(cal.cyclic.params["values_m"]), ".",
                 ms=3, color="tab:blue")
    ax1.set_ylabel("measured - true distance [mm]")
    ax1.set_title("Distance error against distance: raw, cyclic model, corrected")
    ax1.grid(alpha=0.3)
    ax1.legend(fontsize=8, loc="best")
    lo, hi = np.percentile(1e3 * (data.error_m - fpn_pts), [0.5, 99.5])
    ax1.set_ylim(lo - 5, hi + 5)
    ax2.axhspan(-2, 2, color="tab:green", alpha=0.12, label="+-2 mm")
    ax2.plot(ref, 1e3 * cor_mean, "o-", ms=3, color="tab:green", label="corrected systematic error (step mean)")
    ax2.set_xlabel("distance [m] (top: measured radial distance; bottom: reference distance of the step)")
    ax2.set_ylabel("corrected error [mm]")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    rms = float(np.sqrt(np.mean(cor_mean ** 2)))
    ax2.set_title(f"after correction (fit data): RMS {1e3 * rms:.2f} mm, max |e| {1e3 * np.abs(cor_mean).max():.2f} mm",
                  fontsize=9)
    fig.tight_layout()
    paths = [save_png(fig, out / "distance_error.png")]

    fig, ax = plt.subplots(figsize=(7, 5))
    f_mm = 1e3 * cal.fpn_m
    lim = np.percentile(np.abs(f_mm), 99.5) or 1.0
    im = ax.imshow(f_mm, cmap="RdBu_r", vmin=-lim, vmax=lim)
    fig.colorbar(im, ax=ax, label="per-pixel offset (FPN) [mm]")
    info = cal.info.get("fpn", {})
    ax.set_title(f"FPN map ({info.get('source', '?')}, median filter {info.get('median_filter_px', 1)} px), "
                 f"RMS {np.sqrt(np.mean(f_mm ** 2)):.1f} mm")
    ax.set_xlabel("column u [px]")
    ax.set_ylabel("row v [px]")
    fig.tight_layout()
    paths.append(save_png(fig, out / "fpn_map.png"))
    return paths


def plot_warmup(directory, time_s, distance_series_m, intensity_series, model) -> list[Path]:
    """Write ``warmup.png``: common-mode distance (and intensity) against time since power-on, with the model.

    Parameters
    ----------
    directory : path-like
    time_s : (T,) float
        Time since power-on [s].
    distance_series_m : (T,) float
    intensity_series : (T,) float or None
    model : rimproc.calib.warmup.WarmupModel
    """
    plt = pyplot()
    Path(directory).mkdir(parents=True, exist_ok=True)
    t_min = np.asarray(time_s) / 60.0
    rows = 2 if intensity_series is not None and model.intensity is not None else 1
    fig, axes = plt.subplots(rows, 1, figsize=(9, 3.6 * rows), sharex=True, squeeze=False)
    ax = axes[0, 0]
    a = model.distance.offset
    ax.plot(t_min, 1e3 * (np.asarray(distance_series_m) - a), ".", ms=3, color="0.4",
            label="measured (mean over pixels)")
    tt = np.linspace(0, max(time_s), 1000)
    ax.plot(tt / 60, 1e3 * model.distance.transient(tt), color="tab:red",
            label=f"model b exp(-t/tau): b = {1e3 * model.distance.amplitude:.1f} mm, "
                  f"tau = {model.distance.tau_s:.0f} s")
    ax.axvline(model.stable_after_s / 60, color="tab:green", ls="--",
               label=f"stable after {model.stable_after_s / 60:.1f} min (< {1e3 * model.threshold_m:.0f} mm)")
    ax.axhspan(-1e3 * model.threshold_m, 1e3 * model.threshold_m, color="tab:green", alpha=0.1)
    ax.set_ylabel("distance drift [mm]")
    ax.set_title("Warm-up: distance relative to the warmed-up level")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if rows == 2:
        ax = axes[1, 0]
        ax.plot(t_min, intensity_series, ".", ms=3, color="0.4", label="measured intensity (mean)")
        ax.plot(tt / 60, model.intensity(tt), color="tab:purple",
                label=f"model, tau = {model.intensity.tau_s:.0f} s")
        ax.set_ylabel("intensity [DN]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel("time since power-on [min]")
    fig.tight_layout()
    return [save_png(fig, Path(directory) / "warmup.png")]
