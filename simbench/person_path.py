"""Who walks where: a person of a scene (:class:`PersonSpec`) and their path in time (:class:`PathTimeline`).

The body that walks it is :class:`simbench.humans.Humanoid`; these are the
plain parts a scene (:mod:`simbench.scene`) needs without loading the
humanoid: the validated specification and where on its path, facing which
way, a person is at a scene time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["PersonSpec", "PathTimeline", "WALK_BLEND_S", "CORNER_TURN_M", "TURN_RATE_RAD_S", "smoothstep"]

#: Time to blend from standing into the walk at the start and back at the end [s].
WALK_BLEND_S = 0.4
#: Arc length over which the heading turns at a waypoint corner [m].
CORNER_TURN_M = 0.5
#: Turning rate on the spot at the last waypoint [rad/s]; at least WALK_BLEND_S.
TURN_RATE_RAD_S = math.pi


@dataclass(frozen=True)
class PersonSpec:
    """A person of a scene: who, where, how fast, and whether they sit down at the end.

    Attributes
    ----------
    id : int
        > 0; the instance id in ``/truth/instance`` and ``people/ids``.
    waypoints_m : tuple of (x, y)
        World floor points [m] walked along in order (at least one).
    speed_m_s : float
        Path speed [m/s]; the clip's cadence is scaled to match it.
    clip : str
        DeepMimic clip name (``humanoid3d_<clip>.txt`` in pybullet_data).
    height_m : float
        Standing height [m] the body is scaled to.
    start_s : float
        Scene time [s] the walk starts; the person stands at the first waypoint before.
    sit_at_end : bool
        Sit down on a chair whose seat centre is at the last waypoint: the walk
        stops in front of it (along the final heading, by the seated feet's
        forward offset, about a quarter of the height), the person turns, and
        the pelvis moves back and down onto the seat, feet planted.
    sit_duration_s : float
        Time [s] from standing to seated.
    seat_height_m : float
        Height of the chair's seat [m]; the thighs rest on it.
    final_heading_rad : float or None
        Facing direction [rad] at the end (seated or standing); default the
        last walking heading (a sitter then stops past the seat and sits back
        onto it; to walk up to a chair and sit, give the heading turned round).
    reflectance : float
        NIR albedo of the clothes, in [0, 1] (used by the renderer).
    materials : bool
        Body parts of their own materials (:mod:`simbench.materials`): skin on the
        face and hands, dark hair on the top and back of the head, clothes
        (albedo ``reflectance``) elsewhere. Off: the whole body is clothes.
    pauses_s : tuple of float
        Time [s] the person stands still at each waypoint before walking on,
        in waypoint order (missing entries are 0): ``[0, 8]`` walks to the
        second waypoint, stands there for 8 s, then walks on. The walk blends
        out before and in after each pause, as at the start and the end.
    """

    id: int
    waypoints_m: tuple[tuple[float, float], ...]
    speed_m_s: float = 1.2
    clip: str = "walk"
    height_m: float = 1.75
    start_s: float = 0.0
    sit_at_end: bool = False
    sit_duration_s: float = 1.5
    seat_height_m: float = 0.45
    final_heading_rad: float | None = None
    reflectance: float = 0.45
    pauses_s: tuple[float, ...] = ()
    materials: bool = False

    def __post_init__(self):
        set_ = object.__setattr__
        if isinstance(self.id, bool) or not isinstance(self.id, (int, np.integer)) or self.id <= 0:
            raise ValueError(f"PersonSpec.id must be a positive integer, got {self.id!r}")
        set_(self, "id", int(self.id))
        try:
            wp = tuple((float(x), float(y)) for x, y in self.waypoints_m)
        except (TypeError, ValueError):
            raise ValueError(f"PersonSpec.waypoints_m must be a list of (x, y) pairs, got {self.waypoints_m!r}") from None
        if not wp or not np.all(np.isfinite(wp)):
            raise ValueError("PersonSpec.waypoints_m needs at least one finite (x, y) point")
        set_(self, "waypoints_m", wp)
        for name in ("speed_m_s", "height_m", "sit_duration_s", "seat_height_m"):
            set_(self, name, _finite(name, getattr(self, name), positive=True))
        set_(self, "start_s", _finite("start_s", self.start_s))
        try:
            pauses = tuple(float(x) for x in self.pauses_s)
        except (TypeError, ValueError):
            raise ValueError(f"PersonSpec.pauses_s must be a list of durations, got {self.pauses_s!r}") from None
        if len(pauses) > len(wp) or not all(math.isfinite(x) and x >= 0.0 for x in pauses):
            raise ValueError(f"PersonSpec.pauses_s must hold at most one finite duration >= 0 a waypoint, "
                             f"got {self.pauses_s!r}")
        set_(self, "pauses_s", pauses)
        set_(self, "reflectance", _finite("reflectance", self.reflectance))
        if not 0.0 <= self.reflectance <= 1.0:
            raise ValueError(f"PersonSpec.reflectance must be in [0, 1], got {self.reflectance!r}")
        if self.final_heading_rad is not None:
            set_(self, "final_heading_rad", _finite("final_heading_rad", self.final_heading_rad))
        if not isinstance(self.clip, str) or not self.clip:
            raise ValueError(f"PersonSpec.clip must be a clip name, got {self.clip!r}")
        if not isinstance(self.sit_at_end, (bool, np.bool_)):
            raise ValueError(f"PersonSpec.sit_at_end must be true or false, got {self.sit_at_end!r}")
        set_(self, "sit_at_end", bool(self.sit_at_end))


def _finite(name: str, value, positive: bool = False) -> float:
    """``value`` as a finite float (> 0 if ``positive``), else ValueError naming the field."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not math.isfinite(number) or (positive and number <= 0.0):
        need = "a finite number > 0" if positive else "a finite number"
        raise ValueError(f"PersonSpec.{name} must be {need}, got {value!r}")
    return number


def _wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _waypoint_arcs(points) -> np.ndarray:
    """Arc length [m] of each given waypoint along the polyline through them."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])


def _distinct_points(points) -> np.ndarray:
    """(x, y) points without consecutive duplicates, shape (n, 2)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9
    return pts[keep]


def smoothstep(u: float) -> float:
    """3u^2 - 2u^3 on [0, 1] (zero slope at both ends), clamped outside."""
    u = min(max(u, 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)


class PathTimeline:
    """Where on its path a person is at a scene time, and which way they face.

    Parameters
    ----------
    spec : PersonSpec
    sit_step_back_m : float
        With ``spec.sit_at_end``: how far the pelvis moves back while sitting
        down with the feet planted [m]. The walk then ends that far in front
        of the last waypoint along the final heading (the seat is at the last
        waypoint; the person stops in front of it).

    Notes
    -----
    Arc length walked: a(t) = speed * clip(t - start_s, 0, L / speed), L the
    polyline length; the position is the polyline point at arc length a.
    The heading is the segment direction atan2(dy, dx), turning linearly in
    arc length over :data:`CORNER_TURN_M` around each inner waypoint (shorter
    on short segments). After arriving (t_arrive = start_s + L / speed) the
    person turns on the spot to ``final_heading_rad`` at
    :data:`TURN_RATE_RAD_S`, taking at least :data:`WALK_BLEND_S`.
    """

    def __init__(self, spec: PersonSpec, sit_step_back_m: float = 0.0):
        pts = _distinct_points(spec.waypoints_m)
        #: where the person ends: the last waypoint (the seat's centre when sitting) [m]
        self.end_xy_m = pts[-1].copy()
        if spec.sit_at_end and sit_step_back_m > 0.0:
            seg = np.diff(pts, axis=0)
            final = spec.final_heading_rad
            if final is None:
                final = math.atan2(seg[-1, 1], seg[-1, 0]) if len(seg) else 0.0
            stand = pts[-1] + sit_step_back_m * np.array([math.cos(final), math.sin(final)])
            pts = _distinct_points(np.vstack([pts[:-1], stand[None]]))
        self.points_m = pts
        seg = np.diff(pts, axis=0)
        self.segment_length_m = np.linalg.norm(seg, axis=1)
        self.cumulative_m = np.concatenate([[0.0], np.cumsum(self.segment_length_m)])
        self.length_m = float(self.cumulative_m[-1])
        self.segment_heading_rad = np.arctan2(seg[:, 1], seg[:, 0]) if len(seg) else np.zeros(0)
        walk_end = float(self.segment_heading_rad[-1]) if len(seg) else 0.0
        walk_start = float(self.segment_heading_rad[0]) if len(seg) else (
            spec.final_heading_rad if spec.final_heading_rad is not None else 0.0)
        if not len(seg):
            walk_end = walk_start
        self.start_heading_rad = walk_start
        self.walk_end_heading_rad = walk_end
        self.final_heading_rad = walk_end if spec.final_heading_rad is None else spec.final_heading_rad
        self.speed_m_s = spec.speed_m_s
        self.start_s = spec.start_s
        self.arrive_s = spec.start_s + self.length_m / spec.speed_m_s
        #: walking legs between pauses: (start time [s], end time [s], arc length at the start [m])
        self.legs = [(self.start_s, self.arrive_s, 0.0)]
        pauses = [(float(a), d) for a, d in zip(_waypoint_arcs(spec.waypoints_m), spec.pauses_s) if d > 0.0]
        inner = [(a, d) for a, d in pauses if 0.0 < a < self.length_m]
        if pauses and pauses[0][0] == 0.0:  # a pause at the first waypoint delays the start
            self.start_s = spec.start_s + pauses[0][1]
        if inner or self.start_s != spec.start_s:
            self.legs, t, arc = [], self.start_s, 0.0
            for a, d in inner + [(self.length_m, 0.0)]:
                t_end = t + (a - arc) / spec.speed_m_s
                self.legs.append((t, t_end, arc))
                t, arc = t_end + d, a
            self.arrive_s = self.legs[-1][1]
        turn = abs(_wrap_angle(self.final_heading_rad - walk_end))
        self.turn_s = max(WALK_BLEND_S, turn / TURN_RATE_RAD_S)
        #: time the person stands at the end of the walk facing the final heading [s]
        self.settled_s = self.arrive_s + self.turn_s

    def arc_at(self, time_s: float) -> float:
        """Arc length walked at a scene time [m]."""
        if len(self.legs) == 1:
            return min(max(time_s - self.start_s, 0.0) * self.speed_m_s, self.length_m)
        arc = 0.0
        for t0, t1, a0 in self.legs:
            if time_s <= t0:
                return arc
            arc = min(a0 + (time_s - t0) * self.speed_m_s, self.length_m)
            if time_s < t1:
                return arc
            arc = a0 + (t1 - t0) * self.speed_m_s
        return min(arc, self.length_m)

    def walking_at(self, time_s: float) -> tuple[float, float] | None:
        """``(leg start, leg end)`` [s] of the walking leg at a scene time; None while standing."""
        for t0, t1, _ in self.legs:
            if t0 < time_s < t1:
                return t0, t1
        return None

    def walked_time_s(self, time_s: float) -> float:
        """Time spent walking up to a scene time [s] (pauses left out): the walk clip's clock."""
        if len(self.legs) == 1:
            return time_s - self.start_s
        total = 0.0
        for t0, t1, _ in self.legs:
            if time_s <= t0:
                break
            total += min(time_s, t1) - t0
        return total

    def point_at_arc(self, arc_m: float) -> np.ndarray:
        """World (x, y) [m] of the path point at an arc length, shape (2,)."""
        if self.length_m == 0.0:
            return self.points_m[0].copy()
        x = np.interp(arc_m, self.cumulative_m, self.points_m[:, 0])
        y = np.interp(arc_m, self.cumulative_m, self.points_m[:, 1])
        return np.array([x, y])

    def heading_at_arc(self, arc_m: float) -> float:
        """Walking heading [rad] at an arc length, blended around corners."""
        h = self.segment_heading_rad
        if len(h) == 0:
            return self.start_heading_rad
        i = int(np.clip(np.searchsorted(self.cumulative_m, arc_m, side="right") - 1, 0, len(h) - 1))
        heading = float(h[i])
        # corner at the start of segment i (between i-1 and i) and at its end (between i and i+1)
        for corner in (i, i + 1):
            if corner <= 0 or corner >= len(h):
                continue
            half = min(0.5 * CORNER_TURN_M, 0.5 * self.segment_length_m[corner - 1], 0.5 * self.segment_length_m[corner])
            d = arc_m - self.cumulative_m[corner]
            if abs(d) < half:
                delta = _wrap_angle(float(h[corner] - h[corner - 1]))
                return _wrap_angle(float(h[corner - 1]) + delta * (d + half) / (2.0 * half))
        return heading

    def heading_at(self, time_s: float) -> float:
        """Facing direction [rad] from world +x, anticlockwise, at a scene time."""
        if time_s <= self.arrive_s:
            return self.heading_at_arc(self.arc_at(time_s))
        u = smoothstep((time_s - self.arrive_s) / self.turn_s)
        delta = _wrap_angle(self.final_heading_rad - self.walk_end_heading_rad)
        return _wrap_angle(self.walk_end_heading_rad + u * delta)
