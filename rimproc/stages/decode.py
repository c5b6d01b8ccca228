"""Stage: decode the four taps of a recording into distance, amplitude and intensity."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from rimproc.errors import input_error
from rimproc.io import as_recording

__all__ = ["DecodeOptions", "decode_recording"]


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
    """

    min_amplitude: float = 5.0
    keep_raw: bool = True
    batch: int = 64


def decode_recording(recording, output, *, options: DecodeOptions | None = None, created: str | None = None,
                     progress: bool = False) -> Path:
    """Decode ``/raw`` with the seed paper's eq. (1)-(2) into a new recording.

    Parameters
    ----------
    recording : path-like or Recording
        Input with ``/raw`` taps.
    output : path-like
        Output recording (written atomically): ``/distance`` [m] (NaN where
        saturated or below ``min_amplitude``), ``/amplitude``, ``/intensity``;
        ``/camera``, ``/meta`` and ``/truth`` carried over.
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
    from rimproc.io import derive_recording

    opts = options or DecodeOptions()
    if opts.batch < 1:
        raise input_error(None, f"batch must be at least 1, got {opts.batch}")
    with as_recording(recording) as rec:
        if rec.raw is None:
            raise input_error(rec.path, "has no /raw taps to decode (depth-only recording)")
        params = DecodeParams(modulation_hz=rec.sensor.modulation_hz, min_amplitude=opts.min_amplitude)

        def decode_block(start, blocks):
            out = decode(blocks["raw"], params)
            return {"distance": out.distance_m, "amplitude": out.amplitude, "intensity": out.offset}

        return derive_recording(rec, output, decode_block, keep=("raw",) if opts.keep_raw else (),
                                batch=opts.batch, attrs={"created": created} if created else None,
                                progress=progress, desc="decode")
