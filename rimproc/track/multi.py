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

from dataclasses import dataclass, field

import numpy as np

from rimproc.camera import pixel_rays
from rimproc.model import Distortion, Intrinsics
from rimproc.track.background import Background, BackgroundParams, foreground_mask
from rimproc.track.condensation import Condensation, CondensationParams, initialise, state_box_px
from rimproc.track.threshold import Cluster, ClusterParams, assign, clean_mask, find_clusters
from rimproc.track.trajectory import box_position_cam

__all__ = ["METHODS", "TrackerParams", "TrackOutput", "MultiTracker"]

#: Tracking methods by name.
METHODS = ("condensation", "threshold")


@dataclass(frozen=True)
class TrackerParams:
    """Parameters of the multi-person tracker.

    Attributes
    ----------
    method : {"condensation", "threshold"}
    gate_m : float
        Largest 3D distance [m] between a track's predicted body centre and a
        cluster's for an assignment.
    timeout_s : float
        A track unsupported for longer than this dies [s].
    support_rho : float
        A Condensation track without a cluster counts as seen in a frame when
        its particles' weighted mean rho reaches this.
    body_depth_m : float
        Visible surface to body centre along the ray [m].
    velocity_smoothing : float
        Weight of the newest velocity in the exponential average of a track's 3D velocity.
    """

    method: str = "condensation"
    background: BackgroundParams = field(default_factory=BackgroundParams)
    clusters: ClusterParams = field(default_factory=ClusterParams)
    condensation: CondensationParams = field(default_factory=CondensationParams)
    gate_m: float = 0.7
    timeout_s: float = 1.0
    support_rho: float = 0.85
    body_depth_m: float = 0.12
    velocity_smoothing: float = 0.5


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
        rho of the Condensation estimate (1 for the threshold filter).
    position_cam_m : (3,) float or None
        Body centre in the camera frame [m].
    """

    id: int
    box_px: np.ndarray
    confidence: float
    position_cam_m: np.ndarray | None


@dataclass
class _Track:
    id: int
    filt: Condensation | None
    position_cam_m: np.ndarray
    velocity_cam_m_s: np.ndarray
    box_px: np.ndarray
    last_seen_s: float
    born_s: float

    def predicted(self, t_s: float) -> np.ndarray:
        return self.position_cam_m + self.velocity_cam_m_s * (t_s - self.last_seen_s)


def _cluster_body_centre(cl: Cluster, body_depth_m: float) -> np.ndarray:
    c = cl.centroid_cam_m
    return c + body_depth_m * c / np.linalg.norm(c)


def _inside(box: np.ndarray, u: float, v: float) -> bool:
    return box[0] <= u <= box[2] and box[1] <= v <= box[3]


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
    ...     outputs = tracker.step(t, frame)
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

    def step(self, t_s: float, distance_m: np.ndarray) -> list[TrackOutput]:
        """Process one frame at time ``t_s`` [s]; returns the tracks seen in it."""
        p = self.params
        d = np.asarray(distance_m, dtype=np.float64)
        dt = 0.0 if self._last_t is None else float(t_s - self._last_t)
        fg = clean_mask(foreground_mask(d, self.background, p.background), p.clusters)
        clusters, labels = find_clusters(d, fg, self.rays_cam, self.intr.fy, p.clusters)
        centres = [_cluster_body_centre(c, p.body_depth_m) for c in clusters]
        # association of clusters to tracks by predicted 3D body centre
        cost = np.full((len(self.tracks), len(clusters)), np.inf)
        for i, tr in enumerate(self.tracks):
            pred = tr.predicted(t_s)
            for j, c in enumerate(centres):
                cost[i, j] = np.linalg.norm(c - pred)
        pairs = dict(assign(cost, p.gate_m))
        outputs: list[TrackOutput] = []
        claimed = {j: i for i, j in pairs.items()}
        for i, tr in enumerate(self.tracks):
            j = pairs.get(i)
            if p.method == "threshold":
                if j is None:
                    continue
                box, pos, conf = clusters[j].box_px, centres[j], 1.0
            else:
                others = np.zeros_like(fg)
                for jj, ii in claimed.items():
                    if ii != i:
                        others |= labels == jj
                own_fg = fg & ~others
                est = tr.filt.step(d, ~own_fg, dt)
                box = state_box_px(est.state, d, self.intr.fx, self.intr.fy)
                pos = box_position_cam(d, own_fg, box, self.intr, self.dist, p.body_depth_m)
                conf = est.rho_mean
                if pos is not None:
                    # box size at the person's range rather than at the centre pixel's
                    r_person = float(np.linalg.norm(pos)) - p.body_depth_m
                    box = state_box_px(est.state, d, self.intr.fx, self.intr.fy, range_m=r_person)
                seen = (j is not None or conf >= p.support_rho) and pos is not None
                if not seen:
                    tr.box_px = box
                    continue
            if dt > 0:
                v_new = (pos - tr.position_cam_m) / max(t_s - tr.last_seen_s, dt)
                a = p.velocity_smoothing
                tr.velocity_cam_m_s = a * v_new + (1 - a) * tr.velocity_cam_m_s
            tr.position_cam_m, tr.box_px, tr.last_seen_s = pos, box, t_s
            outputs.append(TrackOutput(tr.id, np.asarray(box, float), float(conf), pos))
        # births from clusters that no track explains
        for j, cl in enumerate(clusters):
            if j in claimed:
                continue
            cu, cv = 0.5 * (cl.box_px[0] + cl.box_px[2]), 0.5 * (cl.box_px[1] + cl.box_px[3])
            if any(_inside(tr.box_px, cu, cv) for tr in self.tracks):
                continue
            if p.method == "threshold":
                tr = _Track(self._new_id(), None, centres[j], np.zeros(3), cl.box_px, t_s, t_s)
                self.tracks.append(tr)
                outputs.append(TrackOutput(tr.id, cl.box_px.copy(), 1.0, centres[j]))
                continue
            own_fg = labels == j
            filt, _ = initialise(d, ~own_fg, cl.box_px, self.intr.fx, self.intr.fy, p.condensation, self.rng,
                                 range_m=cl.median_range_m)
            if filt is None:
                continue
            tr = _Track(self._new_id(), filt, centres[j], np.zeros(3), cl.box_px, t_s, t_s)
            self.tracks.append(tr)
            outputs.append(TrackOutput(tr.id, cl.box_px.copy(), 1.0, centres[j]))
        # deaths
        self.tracks = [tr for tr in self.tracks if t_s - tr.last_seen_s <= p.timeout_s]
        self._last_t = t_s
        return outputs
