"""Tracking figures: 3D trajectories (PNG) and an overlay animation of range frames with boxes and ids (GIF)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rimproc.io import atomic_output

__all__ = ["plot_trajectories", "overlay_gif"]


def _colour(track_id: int):
    import matplotlib

    return matplotlib.colormaps["tab10"](int(track_id) % 10)


def plot_trajectories(rows, path, truth: dict | None = None, title: str = "") -> Path:
    """Top view and height of every track's 3D body centre over time.

    Parameters
    ----------
    rows : list of rimproc.track.runner.TrackRow
    path : path-like
        PNG to write.
    truth : dict, optional
        ``{person_id: (T, 3) positions [m]}`` drawn dashed in grey.
    title : str
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_top, ax_z) = plt.subplots(1, 2, figsize=(11, 4.5), gridspec_kw={"width_ratios": [1.3, 1]})
    frame_name = rows[0].frame_name if rows else "world"
    for pid, p in (truth or {}).items():
        ok = np.all(np.isfinite(p), axis=1)
        ax_top.plot(p[ok, 0], p[ok, 1], "--", color="0.5", lw=1.2, label=f"truth {pid}")
        ax_z.plot(np.flatnonzero(ok) + 1, p[ok, 2], "--", color="0.5", lw=1.2)
    ids = sorted({r.id for r in rows})
    for i in ids:
        sel = [r for r in rows if r.id == i]
        xyz = np.array([r.position_m for r in sel])
        f = np.array([r.frame + 1 for r in sel])
        ax_top.plot(xyz[:, 0], xyz[:, 1], ".-", color=_colour(i), ms=3, lw=1, label=f"track {i}")
        ax_z.plot(f, xyz[:, 2], ".-", color=_colour(i), ms=3, lw=1)
    horiz = "y" if frame_name == "world" else "z"
    ax_top.set_xlabel(f"x [m] ({frame_name})")
    ax_top.set_ylabel(f"{horiz} [m] ({frame_name})")
    ax_top.set_aspect("equal", adjustable="datalim")
    ax_top.grid(alpha=0.3)
    if ax_top.get_legend_handles_labels()[0]:              # no tracks, no truth: no legend
        ax_top.legend(fontsize=8, loc="best")
    ax_top.set_title("top view")
    ax_z.set_xlabel("frame")
    ax_z.set_ylabel(f"{'z' if frame_name == 'world' else 'y'} [m] ({frame_name})")
    ax_z.grid(alpha=0.3)
    ax_z.set_title("body centre height" if frame_name == "world" else "vertical")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


def overlay_gif(frames, rows, path, truth_boxes: np.ndarray | None = None, range_max_m: float | None = None,
                scale: int = 3, fps: float = 5.0) -> Path:
    """Animated GIF of range frames (grey, near = bright) with the track boxes (colour, id tag) and true boxes (white).

    Parameters
    ----------
    frames : iterable of (index, (H, W) float)
        Range images [m].
    rows : list of rimproc.track.runner.TrackRow
    path : path-like
    truth_boxes : (T, N, 4) float, optional
        True boxes (u_min, v_min, u_max, v_max), drawn thin white.
    range_max_m : float, optional
        Range mapped to black (default: the 99th percentile of the first frame).
    scale : int
        Pixel magnification.
    fps : float
        Playback rate.
    """
    import matplotlib
    from PIL import Image, ImageDraw

    lut = (matplotlib.colormaps["gray"](np.linspace(0.0, 0.85, 256))[:, :3] * 255).astype(np.uint8)
    by_frame: dict[int, list] = {}
    for r in rows:
        by_frame.setdefault(r.frame, []).append(r)
    images = []
    for i, d in frames:
        d = np.asarray(d, float)
        if range_max_m is None:
            range_max_m = float(np.nanpercentile(d, 99)) if np.isfinite(d).any() else 1.0
        g = np.clip(1.0 - np.nan_to_num(d, nan=range_max_m) / range_max_m, 0, 1)
        img = Image.fromarray(lut[(g * 255).astype(np.uint8)])
        img = img.resize((d.shape[1] * scale, d.shape[0] * scale), Image.NEAREST)
        draw = ImageDraw.Draw(img)
        if truth_boxes is not None and i < len(truth_boxes):
            for b in truth_boxes[i]:
                if np.all(np.isfinite(b)):
                    draw.rectangle([b[0] * scale, b[1] * scale, (b[2] + 1) * scale - 1, (b[3] + 1) * scale - 1],
                                   outline=(255, 255, 255), width=1)
        for r in by_frame.get(i, []):
            c = tuple(int(255 * x) for x in _colour(r.id)[:3])
            u0, v0, u1, v1 = r.box_px
            draw.rectangle([u0 * scale, v0 * scale, (u1 + 1) * scale - 1, (v1 + 1) * scale - 1], outline=c, width=3)
            draw.rectangle([u0 * scale, v0 * scale - 14, u0 * scale + 16, v0 * scale], fill=c)
            draw.text((u0 * scale + 3, v0 * scale - 13), str(r.id), fill=(0, 0, 0))
        draw.text((3, 3), f"frame {i + 1}", fill=(255, 255, 0))
        images.append(img.convert("P", palette=Image.ADAPTIVE, colors=255))
    path = Path(path)
    with atomic_output(path) as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps),
                       loop=0)
    return path
