"""Preview images of a recording: range and intensity (or amplitude) frames with the true boxes and LED centres."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["frame_images", "range_scale_m", "write_preview"]


def frame_images(rec, index: int) -> tuple[np.ndarray, np.ndarray | None, str]:
    """Radial distance [m] (NaN invalid) of frame ``index``, its grey image and the grey image's name.

    Uses what the file has: ``/distance`` (else ``/raw`` decoded); for the
    grey image ``/intensity`` (offset B), else ``/amplitude`` (a depth-only
    import's IR image), else the decoded offset; None when there is none.
    """
    dist = inten = None
    name = "intensity (offset B)"
    if rec.distance is not None:
        dist = np.asarray(rec.read("distance", index), float)
        if rec.intensity is not None:
            inten = np.asarray(rec.read("intensity", index), float)
        elif rec.amplitude is not None:
            inten, name = np.asarray(rec.read("amplitude", index), float), "amplitude"
    if dist is None or (inten is None and rec.raw is not None):
        from rimproc.decode import DecodeParams, decode

        out = decode(rec.read("raw", index), DecodeParams(modulation_hz=rec.sensor.modulation_hz))
        dist = np.asarray(out.distance_m, float) if dist is None else dist
        inten = np.asarray(out.offset, float)
    return dist, inten, name


def range_scale_m(rec, frames: list[int]) -> tuple[float, float]:
    """Colour range of the distance images: 0 to the unambiguous range when known, else the data's percentiles."""
    u = rec.sensor.unambiguous_range_m
    if np.isfinite(u) and u > 0:
        return 0.0, float(u)
    vals = np.concatenate([frame_images(rec, i)[0].ravel() for i in frames])
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return 0.0, 1.0
    lo, hi = np.percentile(vals, [1, 99])
    return float(lo), float(max(hi, lo + 1e-3))


def _truth(rec, name: str, index: int):
    t = rec.truth
    return None if t is None or name not in t else np.asarray(rec.read(f"truth/{name}", index))


def _draw(fig, rec, index: int, axes, scale_m: tuple[float, float]) -> None:
    from matplotlib.patches import Rectangle

    dist_m, inten, inten_name = frame_images(rec, index)
    ax_d, ax_i = axes
    im = ax_d.imshow(dist_m, cmap="viridis", vmin=scale_m[0], vmax=scale_m[1], interpolation="nearest")
    if inten is not None and np.isfinite(inten).any():
        lo, hi = np.nanpercentile(inten, [1, 99.5])
        grey = np.sqrt(np.clip((inten - lo) / max(hi - lo, 1e-9), 0.0, 1.0))   # gamma 0.5: dim surfaces show
        ax_i.imshow(grey, cmap="gray", vmin=0.0, vmax=1.0, interpolation="nearest")
    fig.colorbar(im, ax=ax_d, fraction=0.046, pad=0.02, label="distance [m]")
    boxes = _truth(rec, "people/box_px", index)
    ids = _truth(rec, "people/ids", slice(None))
    for ax in axes:
        if boxes is not None:
            for n, b in enumerate(boxes):
                if np.all(np.isfinite(b)):
                    ax.add_patch(Rectangle((b[0] - 0.5, b[1] - 0.5), b[2] - b[0] + 1, b[3] - b[1] + 1,
                                           fill=False, ec="red", lw=1.2))
                    label = str(ids[n]) if ids is not None else str(n)
                    ax.text(b[0], b[1] - 1.5, label, color="red", fontsize=7)
        centres = _truth(rec, "targets/center_px", index)
        if centres is not None:
            vis = _truth(rec, "targets/visible", index)
            c = centres[vis.astype(bool)] if vis is not None else centres
            ax.plot(c[:, 0], c[:, 1], "+", color="red", ms=5, mew=0.8)
        ax.set_xticks([])
        ax.set_yticks([])
    t = rec.time_s[index]
    ax_d.set_title(f"frame {index}, t = {t:.2f} s: distance", fontsize=8)
    ax_i.set_title(f"{inten_name} (gamma 0.5)" if inten is not None else "no intensity or amplitude", fontsize=8)


def _pick(n: int, k: int) -> list[int]:
    return sorted(set(np.linspace(0, n - 1, min(k, n)).round().astype(int).tolist()))


def write_preview(rec, out_path: str | Path, max_frames: int | None = None) -> Path:
    """Write a PNG (a few frames, one row each) or an animated GIF (one frame an image).

    Parameters
    ----------
    rec : rimproc.io.Recording
    out_path : path-like
        ``.png`` or ``.gif`` (written atomically).
    max_frames : int, optional
        Frames shown, spread evenly (default 4 for PNG, 60 for GIF).
    """
    from PIL import Image

    from rimproc.io import atomic_output
    from rimproc.plotting import pyplot, save_png

    plt = pyplot()

    out_path = Path(out_path)
    gif = out_path.suffix.lower() == ".gif"
    frames = _pick(rec.num_frames, max_frames or (60 if gif else 4))
    vmax_m = range_scale_m(rec, frames)
    aspect = rec.height / rec.width
    if not gif:
        fig, axes = plt.subplots(len(frames), 2, figsize=(8, 8 * aspect / 2 * len(frames) + 0.6), squeeze=False)
        for row, i in enumerate(frames):
            _draw(fig, rec, i, axes[row], vmax_m)
        fig.suptitle(f"{rec.attrs.get('scene', rec.path.name)} ({rec.attrs.get('sensor')})", fontsize=9)
        fig.tight_layout()
        return save_png(fig, out_path)
    images = []
    for i in frames:
        fig, axes = plt.subplots(1, 2, figsize=(8, 8 * aspect / 2 + 0.6), squeeze=False)
        _draw(fig, rec, i, axes[0], vmax_m)
        fig.tight_layout()
        fig.canvas.draw()
        images.append(Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3]))
        plt.close(fig)
    dt_ms = int(round(1000 * float(np.median(np.diff(rec.time_s[frames])))) if len(frames) > 1 else 200)
    with atomic_output(out_path) as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                       duration=max(min(dt_ms, 1000), 40), loop=0)
    return out_path
