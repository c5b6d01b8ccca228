"""Which blob is which LED: the board's grid found by its outline, oriented by the cue LED."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rimproc.calib.targets.board import LedBoard
from rimproc.calib.targets.detection import TargetParams

__all__ = ["identify_board", "identify_board_among"]


def _hull(pts: np.ndarray) -> np.ndarray:
    """Indices of the convex-hull vertices of ``pts`` (M, 2), in hull order."""
    import cv2

    return cv2.convexHull(pts.astype(np.float32).reshape(-1, 1, 2), returnPoints=False).ravel()


def _quad_corners(pts: np.ndarray) -> np.ndarray | None:
    """The 4 convex-hull vertices with the sharpest turns (the grid's corners), in hull order.

    Edge LEDs on the hull turn by a few degrees (lens distortion bends the grid's
    sides), the corners by about 90 degrees.
    """
    idx = _hull(pts)
    if len(idx) < 4:
        return None
    h = pts[idx].astype(float)
    a = h - np.roll(h, 1, axis=0)
    b = np.roll(h, -1, axis=0) - h
    turn = np.abs(np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], np.sum(a * b, axis=1)))
    keep = np.sort(np.argsort(turn)[-4:])
    return h[keep]


def identify_board(centroid_px: np.ndarray, board: LedBoard | None = None,
                   params: TargetParams = TargetParams()) -> dict[str, np.ndarray] | None:
    """Label image blobs with the board's LED ids using the grid and the cue LED.

    Parameters
    ----------
    centroid_px : (M, 2) float
        Blob centroids [px]: the grid LEDs (at least ``params.min_board_leds``
        of them) and the cue.
    board : LedBoard, optional
        Default :meth:`LedBoard.default`.
    params : TargetParams
        ``grid_tolerance`` is used.

    Returns
    -------
    dict id -> (2,) float, or None
        Centroid of each grid LED found and of the cue (id ``board.cue_id``);
        None when the blobs do not form the board (wrong count, no consistent
        grid, or the cue does not fix the labelling uniquely).

    Notes
    -----
    For each blob taken as the cue, the remaining blobs' convex hull gives the
    grid's 4 corners; for each of the 8 assignments of these corners to the
    grid corners (4 rotations, 2 mirror senses) a homography maps the image to
    grid coordinates; it is accepted when every LED falls within
    ``grid_tolerance`` pitches of a distinct node, refined on all nodes, and
    when it maps the candidate cue to within half ``grid_tolerance`` of the
    board's cue position (true cues lie within 0.06 pitch on the rendered
    fields, 0.15 with spots blurred to a sigma of 2 px; a stray standing in
    for a cue cut off by the border under a turned grid lay at 0.21). The
    cue's place is asymmetric, so exactly one assignment survives. With LEDs
    missing (at least ``min_board_leds`` found), the outline's corners are
    also tried as those of the grid short of an edge row and/or column (that
    edge cut off by the image border), and every LED must lie within half
    ``grid_tolerance`` of its node under the homography refined on all of
    them; a lost corner LED leaves no such outline, and the station is refused.
    """
    return _identify(centroid_px, board, params)[0]


def _outlines(board: LedBoard, n_leds: int) -> list[np.ndarray]:
    """Grid corners (4, 2) (col, row) of the outlines ``n_leds`` found LEDs may have.

    The whole grid, and the grids short of one edge row and/or column (an edge of the
    board cut off by the image border) that still hold ``n_leds`` nodes.
    """
    out = []
    for nc in (board.cols, board.cols - 1):
        for nr in (board.rows, board.rows - 1):
            if nc < 2 or nr < 2 or nc * nr < n_leds:
                continue
            for c0 in sorted({0, board.cols - nc}):
                for r0 in sorted({0, board.rows - nr}):
                    out.append(np.array([[c0, r0], [c0 + nc - 1, r0], [c0 + nc - 1, r0 + nr - 1],
                                         [c0, r0 + nr - 1]], dtype=float))
    return out


def _identify(centroid_px: np.ndarray, board: LedBoard | None,
              params: TargetParams) -> tuple[dict[str, np.ndarray] | None, float]:
    """:func:`identify_board`, and its cue's distance from its place [pitches] (inf when None)."""
    board = board or LedBoard.default()
    pts = np.asarray(centroid_px, dtype=float).reshape(-1, 2)
    n_grid = board.rows * board.cols
    n_min = min(max(int(params.min_board_leds), 4), n_grid)
    if not n_min + 1 <= len(pts) <= n_grid + 1:
        return None, np.inf
    grid = _Grid.of(board)
    outlines = _outlines(board, len(pts) - 1)
    found = []
    for ci in _hull(pts):  # the cue lies outside the grid, so on the hull of all blobs
        rest_idx = np.delete(np.arange(len(pts)), ci)
        quad = _quad_corners(pts[rest_idx])
        if quad is None:
            continue
        for corners_g in outlines:
            for mirror in (False, True):
                q = quad[::-1] if mirror else quad
                for rot in range(4):
                    got = _label(pts, ci, rest_idx, np.roll(q, rot, axis=0), corners_g, grid, params,
                                 partial=len(rest_idx) < n_grid)
                    if got is not None:
                        found.append((ci, rest_idx, got[0], got[1]))
    if len({(c, tuple(o)) for c, _, o, _ in found}) != 1:
        return None, np.inf
    ci, rest_idx, order, cue_off = found[0]
    out = {board.ids[order[k]]: pts[rest_idx[k]] for k in range(len(order))}
    out[board.cue_id] = pts[ci]
    return out, cue_off


@dataclass(frozen=True)
class _Grid:
    """The board in grid coordinates (col, row): its LEDs', its cue's, and which LED sits at each node."""

    leds: np.ndarray
    cue: np.ndarray
    node_index: dict

    @classmethod
    def of(cls, board: LedBoard) -> "_Grid":
        leds = np.column_stack([board.points_m[:, 0] / board.pitch_m + (board.cols - 1) / 2.0,
                                (board.rows - 1) / 2.0 - board.points_m[:, 1] / board.pitch_m])
        cue = np.array([board.cue_point_m[0] / board.pitch_m + (board.cols - 1) / 2.0,
                        (board.rows - 1) / 2.0 - board.cue_point_m[1] / board.pitch_m])
        return cls(leds, cue, {(int(round(c)), int(round(r))): k for k, (c, r) in enumerate(leds)})


def _label(pts, ci, rest_idx, src, corners_g, grid: _Grid, params, partial):
    """Node of each LED (indices into the board) and the cue's distance, under one corner assignment; or None.

    ``src`` are the image's outline corners taken as the grid corners ``corners_g``; ``ci`` the
    candidate cue's row of ``pts``, ``rest_idx`` the others'.
    """
    import cv2

    gc, cue_g, node_index = grid.leds, grid.cue, grid.node_index
    tol = params.grid_tolerance
    rest = pts[rest_idx]
    H, _ = cv2.findHomography(src, corners_g, 0)
    if H is None:
        return None
    g = cv2.perspectiveTransform(rest.reshape(-1, 1, 2), H).reshape(-1, 2)
    nodes = np.round(g)
    if np.max(np.abs(g - nodes)) > tol:
        return None
    keys = [(int(a), int(b)) for a, b in nodes]
    if len(set(keys)) != len(keys) or any(k not in node_index for k in keys):
        return None
    order = np.array([node_index[k] for k in keys])
    H2, _ = cv2.findHomography(rest, gc[order], 0)
    if H2 is None:
        return None
    if partial:
        # LEDs missing: the nodes must fit their LEDs closely, not just round to them (a grid short
        # of a column stretched over the whole board's outline rounds at a third of a pitch)
        fit = cv2.perspectiveTransform(rest.reshape(-1, 1, 2), H2).reshape(-1, 2)
        if np.max(np.linalg.norm(fit - gc[order], axis=1)) > tol / 2:
            return None
    g2 = cv2.perspectiveTransform(pts[[ci]].reshape(-1, 1, 2), H2).reshape(2)
    cue_off = float(np.linalg.norm(g2 - cue_g))
    if cue_off > tol / 2:
        return None
    if params.front_only:
        # the LEDs shine to the front only, so the image is never the board's mirror:
        # grid (col right, row down) and image (u right, v down) keep their orientation
        at = {int(o): k for k, o in enumerate(order)}
        corner = [node_index[(int(c), int(r))] for c, r in corners_g[[0, 1, 3]]]
        o0 = rest[at[corner[0]]]
        oc, orow = rest[at[corner[1]]] - o0, rest[at[corner[2]]] - o0
        if oc[0] * orow[1] - oc[1] * orow[0] <= 0:
            return None
    return order, cue_off


def _same_labelling(a: dict, b: dict) -> bool:
    """Whether two labellings give every LED the same centre."""
    return a.keys() == b.keys() and all(np.allclose(a[i], b[i]) for i in a)


def identify_board_among(centroid_px: np.ndarray, board: LedBoard | None = None,
                         params: TargetParams = TargetParams(), max_strays: int = 3) -> dict[str, np.ndarray] | None:
    """:func:`identify_board` on candidates that may hold a few strays, brightest first.

    Parameters
    ----------
    centroid_px : (M, 2) float
        Candidate centroids [px], ordered by decreasing brightness.
    board : LedBoard, optional
    params : TargetParams
    max_strays : int
        Most strays tolerated among the ``K + k`` brightest candidates (K the
        board's LEDs and cue).

    Returns
    -------
    dict id -> (2,) float, or None
        The labelling found at the smallest ``k`` that gives any, when its cue
        lies clearly nearest its place (see Notes); None otherwise.

    Notes
    -----
    A stray brighter than the dimmest LEDs (a residual of the scene's edges, a
    reflection) lies outside the board's grid, so it is a vertex of the convex
    hull of the ``K + k`` brightest candidates: for ``k = 0 .. max_strays``
    every choice of ``k`` hull vertices is left out and the rest identified.
    For ``k <= 1`` boards short of LEDs (down to ``params.min_board_leds``) are
    tried after the whole one: the brightest ``m + k`` for ``m = K - 1, ...``
    (LEDs cut off by the border, or an oblique board's far side dimmer than a stray).
    The grid is symmetric, so only the cue fixes the labelling, and a stray
    near the cue's place can stand in for it under another rotation: of the
    labellings found at the smallest ``k``, the one whose cue lies nearest its
    place (by the homography of the grid LEDs) is taken when it is within half
    ``grid_tolerance`` and every other labelling's cue lies over twice as far;
    otherwise None (ambiguous).
    """
    from itertools import combinations

    board = board or LedBoard.default()
    pts = np.asarray(centroid_px, dtype=float).reshape(-1, 2)
    n = board.rows * board.cols + 1
    n_min = min(max(int(params.min_board_leds), 4), n - 1) + 1
    for k in range(0, max_strays + 1):
        # the whole board first, then (with at most one stray among the brightest: each stray left out
        # multiplies the tries) boards short of a few LEDs, cut off by the border or dimmer than the strays
        for m in (range(n, n_min - 1, -1) if k <= 1 else (n,)):
            if len(pts) < m + k:
                continue
            top = pts[:m + k]
            hull = _hull(top) if k else np.zeros(0, int)
            tries = [_identify(np.delete(top, list(drop), axis=0), board, params)
                     for drop in combinations(hull.tolist(), k)]
            tries = [(f, off) for f, off in tries if f is not None]
            if not tries:
                continue
            # the grid is symmetric, so the cue alone fixes the labelling, and a stray near the cue's place
            # can stand in for it under another rotation of the grid: the labelling whose cue sits clearly
            # nearest its place (half as far as any other labelling's; each is within half the grid tolerance)
            best, off = min(tries, key=lambda t: t[1])
            others = [o for f, o in tries if not _same_labelling(f, best)]
            return best if all(o > 2 * off for o in others) else None
    return None
