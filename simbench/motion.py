"""Motion across the taps: the scene traced at each tap's instants, combined into four tap samples.

:func:`timed_samples` traces a frame at the distinct instants of
:func:`simbench.tap_timing.sample_offsets_s` and gives tap i the sub-samples
of all of its instants side by side (the sensor model averages a pixel's
sub-samples, so M instants a tap integrate the scene over the tap's window).
The truth it adds: ``motion_mixed`` (a ray of the pixel's footprint hits
another instance at another instant of the frame) and ``motion_range_span_m``
(the largest change of a footprint ray's true range over the instants) and
``motion_mixed_fraction`` (the share of the footprint's rays that change instance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TimedFrame", "timed_samples"]


@dataclass
class TimedFrame:
    """The samples of one frame with tap timing.

    Attributes
    ----------
    per_tap : list of four dict or None
        ``range_sub_m, reflectance_sub, cos_sub`` [H, W, S * M] of each tap;
        None when every instant saw the same samples (render as one instant).
    motion_mixed : bool [H, W]
        Some sub-ray of the pixel hits another instance at another instant.
    motion_range_span_m : float32 [H, W]
        Max over the pixel's sub-rays of (max - min over the instants) of the
        true range [m]; NaN where a sub-ray has no return at some instant.
    motion_mixed_fraction : float32 [H, W]
        Share of the pixel's sub-rays that hit another instance at another instant.
    """

    per_tap: list | None
    motion_mixed: np.ndarray
    motion_range_span_m: np.ndarray
    motion_mixed_fraction: np.ndarray


_KEYS = ("range_sub_m", "reflectance_sub", "cos_sub")


def _same(a: dict, b: dict) -> bool:
    return all(np.array_equal(a[k], b[k], equal_nan=True) for k in _KEYS)


def timed_samples(trace_at, frame_time_s: float, offsets_s: np.ndarray) -> TimedFrame:
    """Trace a frame at its taps' instants.

    Parameters
    ----------
    trace_at : callable ``time_s -> dict``
        The renderer's trace of this frame's geometry at an absolute time
        (``range_sub_m``, ``reflectance_sub``, ``cos_sub``, ``instance_sub`` [H, W, S]).
    frame_time_s : float
        The frame's timestamp [s] (middle of the integration).
    offsets_s : float [4, M]
        Instants of each tap relative to ``frame_time_s``.

    Returns
    -------
    TimedFrame
    """
    offsets_s = np.asarray(offsets_s, float)
    distinct, index = np.unique(offsets_s, return_inverse=True)
    index = index.reshape(offsets_s.shape)
    traces = [trace_at(frame_time_s + float(o)) for o in distinct]
    inst = np.stack([t["instance_sub"] for t in traces])                # [K, H, W, S]
    rng = np.stack([t["range_sub_m"] for t in traces])
    changed = np.any(inst != inst[:1], axis=0)                          # [H, W, S]
    mixed = np.any(changed, axis=2)
    fraction = changed.mean(axis=2).astype(np.float32)
    span = np.max(np.max(rng, axis=0) - np.min(rng, axis=0), axis=2).astype(np.float32)
    if all(_same(traces[0], t) for t in traces[1:]):
        return TimedFrame(None, mixed, span, fraction)
    per_tap = [{k: np.concatenate([traces[j][k] for j in index[i]], axis=2) for k in _KEYS} for i in range(4)]
    return TimedFrame(per_tap, mixed, span, fraction)
