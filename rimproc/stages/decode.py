"""Stage: decode the four taps of a recording into distance, amplitude, intensity and per-pixel flags."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from rimproc.errors import input_error
from rimproc.flags import FLAG_BITS, FlagParams, NoiseModel
from rimproc.io import as_recording

__all__ = ["DecodeOptions", "decode_recording", "recording_noise_model"]


@dataclass(frozen=True)
class DecodeOptions:
    """Options of :func:`decode_recording`.

    Attributes
    ----------
    min_amplitude : float
        Pixels with a lower amplitude [DN] are invalid (NaN distance).
    keep_raw : bool
        Copy ``/raw`` into the output.
    batch : int
        Frames decoded at a time.
    noise : NoiseModel or None
        The taps' noise model for the flags; default the recording's
        (``/meta`` attributes ``noise_gain_e_per_dn``, ...), else none (see
        :func:`rimproc.flags.pixel_flags` for what is then left out).
    flags : FlagParams
        Thresholds of the flags.
    noise_from_recording : bool
        Scale the noise model per pixel by what the recording's own residuals
        show (:func:`rimproc.flags.variance_scale_map` over up to
        ``scale_frames`` frames spread over the recording, each with 3 x 3 neighbours): for noise the model
        leaves out, e.g. an SR-3000 under ambient light. For a still camera.
    scale_frames : int
        Frames the scale is estimated from.
    """

    min_amplitude: float = 5.0
    keep_raw: bool = True
    batch: int = 64
    noise: NoiseModel | None = None
    flags: FlagParams = field(default_factory=FlagParams)
    noise_from_recording: bool = False
    scale_frames: int = 64


def recording_noise_model(rec) -> NoiseModel | None:
    """The noise model a recording states in its ``/meta`` attributes, or None.

    Raises
    ------
    InputError
        The attributes are there but not a valid model.
    """
    meta = rec.meta
    if meta is None:
        return None
    try:
        return NoiseModel.from_attrs(meta.attrs)
    except (TypeError, ValueError) as exc:
        raise input_error(rec.path, f"/meta noise attributes: {exc}") from None


def decode_recording(recording, output, *, options: DecodeOptions | None = None, created: str | None = None,
                     progress: bool = False) -> Path:
    """Decode ``/raw`` with the seed paper's eq. (1)-(2) into a new recording, with per-pixel flags.

    Parameters
    ----------
    recording : path-like or Recording
        Input with ``/raw`` taps.
    output : path-like
        Output recording (written atomically): ``/distance`` [m] (NaN where
        saturated or below ``min_amplitude``), ``/amplitude``, ``/intensity``,
        ``/flags`` (uint8 bits named in its attributes, :mod:`rimproc.flags`);
        ``/camera``, ``/meta`` and ``/truth`` carried over. The root attribute
        ``flags_params`` (JSON) records the thresholds and the noise model used.
    options : DecodeOptions, optional
    created : str, optional
        Root ``created`` attribute (ISO 8601) of the output; default the input's (reproducible bytes).
    progress : bool
        Show a progress bar.

    Returns
    -------
    Path
        ``output``.
    """
    from rimproc.decode import DecodeParams, decode
    from rimproc.flags import pixel_flags
    from rimproc.io import derive_recording

    opts = options or DecodeOptions()
    if opts.batch < 1:
        raise input_error(None, f"batch must be at least 1, got {opts.batch}")
    with as_recording(recording) as rec:
        if rec.raw is None:
            raise input_error(rec.path, "has no /raw taps to decode (depth-only recording)")
        params = DecodeParams(modulation_hz=rec.sensor.modulation_hz, min_amplitude=opts.min_amplitude)
        noise = opts.noise if opts.noise is not None else recording_noise_model(rec)
        scale = None
        if opts.noise_from_recording and noise is not None:
            from rimproc.flags import variance_scale_map

            if rec.num_frames < 8:
                raise input_error(rec.path, f"has {rec.num_frames} frames; the recording's noise scale needs 8")
            pick = np.unique(np.linspace(0, rec.num_frames - 1, min(opts.scale_frames, rec.num_frames)).astype(int))
            scale = variance_scale_map(np.stack([rec.read("raw", int(k)) for k in pick]), noise)

        def decode_block(start, blocks):
            out = decode(blocks["raw"], params)
            return {"distance": out.distance_m, "amplitude": out.amplitude, "intensity": out.offset,
                    "flags": pixel_flags(blocks["raw"], out, noise, opts.flags, scale)}

        attrs = {"flags_params": json.dumps({**asdict(opts.flags), "tap_z": opts.flags.tap_z,
                                             "min_amplitude": opts.min_amplitude,
                                             "noise_model": asdict(noise) if noise else None,
                                             "noise_scale_median": None if scale is None else float(np.median(scale))},
                                            sort_keys=True)}
        if created:
            attrs["created"] = created
        return derive_recording(rec, output, decode_block, keep=("raw",) if opts.keep_raw else (),
                                batch=opts.batch, attrs=attrs, progress=progress, desc="decode",
                                dataset_attrs={"flags": dict(FLAG_BITS)})
