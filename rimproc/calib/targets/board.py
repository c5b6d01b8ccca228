"""The LED test field's layout: the contract between the LED-field renderer and the target extractor.

The renderer places LEDs exactly at ``LedBoard.default().points_m`` and
``.cue_point_m``; the extractor (:mod:`rimproc.calib.targets.identification`)
identifies them by the same layout.

References
----------
Kahlmann, Remondino, Guillaume: "Range imaging technology: new developments
and applications for people identification and tracking", sec. 3.2 (planar
field of 25 NIR LEDs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["LedBoard"]


@dataclass(frozen=True)
class LedBoard:
    """Planar LED test field: a grid of LEDs plus one orientation-cue LED.

    Board frame (metres): origin at the centre of the grid, x to the right and
    y up as seen from the front (the LED side), z out of the LED face towards
    the viewer (right-handed). All LEDs lie in the plane z = 0 and emit towards
    +z. A camera in front of the board therefore has its optical axis roughly
    along -z of the board.

    Default layout (:meth:`default`): 5 x 5 grid, pitch 0.10 m, centred at the
    origin, so x, y in {-0.2, -0.1, 0, 0.1, 0.2} m. Ids are the strings
    "0" .. "24", row-major from the top-left LED seen from the front:
    ``id = 5*row + col``, ``x = (col - 2) * 0.10``, ``y = (2 - row) * 0.10``
    ("0" at (-0.2, +0.2), "4" at (+0.2, +0.2), "24" at (+0.2, -0.2)).
    The orientation cue is ONE extra LED with id "cue" at
    (+0.30, +0.15, 0) m: one pitch to the right of the right column, half a
    pitch below the top row. It lies on no grid line and no diagonal, so each
    of the 8 symmetries of the square grid (rotations and mirror images) moves
    it to a different place: it fixes the labelling uniquely.

    Attributes
    ----------
    ids : tuple of str
        Target ids of the grid LEDs, in the order of ``points_m``.
    points_m : (K, 3) float
        Grid LED centres in the board frame [m].
    cue_point_m : (3,) float
        The orientation-cue LED centre in the board frame [m].
    cue_id : str
        Id of the cue LED ("cue").
    rows, cols : int
        Grid shape.
    pitch_m : float
        Grid spacing [m].
    """

    ids: tuple[str, ...]
    points_m: np.ndarray
    cue_point_m: np.ndarray
    cue_id: str = "cue"
    rows: int = 5
    cols: int = 5
    pitch_m: float = 0.10

    @classmethod
    def grid(cls, rows: int = 5, cols: int = 5, pitch_m: float = 0.10,
             cue_offset_pitch: tuple[float, float] = (1.0, -0.5)) -> "LedBoard":
        """A ``rows x cols`` grid centred at the origin with the cue beside its top-right LED.

        Parameters
        ----------
        rows, cols : int
            Grid shape.
        pitch_m : float
            Spacing [m].
        cue_offset_pitch : (2,) float
            Cue position relative to the top-right grid LED, in pitches (x right, y up).
        """
        col, row = np.meshgrid(np.arange(cols), np.arange(rows))
        col, row = col.ravel(), row.ravel()
        x = (col - (cols - 1) / 2.0) * pitch_m
        y = ((rows - 1) / 2.0 - row) * pitch_m
        pts = np.stack([x, y, np.zeros_like(x)], axis=1)
        top_right = np.array([(cols - 1) / 2.0 * pitch_m, (rows - 1) / 2.0 * pitch_m, 0.0])
        cue = top_right + np.array([cue_offset_pitch[0], cue_offset_pitch[1], 0.0]) * pitch_m
        pts.setflags(write=False)
        cue.setflags(write=False)
        return cls(ids=tuple(str(i) for i in range(rows * cols)), points_m=pts,
                   cue_point_m=cue, rows=rows, cols=cols, pitch_m=pitch_m)

    @classmethod
    def default(cls) -> "LedBoard":
        """The project's LED field: 5 x 5 LEDs, 0.10 m pitch, cue at (+0.30, +0.15, 0) m."""
        return cls.grid()

    @property
    def size_m(self) -> float:
        """Largest extent of the grid [m] (used for relative accuracy 1:N)."""
        return float(max(self.rows - 1, self.cols - 1) * self.pitch_m)

    def all_ids(self) -> tuple[str, ...]:
        """Grid ids followed by the cue id."""
        return self.ids + (self.cue_id,)

    def all_points_m(self) -> np.ndarray:
        """(K+1, 3) grid points followed by the cue point [m]."""
        return np.vstack([self.points_m, self.cue_point_m[None, :]])
