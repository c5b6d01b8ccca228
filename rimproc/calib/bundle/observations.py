"""Image observations of known targets for the bundle adjustment, and POINTS.json I/O.

POINTS.json (DESIGN.md): ``{"image_size": [W, H], "object_points": {id: [x, y, z]},
"stations": [{"name": str, "points": {id: [u, v]}}]}``, ids are strings,
object points in metres, image points in pixels (centres at integers).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rimproc.errors import input_error

__all__ = ["Observations", "read_points_json", "observations_from_mapping", "observations_to_mapping",
           "MIN_STATIONS",
           "MIN_POINTS_PER_STATION"]

#: A self-calibrating network needs at least this many stations.
MIN_STATIONS = 4
#: A station with fewer observed targets carries no pose of its own and is refused.
MIN_POINTS_PER_STATION = 6


@dataclass(frozen=True)
class Observations:
    """Targets seen from stations: everything the adjustment needs.

    Attributes
    ----------
    image_size : (int, int)
        Image width and height [px].
    target_ids : tuple of str
        Target ids, in the order of ``object_points_m``.
    object_points_m : (K, 3) float
        Nominal target coordinates in the object (board) frame [m]; the
        adjustment holds them by weak priors (datum of the free network).
    station_names : tuple of str
        One name per station.
    station_index : (N,) int
        Station of each observation.
    target_index : (N,) int
        Target of each observation (index into ``target_ids``).
    uv_px : (N, 2) float
        Measured image coordinates [px].
    range_m : (N,) float or None
        Measured ToF distance (radial) to the target [m], NaN where unknown;
        None when there are no ranges at all.
    uv_sigma_px : (N,) float or None
        Standard deviation of each observation's image coordinates as its
        detector estimates it [px] (the disc fit's), NaN where the detector
        has no estimate; None when no observation has one. The adjustment
        estimates what these mean for the real precision (variance
        components, :mod:`rimproc.calib.bundle.vce`).
    """

    image_size: tuple[int, int]
    target_ids: tuple[str, ...]
    object_points_m: np.ndarray
    station_names: tuple[str, ...]
    station_index: np.ndarray
    target_index: np.ndarray
    uv_px: np.ndarray
    range_m: np.ndarray | None = None
    uv_sigma_px: np.ndarray | None = None

    @property
    def num_stations(self) -> int:
        return len(self.station_names)

    @property
    def num_targets(self) -> int:
        return len(self.target_ids)

    @property
    def num_observations(self) -> int:
        return int(self.uv_px.shape[0])

    def station(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(target indices (n,), uv (n, 2)) of station ``i``."""
        m = self.station_index == i
        return self.target_index[m], self.uv_px[m]

    def with_ranges(self, range_m: np.ndarray | None) -> "Observations":
        """A copy with other ranges (or none)."""
        return dataclasses.replace(self, range_m=range_m)

    def with_uv_sigma(self, uv_sigma_px: np.ndarray | None) -> "Observations":
        """A copy with other per-observation image sigmas (or none)."""
        return dataclasses.replace(self, uv_sigma_px=uv_sigma_px)

    def validate(self, source: str | Path | None = None) -> None:
        """Refuse (InputError, one line) a network the adjustment cannot solve."""
        w, h = self.image_size
        if not (w > 0 and h > 0):
            raise input_error(source, f"image_size must be two positive integers, got {list(self.image_size)}")
        if self.num_stations < MIN_STATIONS:
            raise input_error(source, f"{self.num_stations} station(s); a self-calibrating network needs "
                                      f"at least {MIN_STATIONS}")
        if not np.all(np.isfinite(self.uv_px)) or not np.all(np.isfinite(self.object_points_m)):
            raise input_error(source, "non-finite image or object coordinates")
        if self.uv_sigma_px is not None:
            sig = np.asarray(self.uv_sigma_px, float)
            known = np.isfinite(sig)
            if sig.shape != (self.num_observations,) or not known.any() \
                    or not np.all(np.isnan(sig) | (known & (sig > 0))):
                raise input_error(source, "image sigmas must be one positive number (or NaN) an observation")
        counts = np.bincount(self.station_index, minlength=self.num_stations)
        for name, c in zip(self.station_names, counts):
            if c < MIN_POINTS_PER_STATION:
                raise input_error(source, f"station {name!r} sees {c} target(s); at least "
                                          f"{MIN_POINTS_PER_STATION} are needed")
        seen = np.unique(self.target_index)
        if seen.size < MIN_POINTS_PER_STATION:
            raise input_error(source, f"only {seen.size} distinct targets observed")
        # Unknowns: 9 intrinsics + 6 a station + 3 a seen target; the weak point priors
        # only fix the datum (7), so the images alone must out-number the rest.
        unknowns = 9 + 6 * self.num_stations + 3 * seen.size - 7
        if 2 * self.num_observations <= unknowns:
            raise input_error(source, f"under-determined network: {2 * self.num_observations} image "
                                      f"coordinates for {unknowns} unknowns")


def observations_from_mapping(doc, source: str | Path | None = None) -> Observations:
    """Build :class:`Observations` from a parsed POINTS.json document (validated).

    Parameters
    ----------
    doc : mapping
        ``{"image_size": [W, H], "object_points": {id: [x, y, z]}, "stations":
        [{"name": str, "points": {id: [u, v]}, "ranges": {id: d_m} (optional)}]}``.
    source : path, optional
        Named in error messages.
    """
    if not isinstance(doc, dict):
        raise input_error(source, "not a JSON object")
    for key in ("image_size", "object_points", "stations"):
        if key not in doc:
            raise input_error(source, f"missing key {key!r}")
    try:
        w, h = (_whole(v) for v in doc["image_size"])
    except (TypeError, ValueError):
        raise input_error(source, "image_size must be [W, H], two whole numbers") from None
    obj = doc["object_points"]
    if not isinstance(obj, dict) or not obj:
        raise input_error(source, "object_points must be a non-empty {id: [x, y, z]} object")
    ids = tuple(str(k) for k in obj)
    try:
        pts = np.array([[_number(c) for c in obj[k]] for k in obj], dtype=float)
    except (TypeError, ValueError):
        raise input_error(source, "object_points values must be [x, y, z] numbers") from None
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise input_error(source, "object_points values must be [x, y, z]")
    index = {k: i for i, k in enumerate(ids)}
    stations = doc["stations"]
    if not isinstance(stations, list):
        raise input_error(source, "stations must be a list")
    names, si, ti, uv, rng = [], [], [], [], []
    any_range = False
    for s_idx, st in enumerate(stations):
        if not isinstance(st, dict) or not isinstance(st.get("points"), dict):
            raise input_error(source, f"station {s_idx} must be {{'name': str, 'points': {{id: [u, v]}}}}")
        name = str(st.get("name", f"station{s_idx}"))
        if name in names:
            raise input_error(source, f"station name {name!r} appears twice (names must be unique)")
        ranges = st.get("ranges") or {}
        if not isinstance(ranges, dict):
            raise input_error(source, f"station {name!r}: ranges must be an {{id: d_m}} object")
        for k in ranges:
            if str(k) not in st["points"]:
                raise input_error(source, f"station {name!r}: range for target {k!r}, which it does not observe")
        for k, val in st["points"].items():
            k = str(k)
            if k not in index:
                raise input_error(source, f"station {name!r}: unknown target id {k!r}")
            try:
                u, v = (_number(c) for c in val)
            except (TypeError, ValueError):
                raise input_error(source, f"station {name!r}, target {k!r}: point must be [u, v]") from None
            r = ranges.get(k)
            if r is not None:
                try:
                    r = _number(r)
                except (TypeError, ValueError):
                    r = math.nan
                if not (math.isfinite(r) and r > 0):
                    raise input_error(source, f"station {name!r}, target {k!r}: range must be a positive "
                                              f"finite distance [m], got {ranges.get(k)!r}")
            names_idx = len(names)
            si.append(names_idx)
            ti.append(index[k])
            uv.append((u, v))
            any_range |= r is not None
            rng.append(float(r) if r is not None else math.nan)
        names.append(name)
    obs = Observations((w, h), ids, pts, tuple(names), np.array(si, dtype=int), np.array(ti, dtype=int),
                       np.array(uv, dtype=float).reshape(-1, 2), np.array(rng) if any_range else None)
    obs.validate(source)
    return obs


def _number(v) -> float:
    """A JSON number as float (TypeError for text, booleans, lists, null)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise TypeError(f"not a number: {v!r}")
    return float(v)


def _whole(v) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not float(v).is_integer():
        raise ValueError(f"not a whole number: {v!r}")
    return int(v)


class _DuplicateKey(ValueError):
    pass


def _unique_keys(pairs):
    """``object_pairs_hook`` of json: a key given twice is an error (the last would silently win)."""
    out = {}
    for k, v in pairs:
        if k in out:
            raise _DuplicateKey(k)
        out[k] = v
    return out


def read_points_json(path: str | Path) -> Observations:
    """Read and validate a POINTS.json file (InputError with one line on any problem).

    Ids (of targets and within each station) and station names must be unique,
    numbers finite (NaN and Infinity are refused) and ranges positive.
    """
    path = Path(path)

    def no_constant(name):
        raise ValueError(f"{name} is not a number POINTS.json may hold")

    try:
        doc = json.loads(path.read_text(), object_pairs_hook=_unique_keys, parse_constant=no_constant)
    except FileNotFoundError:
        raise input_error(path, "no such file") from None
    except IsADirectoryError:
        raise input_error(path, "is a folder, not a POINTS.json file") from None
    except _DuplicateKey as exc:
        raise input_error(path, f"the id {exc.args[0]!r} is given twice in one object (ids must be unique)") from None
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise input_error(path, f"not readable JSON ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    return observations_from_mapping(doc, path)


def observations_to_mapping(obs: Observations) -> dict:
    """The POINTS.json document of ``obs`` (inverse of :func:`observations_from_mapping`)."""
    stations = []
    for i, name in enumerate(obs.station_names):
        m = obs.station_index == i
        st = {"name": name, "points": {obs.target_ids[t]: [float(u), float(v)]
                                       for t, (u, v) in zip(obs.target_index[m], obs.uv_px[m])}}
        if obs.range_m is not None:
            st["ranges"] = {obs.target_ids[t]: float(r) for t, r in zip(obs.target_index[m], obs.range_m[m])
                            if np.isfinite(r)}
        stations.append(st)
    return {"image_size": [int(obs.image_size[0]), int(obs.image_size[1])],
            "object_points": {k: [float(c) for c in p] for k, p in zip(obs.target_ids, obs.object_points_m)},
            "stations": stations}
