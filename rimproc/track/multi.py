"""Several people: one particle set a person, births from threshold clusters, identities, deaths.

Each frame: the threshold filter's clusters (:mod:`.threshold`) are assigned to
the live tracks by the Hungarian method on 3D distance with a gate; each
Condensation track is then updated with its own background mask, in which the
clusters assigned to *other* tracks count as background, so that two particle
sets do not merge on one person when people cross. Clusters no track explains
start new tracks (the seed's initialisation on that frame and cluster box); a
track that has neither a cluster nor a good histogram match for ``timeout_s``
dies. The threshold baseline uses the same association with the clusters'
boxes as its output.

References
----------
Seed paper, section 4.2, 4.3.3 and Figure 8 (several people in one set, left
open there); Koller-Meier (2000) for multi-object Condensation.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from rimproc.camera import pixel_rays, project
from rimproc.model import Distortion, Intrinsics
from rimproc.track.background import Background, foreground_mask
from rimproc.track.boxes import (connected_to as _connected_to, covered as _covered, inside as _inside, iou as _iou,
                                 window_mask as _window_mask)
from rimproc.track.condensation import Condensation, initialise
from rimproc.track.duplicates import duplicate_ids
from rimproc.track.limbs import join_limbs, limbs_of
from rimproc.track.occlusion import down_to_floor, hidden_below, occluded_side
from rimproc.track.params import METHODS, TrackerParams
from rimproc.track.split import floor_xy, split_cluster, split_wide
from rimproc.track.threshold import assign, clean_mask, find_clusters
from rimproc.track.trajectory import body_centre_world, box_position_cam

__all__ = ["METHODS", "TrackerParams", "TrackOutput", "MultiTracker"]

@dataclass(frozen=True)
class TrackOutput:
    """One track's output in one frame.

    Attributes
    ----------
    id : int
        Identity (1, 2, ...).
    box_px : (4,) float
        u_min, v_min, u_max, v_max [px].
    confidence : float
        Weighted mean rho of the Condensation particles (1 for the threshold filter).
    position_m : (3,) float
        Body centre [m] in ``frame_name``.
    frame_name : str
        "world" when the camera pose was given, else "camera".
    """

    id: int
    box_px: np.ndarray
    confidence: float
    position_m: np.ndarray
    frame_name: str


@dataclass
class _Track:
    id: int
    filt: Condensation | None
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    box_px: np.ndarray
    last_seen_s: float
    born_s: float
    previous_box_px: np.ndarray | None = None
    height_m: float | None = None      # body centre height while wholly in view (world frame)
    seen_at_border: bool = False       # its box touched the image border when last seen
    apart_from: set = field(default_factory=set)  # tracks seen in one frame with it, their boxes apart

    def predicted(self, t_s: float) -> np.ndarray:
        return self.position_m + self.velocity_m_s * (t_s - self.last_seen_s)


def _piece_distance(delta_m: np.ndarray, frame_name: str) -> float:
    """How far a cluster's body centre lies from a person seen in the frame, for the piece rule [m].

    In the world frame, on the floor (x, y). In the camera frame, whose y points down the image,
    the smaller of the distances in camera x, z (the plane nearest the floor: a torso and its legs,
    clusters with rows lost between them, lie 1 m apart in height and had been two people, side by
    side at 25 Hz without a pose or a floor in view) and in camera x, y (the image plane: a piece
    whose range is off, a person cut by the image side). Camera x, z alone had made edge 25 Hz worse
    (MOTA .913 / .859 -> .826 / .783: a second track on a leaving person).
    """
    d = np.asarray(delta_m, float)
    if frame_name == "world":
        return float(np.linalg.norm(d[:2]))
    return float(min(np.linalg.norm(d[[0, 2]]), np.linalg.norm(d[:2])))


def _gap_px(a: np.ndarray, b: np.ndarray) -> float:
    """Pixels between two boxes (0 when they touch or overlap)."""
    return max(b[0] - a[2] - 1, a[0] - b[2] - 1, b[1] - a[3] - 1, a[1] - b[3] - 1, 0.0)


class MultiTracker:
    """Track several people through a range sequence, frame by frame.

    Parameters
    ----------
    background : Background
    intrinsics : Intrinsics
    distortion : Distortion
    params : TrackerParams
    rng : numpy.random.Generator

    Examples
    --------
    >>> tracker = MultiTracker(bg, intr, dist, TrackerParams(), np.random.default_rng(0))  # doctest: +SKIP
    >>> for t, frame in zip(time_s, frames):                                            # doctest: +SKIP
    ...     outputs = tracker.step(t, frame, T_world_cam)
    """

    def __init__(self, background: Background, intrinsics: Intrinsics, distortion: Distortion,
                 params: TrackerParams, rng: np.random.Generator):
        if params.method not in METHODS:
            raise ValueError(f"unknown method {params.method!r}; choose from {METHODS}")
        self.background = background
        self.intr, self.dist = intrinsics, distortion
        self.params = params
        self.rng = rng
        h, w = background.mean_m.shape
        self.rays_cam = pixel_rays(w, h, intrinsics, distortion)[:, :, 0, :]
        self.tracks: list[_Track] = []
        self._next_id = 1
        self._last_t: float | None = None

    def _new_id(self) -> int:
        i = self._next_id
        self._next_id += 1
        return i

    def _measure(self, d: np.ndarray, pixels_vu: np.ndarray, T_world_cam, raw: np.ndarray | None = None):
        """Tight box and body centre of a person's pixels (v, u); None when there are none.

        ``d`` is the (median-filtered) range image the pixels were found in;
        ``raw``, when given, the unfiltered one the horizontal position is taken from.
        """
        if pixels_vu.shape[0] == 0:
            return None
        vv, uu = pixels_vu[:, 0], pixels_vu[:, 1]
        r = d[vv, uu]
        med = float(np.median(r))
        keep = np.abs(r - med) < self.params.person_depth_m
        vv, uu, r = vv[keep], uu[keep], r[keep]
        if vv.size < self.params.clusters.min_pixels // 2 or vv.size == 0:
            return None
        box = np.array([uu.min(), vv.min(), uu.max(), vv.max()], float)
        if T_world_cam is not None:
            pts = self.rays_cam[vv, uu] * r[:, None]
            xy_pts = pts
            if raw is not None:
                rr = raw[vv, uu]
                ok = np.isfinite(rr)
                if ok.sum() >= max(vv.size // 2, 1):
                    xy_pts = self.rays_cam[vv[ok], uu[ok]] * rr[ok, None]
            # cut by the image's bottom edge (close to the camera): the feet are out of view, the top is
            # not, so the body centre is the share of the top's height above the floor as for a standing person
            cut = vv.max() >= d.shape[0] - 2
            pos = body_centre_world(xy_pts, T_world_cam, self.params.body_depth_m, height_points_cam=pts,
                                    floor_snap_m=np.inf if cut else 0.35)
        else:
            # the range of the person's own pixels: the box's other pixels are the background behind them
            # (between the legs, beside the arms), whose range had put the centre up to 0.9 m too far
            mine = np.zeros(d.shape, bool)
            mine[vv, uu] = True
            pos = box_position_cam(d, mine, box, self.intr, self.dist, self.params.body_depth_m)
            if pos is None:
                return None
        return box, pos

    def _cut(self, box: np.ndarray) -> bool:
        """Whether a box touches the image border (the person is partly out of view)."""
        h, w = self.rays_cam.shape[:2]
        return box[0] <= 0 or box[1] <= 0 or box[2] >= w - 1 or box[3] >= h - 1

    def _size_changed(self, cluster_box: np.ndarray, est_box: np.ndarray) -> bool:
        """Whether a track's own cluster is much larger or smaller than its Condensation box."""
        cw, ch = cluster_box[2] - cluster_box[0] + 1, cluster_box[3] - cluster_box[1] + 1
        ew, eh = est_box[2] - est_box[0] + 1, est_box[3] - est_box[1] + 1
        lo, hi = 1.0 / self.params.reinit_ratio, self.params.reinit_ratio
        return not (lo <= cw / ew <= hi and lo <= ch / eh <= hi)

    def _gate(self, tr: _Track, t_s: float) -> float:
        """A track's association gate [m]: ``gate_m``, grown while it coasts unseen."""
        unseen = max(t_s - tr.last_seen_s - 1e-9, 0.0)
        return self.params.gate_m + self.params.coast_gate_m_s * unseen if unseen > 0.3 else self.params.gate_m

    def _cost(self, t_s: float, meas, floor_only=None) -> np.ndarray:
        """3D distance of each track's prediction to each measurement; inf beyond the track's gate.

        ``floor_only[j]`` (given in the world frame only): measurement ``j`` is of a part hidden below by
        something nearer (:func:`.occlusion.hidden_below`), whose body centre height is unknown, so only the
        horizontal distance counts. A head seen above a nearer person has its body centre, taken from the head as
        from a whole body, 0.7 m too high: in 3D it fell outside the gate and the track took a piece of
        the person behind instead (three people crossing at 25 Hz).
        """
        cost = np.full((len(self.tracks), len(meas)), np.inf)
        for i, tr in enumerate(self.tracks):
            pred, gate = tr.predicted(t_s), self._gate(tr, t_s)
            for j, m in enumerate(meas):
                if m is not None:
                    axes = 2 if floor_only is not None and floor_only[j] else 3
                    dist = float(np.linalg.norm((m[1] - pred)[:axes]))
                    cost[i, j] = dist if dist <= gate else np.inf
        return cost

    def _in_view(self, pos: np.ndarray, T_world_cam) -> bool:
        """Whether a body centre projects into the image (a person hidden there, not gone)."""
        p_cam = pos if T_world_cam is None else T_world_cam[:3, :3].T @ (pos - T_world_cam[:3, 3])
        if p_cam[2] <= 0.1:
            return False
        u, v = project(p_cam, self.intr, self.dist)
        h, w = self.rays_cam.shape[:2]
        return 0 <= u < w and 0 <= v < h

    def _split_merged(self, t_s, d, clusters, labels, meas, T_world_cam, raw):
        """Split each cluster on which two or more tracks' predictions fall (:mod:`.split`).

        Returns the clusters, labels and measurements with every split cluster
        replaced by its parts, and the indices of parts: ``{index: "tracks" or "wide"}``, a
        part of a split between tracks' predictions or of a cluster wider than one person.
        """
        p = self.params
        if not clusters:
            return clusters, labels, meas, {}
        cost = self._cost(t_s, meas, None if T_world_cam is None else [self._hidden_below(c, d) for c in clusters])
        near = {}
        for i in range(len(self.tracks)):
            # a track unseen for a while may be hidden behind the very person whose cluster its prediction falls
            # on: it claims no part of it (it takes a whole cluster when the person comes back)
            if t_s - self.tracks[i].last_seen_s > p.reid_min_unseen_s:
                continue
            if np.isfinite(cost[i]).any():
                near.setdefault(int(np.argmin(cost[i])), []).append(i)
            elif (j := self._falls_on(self.tracks[i].predicted(t_s), d, clusters, labels, T_world_cam)) is not None:
                # beyond the gate of every cluster's measurement but on a cluster in the image: the cluster
                # holds several people and its measurement is of none of them (three people merged in one)
                near.setdefault(j, []).append(i)
        out, parts_idx = [], {}
        for j, cl in enumerate(clusters):
            who = near.get(j, [])
            parts, kind = None, "tracks"
            if len(who) >= 2:
                seeds = np.array([floor_xy(self._to_cam(self.tracks[i].predicted(t_s), T_world_cam), T_world_cam)
                                  for i in who])
                parts = split_cluster(cl, d, self.rays_cam, seeds, T_world_cam, p.body_depth_m,
                                      p.clusters.min_pixels, p.split)
            if parts is None:
                # wider than one person and of two full heights: people side by side (e.g. walking in together);
                # with a head each unless two tracks fall on it (they tell there are several people)
                parts, kind = split_wide(cl, d, self.rays_cam, T_world_cam, p.split.wide_m, p.clusters.min_pixels,
                                         p.split if len(who) < 2 else replace(p.split, head_dip_m=None)), "wide"
            if parts is None:
                out.append(cl)
                continue
            for part in parts:
                if part is not None:
                    parts_idx[len(out)] = kind
                    out.append(part)
        if not parts_idx:
            return clusters, labels, meas, {}
        labels = np.full_like(labels, -1)
        for k, cl in enumerate(out):
            labels[cl.pixels[:, 0], cl.pixels[:, 1]] = k
        return out, labels, [self._measure(d, c.pixels, T_world_cam, raw) for c in out], parts_idx

    def _join_limbs(self, d, clusters, labels, meas, claimed, parts, T_world_cam, raw) -> None:
        """:func:`.limbs.join_limbs` with this tracker's sizes and measurement (with ``join_limbs``); heights with a
        camera pose."""
        if not self.params.join_limbs:
            return
        c = self.params.clusters
        top_m = None if T_world_cam is None else (lambda cl: float(np.percentile(
            self.rays_cam[cl.pixels[:, 0], cl.pixels[:, 1]] @ T_world_cam[2, :3] * d[cl.pixels[:, 0], cl.pixels[:, 1]]
            + T_world_cam[2, 3], 98.0)))
        limbs = limbs_of(clusters, meas, claimed, c.merge_gap_px, c.merge_distance_m, top_m, split_parts=parts)
        join_limbs(d, clusters, labels, meas, limbs, lambda pix: self._measure(d, pix, T_world_cam, raw))

    def _falls_on(self, pos: np.ndarray, d: np.ndarray, clusters, labels: np.ndarray, T_world_cam) -> int | None:
        """The cluster a predicted body centre projects onto in the image and that has pixels at its range, or None.

        At its range: ``min_pixels // 2`` of the cluster's pixels within ``person_depth_m / 2`` of the
        range of the body's front. A person hidden behind someone nearer projects onto the nearer
        one's cluster, which has no pixel at the hidden person's range: it is not split for them.
        """
        p = self.params
        p_cam = self._to_cam(pos, T_world_cam)
        if p_cam[2] <= 0.1:
            return None
        u, v = (int(round(float(x))) for x in project(p_cam, self.intr, self.dist))
        h, w = labels.shape
        if not (0 <= u < w and 0 <= v < h) or labels[v, u] < 0:
            return None
        j = int(labels[v, u])
        r = d[clusters[j].pixels[:, 0], clusters[j].pixels[:, 1]]
        front_m = float(np.linalg.norm(p_cam)) - p.body_depth_m
        at_range = int(np.count_nonzero(np.abs(r - front_m) < 0.5 * p.person_depth_m))
        return j if at_range >= p.clusters.min_pixels // 2 else None

    @staticmethod
    def _to_cam(pos: np.ndarray, T_world_cam) -> np.ndarray:
        """A position of the track's frame in the camera frame."""
        return pos if T_world_cam is None else T_world_cam[:3, :3].T @ (pos - T_world_cam[:3, 3])

    def _associate(self, t_s: float, clusters, meas, floor_only=None) -> dict[int, int]:
        """Track index -> cluster index: by predicted 3D body centre, then by overlap in the image.

        ``floor_only[j]``: cluster ``j`` is compared on the floor plane only (see :meth:`_cost`).
        """
        p = self.params
        cost = self._cost(t_s, meas, floor_only)
        pairs = dict(assign(cost, p.gate_m + p.coast_gate_m_s * p.coast_s))
        # second stage: tracks and clusters left over that overlap in the image (a person half out of the
        # picture or a noisy 3D centre moves the body centre by more than the gate)
        free_t = [i for i in range(len(self.tracks)) if i not in pairs]
        free_c = [j for j in range(len(clusters)) if j not in pairs.values() and meas[j] is not None]
        if free_t and free_c:
            c2 = np.array([[1.0 - _iou(self.tracks[i].box_px, clusters[j].box_px) for j in free_c] for i in free_t])
            for a, b in assign(c2, 1.0 - p.overlap_iou):
                pairs[free_t[a]] = free_c[b]
        return pairs

    def _births(self, t_s, d, clusters, labels, meas, claimed, parts, frame_name) -> list[TrackOutput]:
        """New tracks from the clusters that no track explains (not a part of a tracked person)."""
        p = self.params
        born: list[TrackOutput] = []
        for j, cl in enumerate(clusters):
            if j in claimed or meas[j] is None:
                continue
            cu, cv = 0.5 * (cl.box_px[0] + cl.box_px[2]), 0.5 * (cl.box_px[1] + cl.box_px[3])
            # a part of a tracked person (split off by a range jump) is no new person; a part of a split is
            if j not in parts and any(_inside(b, cu, cv) for tr in self.tracks for b in (tr.box_px, tr.previous_box_px)
                                      if b is not None):
                continue
            box, pos = meas[j]
            # (a part of a cluster wider than one person is a guess made without any track: near a person seen
            # in this frame it is half of that person, split across a body seen obliquely or with an arm out)
            if parts.get(j) != "tracks" and any(
                    t_s == tr.last_seen_s and _piece_distance(pos - tr.position_m, frame_name) < p.merge_inside_m
                    for tr in self.tracks):
                continue    # a piece of a person seen in this frame (an arm or half a body cut off by a range jump)
            filt = None
            if p.method == "condensation":
                filt, _ = initialise(d, labels != j, cl.box_px, self.intr.fx, self.intr.fy, p.condensation,
                                     self.rng, range_m=cl.median_range_m)
                if filt is None and not (self._cut(cl.box_px) or occluded_side(
                        cl.box_px, cl.median_range_m, d, p.band_px, p.person_depth_m)):
                    continue    # a person cut by the image border or by something nearer is born without one
            tr = self._reidentify(t_s, pos, box)
            if tr is not None:     # a hidden person back where no coasting prediction expected them
                tr.filt, tr.position_m, tr.velocity_m_s, tr.box_px, tr.last_seen_s = filt, pos, np.zeros(3), box, t_s
            else:
                tr = _Track(self._new_id(), filt, pos, np.zeros(3), box, t_s, t_s)
                self.tracks.append(tr)
            born.append(TrackOutput(tr.id, box.copy(), 1.0, pos, frame_name))
        return born

    def _hidden_below(self, cl, d: np.ndarray) -> bool:
        """:func:`.occlusion.hidden_below` of a cluster, with this tracker's ``band_px`` and ``person_depth_m``."""
        return hidden_below(cl.box_px, cl.median_range_m, d, self.params.band_px, self.params.person_depth_m)

    def _down_to_floor(self, o: TrackOutput, d: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
        """:func:`.occlusion.down_to_floor` of an output box (world frame)."""
        p = self.params
        return down_to_floor(o.box_px, o.position_m, d, T_world_cam, self.intr, self.dist, self.rays_cam,
                             p.body_depth_m, p.person_depth_m, p.body_radius_m, p.clusters.min_part_pixels)

    def _record_apart(self, outputs: list[TrackOutput]) -> None:
        """Note the pairs of tracks seen in this frame with ``apart_px`` or more between their boxes."""
        if self.params.apart_px is None:
            return
        for a in outputs:
            for b in outputs:
                if a.id != b.id and _gap_px(a.box_px, b.box_px) >= self.params.apart_px:
                    self._by_id(a.id).apart_from.add(b.id)

    def _by_id(self, track_id: int) -> _Track:
        return next(tr for tr in self.tracks if tr.id == track_id)

    def _reidentify(self, t_s: float, pos: np.ndarray, box: np.ndarray) -> _Track | None:
        """The coasting track a new person inside the image most likely is, or None.

        A person who comes out from behind something appears inside the image, not at its border,
        within walking reach (``reid_speed_m_s`` times the time unseen, plus the gate) of where
        their track was last seen; the nearest such coasting track takes them. A person entering
        at the border is new. The prediction need not be near: behind the occluder the person may
        have turned.
        """
        p = self.params
        if self._cut(box):
            return None
        best, best_d = None, np.inf
        for tr in self.tracks:
            unseen = t_s - tr.last_seen_s
            if unseen < p.reid_min_unseen_s:
                continue
            dist = float(np.linalg.norm((pos - tr.position_m)[:2]))
            if dist <= p.reid_speed_m_s * unseen + p.gate_m and dist < best_d:
                best, best_d = tr, dist
        return best

    def _keep_height(self, tr: _Track, pos: np.ndarray, box: np.ndarray, T_world_cam,
                     partial_view: bool = False) -> np.ndarray:
        """The body centre with the track's height while its box touches the image's side or top,
        or while what it was measured from is a part of the person (``partial_view``: its cluster
        is hidden below by something nearer, or a Condensation track is seen by its particles alone).

        A person cut by the image's side or top shows a part whose top is not the head, so the
        height from the visible top is wrong (by up to 0.6 m on a person leaving at a corner);
        a head above someone nearer gives a body centre 0.7 m too high; the foreground in a
        particle window without a cluster is a piece of the person (a hand 3 px from the side as
        the person leaves: 0.39 m too low). The height measured while the person was wholly in
        view is kept instead.
        """
        if T_world_cam is None:
            return pos
        w = self.rays_cam.shape[1]
        if not (box[0] <= 0 or box[1] <= 0 or box[2] >= w - 1 or partial_view):
            # wholly in view, or cut by the bottom edge only (close to the camera: the measurement already
            # takes the body centre as a share of the visible top's height, and keeping another height
            # would part the track from its measurements)
            if not self._cut(box):
                tr.height_m = float(pos[2])
            return pos
        if tr.height_m is None:
            return pos
        return np.array([pos[0], pos[1], tr.height_m])

    def _update_velocity(self, tr: _Track, pos: np.ndarray, t_s: float, dt: float, world: bool) -> None:
        """Blend the velocity from the last seen position to ``pos`` into the track's (horizontal in the world frame,
        at most ``max_speed_m_s``)."""
        p = self.params
        v_new = (np.asarray(pos, float) - tr.position_m) / max(t_s - tr.last_seen_s, dt)
        if world:
            v_new[2] = 0.0        # people walk on the floor: a body centre's height does not coast
        speed = float(np.linalg.norm(v_new))
        if speed > p.max_speed_m_s:
            v_new *= p.max_speed_m_s / speed   # a jump of the measurement (a head-only window), not of the person
        tr.velocity_m_s = p.velocity_smoothing * v_new + (1 - p.velocity_smoothing) * tr.velocity_m_s

    def _merge_duplicates(self, outputs: list[TrackOutput], T_world_cam, t_s: float) -> list[TrackOutput]:
        """End the younger of two tracks seen in this frame that are one person tracked twice (:mod:`.duplicates`)."""
        ended = duplicate_ids(outputs, {tr.id: tr for tr in self.tracks}, self.params, t_s,
                              lambda pos: self._to_cam(pos, T_world_cam))
        if not ended:
            return outputs
        self.tracks = [tr for tr in self.tracks if tr.id not in ended]
        return [o for o in outputs if o.id not in ended]

    def step(self, t_s: float, distance_m: np.ndarray, T_world_cam: np.ndarray | None = None,
             raw_distance_m: np.ndarray | None = None) -> list[TrackOutput]:
        """Process one frame at time ``t_s`` [s]; returns the tracks seen in it.

        Parameters
        ----------
        t_s : float
            Frame time [s].
        distance_m : (H, W) float
            Range image [m].
        T_world_cam : (4, 4) float, optional
            Camera pose of this frame; positions are then in the world frame.
        raw_distance_m : (H, W) float, optional
            The frame before the median filter (``distance_m`` after it); the
            horizontal body position is then the median of its unfiltered
            points (the filter moves silhouette-edge pixels to the background
            range, a bias away from the camera).
        """
        p = self.params
        frame_name = "camera" if T_world_cam is None else "world"
        d = np.asarray(distance_m, dtype=np.float64)
        dt = 0.0 if self._last_t is None else float(t_s - self._last_t)
        fg = clean_mask(foreground_mask(d, self.background, p.background), p.clusters)
        clusters, labels = find_clusters(d, fg, self.rays_cam, self.intr.fy, p.clusters, self.background.sigma_m,
                                         self.intr.fx)
        raw = None if raw_distance_m is None else np.asarray(raw_distance_m, dtype=np.float64)
        meas = [self._measure(d, c.pixels, T_world_cam, raw) for c in clusters]
        clusters, labels, meas, parts = self._split_merged(t_s, d, clusters, labels, meas, T_world_cam, raw)
        hidden_below = [self._hidden_below(c, d) for c in clusters]
        pairs = self._associate(t_s, clusters, meas, None if T_world_cam is None else hidden_below)
        claimed = {j: i for i, j in pairs.items()}
        self._join_limbs(d, clusters, labels, meas, claimed, parts, T_world_cam, raw)
        outputs: list[TrackOutput] = []
        for tr in self.tracks:
            tr.previous_box_px = tr.box_px.copy()
        for i, tr in enumerate(self.tracks):
            j = pairs.get(i)
            if p.method == "threshold" or tr.filt is None:
                # (a Condensation track born on a person cut by the image border, whose particles the
                # seed's start rule did not start: its cluster is its measurement until they start on it)
                if j is None:
                    continue
                if tr.filt is None and p.method == "condensation":
                    tr.filt, _ = initialise(d, labels != j, clusters[j].box_px, self.intr.fx, self.intr.fy,
                                            p.condensation, self.rng, range_m=clusters[j].median_range_m)
                box, pos = meas[j]
                conf = 1.0
            else:
                others = np.zeros_like(fg)
                for jj, ii in claimed.items():
                    if ii != i:
                        others |= labels == jj
                own_fg = fg & ~others
                est = tr.filt.step(d, ~own_fg, dt)
                conf = est.rho_mean
                box = est.box_px
                m = window = None
                if p.refine_box:
                    # what the particles see: the track's own foreground inside their box grown by the margin
                    sel = _window_mask(own_fg, box, p.refine_margin)
                    window = self._measure(d, np.argwhere(sel), T_world_cam, raw)
                    m = window
                    if j is not None:
                        # the person's extent: the track's own cluster counts whole (the particles' box is a
                        # noisy, often offset estimate; a window around it can cut off the head or the feet),
                        # other unclaimed foreground only inside the window and attached to the cluster
                        own = labels == j
                        m = self._measure(d, np.argwhere(_connected_to(sel, own) | own), T_world_cam, raw)
                if m is None and j is not None:
                    m = meas[j]
                seen = m is not None and (j is not None or conf >= p.support_rho)
                if seen and j is None and (any(_iou(m[0], clusters[jj].box_px) > p.duplicate_iou for jj in claimed)
                                           or _covered(m[0], [clusters[jj].box_px for jj in claimed])
                                           > p.duplicate_cover):
                    seen = False  # the particles sit on a person another track holds: a duplicate, not seen
                if not seen:
                    tr.box_px = box
                    continue
                box, pos = m if p.refine_box else (box, m[1])
                seen_box = window[0] if window is not None else box
                from_particles = window is not None and (
                    j is None or (p.particle_estimate and (j in parts or self._cut(clusters[j].box_px))))
                if from_particles:
                    # the cluster is missing, split from a merged one or cut by the image border: the particle
                    # estimate (the track's own foreground inside the estimate's grown box) gives box and centre
                    box, pos = window
                elif j is not None and meas[j] is not None:
                    # the body centre from the whole of the track's own cluster (the centre's height is a share
                    # of the top's; unclaimed foreground in the window is no part of it)
                    pos = meas[j][1]
                if j is not None and ((j not in parts and self._size_changed(clusters[j].box_px, est.box_px))
                                      or _iou(seen_box, meas[j][0]) < p.reinit_iou):
                    # the person entered the image further, sat down or stood up, or the particles left the
                    # person's own cluster: the target histogram and box size are taken anew from the cluster
                    # (the seed's initialisation), the identity stays
                    filt, _ = initialise(d, labels != j, clusters[j].box_px, self.intr.fx, self.intr.fy,
                                         p.condensation, self.rng, range_m=clusters[j].median_range_m)
                    if filt is not None:
                        tr.filt = filt
                        box, pos = meas[j]
            if dt > 0:
                self._update_velocity(tr, pos, t_s, dt, world=T_world_cam is not None)
            pos = self._keep_height(tr, pos, box, T_world_cam, partial_view=j is None or hidden_below[j])
            tr.position_m, tr.box_px, tr.last_seen_s = pos, box, t_s
            outputs.append(TrackOutput(tr.id, np.asarray(box, float), float(conf), pos, frame_name))
        outputs += self._births(t_s, d, clusters, labels, meas, claimed, parts, frame_name)
        outputs = self._merge_duplicates(outputs, T_world_cam, t_s)
        if p.floor_box and T_world_cam is not None:
            outputs = [replace(o, box_px=self._down_to_floor(o, d, T_world_cam)) for o in outputs]
        for o in outputs:
            self._by_id(o.id).seen_at_border = self._cut(o.box_px)
        self._record_apart(outputs)
        # deaths: gone when unseen for timeout_s after it was last seen at the image border and is predicted
        # out of the image (the person left), else when unseen for coast_s (hidden inside the image, where
        # the person may have turned behind the occluder: the prediction leaving the image proves nothing)
        self.tracks = [tr for tr in self.tracks if t_s - tr.last_seen_s <= p.timeout_s
                       or (t_s - tr.last_seen_s <= p.coast_s
                           and (not tr.seen_at_border or self._in_view(tr.predicted(t_s), T_world_cam)))]
        self._last_t = t_s
        return outputs
