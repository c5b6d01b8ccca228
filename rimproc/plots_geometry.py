"""Figures of the geometric calibration: residual vectors per station, distortion field, station network."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rimproc.plotting import pyplot, save_png

__all__ = ["write_geometry_plots", "plot_residuals", "plot_distortion", "plot_network"]


def plot_residuals(obs, sol, path) -> Path:
    """Residual vectors (measured -> projected, magnified) in the image, one panel a station."""
    plt = pyplot()

    w, h = obs.image_size
    S = obs.num_stations
    cols = int(np.ceil(np.sqrt(S * 1.3)))
    rows = int(np.ceil(S / cols))
    rms = max(sol.reprojection_rms_px, 1e-12)
    gain = 0.06 * w / (3 * rms)  # a 3-sigma residual is drawn 6 % of the image width long
    fig, axes = plt.subplots(rows, cols, figsize=(1.7 * cols, 1.45 * rows + 0.6), squeeze=False)
    for i, ax in enumerate(axes.ravel()):
        ax.set_xticks([])
        ax.set_yticks([])
        if i >= S:
            ax.axis("off")
            continue
        m = obs.station_index == i
        uv, r = obs.uv_px[m], sol.residuals_px[m]
        ax.plot(uv[:, 0], uv[:, 1], ".", ms=2, color="0.5")
        ax.quiver(uv[:, 0], uv[:, 1], r[:, 0] * gain, r[:, 1] * gain, angles="xy", scale_units="xy", scale=1,
                  color="C3", width=0.012)
        ax.set_xlim(0, w - 1)
        ax.set_ylim(h - 1, 0)
        ax.set_aspect("equal")
        srms = np.sqrt(np.mean(r ** 2))
        ax.set_title(f"{obs.station_names[i]}  {srms:.3f} px", fontsize=6)
    fig.suptitle(f"Image residuals (projected - measured) x{gain:.0f}; overall RMS {rms:.4f} px", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    return save_png(fig, path)


def plot_distortion(sol, image_size, path) -> Path:
    """Lens distortion field: displacement of each pixel by k1, k2, p1, p2 (arrows and magnitude)."""
    from rimproc.camera import distort

    plt = pyplot()

    w, h = image_size
    intr, dist = sol.intrinsics, sol.distortion
    uu, vv = np.meshgrid(np.linspace(0, w - 1, 81), np.linspace(0, h - 1, 63))
    y = (vv - intr.cy) / intr.fy
    x = (uu - intr.cx - intr.skew * y) / intr.fx
    xd = distort(np.stack([x, y], -1), dist)
    ud = intr.fx * xd[..., 0] + intr.skew * xd[..., 1] + intr.cx
    vd = intr.fy * xd[..., 1] + intr.cy
    du, dv = ud - uu, vd - vv
    mag = np.hypot(du, dv)
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    cs = ax.contourf(uu, vv, mag, levels=12, cmap="viridis")
    fig.colorbar(cs, ax=ax, label="displacement [px]")
    step = 8
    ax.quiver(uu[::step, ::step], vv[::step, ::step], du[::step, ::step], dv[::step, ::step], angles="xy",
              scale_units="xy", scale=1, color="w", width=0.004)
    ax.plot(intr.cx, intr.cy, "r+", ms=12, label="principal point")
    ax.set_xlim(0, w - 1)
    ax.set_ylim(h - 1, 0)
    ax.set_aspect("equal")
    ax.set_xlabel("u [px]")
    ax.set_ylabel("v [px]")
    ax.legend(loc="lower right", fontsize=7)
    ax.set_title(f"Distortion (ideal -> distorted): k1 {dist.k1:.4f}, k2 {dist.k2:.4f}, "
                 f"p1 {dist.p1:.2e}, p2 {dist.p2:.2e}", fontsize=8)
    fig.tight_layout()
    return save_png(fig, path)


def plot_network(sol, path, frustum_m: float = 0.12) -> Path:
    """Stations (camera centres and viewing frusta) around the adjusted targets, board frame."""
    plt = pyplot()

    pts = sol.points_m
    fig = plt.figure(figsize=(10, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], s=6, c="k")
    intr = sol.intrinsics
    w, h = 2 * intr.cx, 2 * intr.cy
    corners = np.array([[(0 - intr.cx) / intr.fx, (0 - intr.cy) / intr.fy, 1], [(w - intr.cx) / intr.fx,
                        (0 - intr.cy) / intr.fy, 1], [(w - intr.cx) / intr.fx, (h - intr.cy) / intr.fy, 1],
                        [(0 - intr.cx) / intr.fx, (h - intr.cy) / intr.fy, 1]]) * frustum_m
    dist_m = []
    for T in sol.T_board_cam:
        c = T[:3, 3]
        cw = corners @ T[:3, :3].T + c
        for k in range(4):
            ax.plot(*zip(c, cw[k]), color="C0", lw=0.5)
            ax.plot(*zip(cw[k], cw[(k + 1) % 4]), color="C0", lw=0.5)
        dist_m.append(np.linalg.norm(c - pts.mean(axis=0)))
    C = sol.T_board_cam[:, :3, 3]
    ax.scatter(C[:, 0], C[:, 1], C[:, 2], s=8, c="C3")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    span = np.ptp(np.vstack([C, pts]), axis=0).max() / 2
    mid = np.vstack([C, pts]).mean(axis=0)
    ax.set_xlim(mid[0] - span, mid[0] + span)
    ax.set_ylim(mid[1] - span, mid[1] + span)
    ax.set_zlim(mid[2] - span, mid[2] + span)
    ax.set_title(f"{len(C)} stations (board frame)", fontsize=9)
    roll = np.degrees(np.arctan2(sol.T_board_cam[:, 1, 0], sol.T_board_cam[:, 0, 0]))
    tilt = np.degrees(np.arccos(np.clip(-sol.T_board_cam[:, 2, 2], -1, 1)))
    sc = ax2.scatter(dist_m, tilt, c=roll, cmap="twilight", vmin=-180, vmax=180)
    fig.colorbar(sc, ax=ax2, label="roll about the optical axis [deg]")
    ax2.set_xlabel("distance to the board centre [m]")
    ax2.set_ylabel("angle of view to the board normal [deg]")
    ax2.set_title("Depth, tilt and roll of the stations", fontsize=9)
    fig.tight_layout()
    return save_png(fig, path)


def write_geometry_plots(directory, obs, sol) -> list[Path]:
    """Write residuals.png, distortion.png and network.png into ``directory``."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    return [plot_residuals(obs, sol, d / "geometry_residuals.png"),
            plot_distortion(sol, obs.image_size, d / "geometry_distortion.png"),
            plot_network(sol, d / "geometry_network.png")]
