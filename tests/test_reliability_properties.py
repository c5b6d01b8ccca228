"""Property tests of the readers: a mutation of a valid file gives a valid result or an InputError, nothing else.

Bounded numbers of examples in the fast suite; many more under ``-m slow``.
"""

from __future__ import annotations

import itertools

import atexit
import copy
import json
import shutil
import tempfile
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rimproc.calibration import Calibration
from rimproc.errors import InputError
from rimproc.io import open_recording
from tests.support.sample_files import valid_calibration, valid_points, write_valid_recording

ROOT = Path(__file__).resolve().parents[1]
FAST = settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck), database=None,
                derandomize=True)   # the fast suite draws the same examples every run (fixed seeds)
SLOW = settings(max_examples=600, deadline=None, suppress_health_check=list(HealthCheck), database=None)

_WORK = Path(tempfile.mkdtemp(prefix="rim-properties-"))
atexit.register(shutil.rmtree, _WORK, True)
_REC = write_valid_recording(_WORK / "valid.h5")
_CAL = valid_calibration(_WORK / "cal" / "valid.yaml")
_POINTS = valid_points()

#: Values a mutation puts where a number, text or list was.
values = st.one_of(st.none(), st.booleans(), st.integers(-2**40, 2**40), st.floats(allow_nan=True, allow_infinity=True),
                   st.text(max_size=8), st.lists(st.floats(allow_nan=True), max_size=4),
                   st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


def _outcome(fn, *args):
    """``fn(*args)``; an InputError is an accepted outcome, any other exception fails the property."""
    try:
        return fn(*args)
    except InputError as exc:
        assert "\n" not in str(exc), str(exc)
        return None


# -- recordings ----------------------------------------------------------------------------------------------
_H5_TARGETS = ["", "raw", "time_s", "camera"]
_ATTRS = ["format", "format_version", "sensor", "width", "height", "modulation_hz", "integration_time_s",
          "frame_rate_hz", "created", "fx", "fy", "cx", "cy", "k1"]
_ARRAYS = st.sampled_from([np.zeros(3), np.zeros((3, 4, 6, 8), np.uint16), np.ones((3, 4, 6, 8), np.float32),
                           np.zeros((3, 6, 8), np.float32), np.array([b"a", b"b"]), np.zeros(0), np.arange(3.0)[::-1],
                           np.full((3, 6, 8), np.nan, np.float32), np.zeros((2, 4, 6, 8), np.int64)])

recording_mutations = st.one_of(
    st.tuples(st.just("attr"), st.sampled_from(_H5_TARGETS), st.sampled_from(_ATTRS), values),
    st.tuples(st.just("dataset"), st.sampled_from(["raw", "time_s", "distance", "amplitude", "meta/camera_pose",
                                                   "meta/station", "truth/range_m"]), _ARRAYS),
    st.tuples(st.just("delete"), st.sampled_from(["raw", "time_s", "camera"])),
    st.tuples(st.just("group"), st.sampled_from(["raw", "time_s", "distance"])),
    st.tuples(st.just("truncate"), st.floats(0.0, 1.0)),
    st.tuples(st.just("flip"), st.floats(0.0, 1.0), st.integers(1, 255)),
)


def _mutate_recording(path: Path, mutation) -> None:
    kind = mutation[0]
    if kind in ("truncate", "flip"):
        data = bytearray(path.read_bytes())
        if not data:
            return
        at = int(mutation[1] * (len(data) - 1))
        if kind == "truncate":
            data = data[:at]
        else:
            data[at] ^= mutation[2]
        path.write_bytes(bytes(data))
        return
    try:
        _edit_h5(path, mutation)
    except (OSError, KeyError, ValueError, RuntimeError, TypeError):
        pass                # h5py cannot make that change (the file is already corrupt): test what is there


def _edit_h5(path: Path, mutation) -> None:
    kind = mutation[0]
    with h5py.File(path, "a") as h5:
        if kind == "attr":
            _, target, name, value = mutation
            obj = h5[target] if target else h5
            try:
                obj.attrs[name] = value
            except (TypeError, ValueError):
                pass        # h5py cannot store that value: no file to test
        elif kind in ("dataset", "delete", "group"):
            name = mutation[1]
            if name in h5:
                del h5[name]
            if kind == "dataset":
                h5.create_dataset(name, data=mutation[2])
            elif kind == "group":
                h5.create_group(name)


def _open_and_read(path: Path):
    with open_recording(path) as rec:
        for name in ("raw", "distance"):
            if name in rec.datasets():
                rec.read(name, slice(0, rec.num_frames))
        return rec.summary()


_COUNT = itertools.count()


def _recording_property(mutations):
    path = _WORK / f"mut-{next(_COUNT)}.h5"
    shutil.copy(_REC, path)
    try:
        # structural edits through h5py first, byte-level damage last: libhdf5 can crash the process when it
        # is asked to *write* into a file whose bytes are already damaged (the reader only ever reads)
        for m in sorted(mutations, key=lambda m: m[0] in ("truncate", "flip")):
            _mutate_recording(path, m)
        _outcome(_open_and_read, path)
    finally:
        path.unlink(missing_ok=True)


@FAST
@given(st.lists(recording_mutations, min_size=1, max_size=3))
def test_recording_reader(mutations):
    _recording_property(mutations)


@pytest.mark.slow
@SLOW
@given(st.lists(recording_mutations, min_size=1, max_size=4))
def test_recording_reader_many(mutations):
    _recording_property(mutations)


# -- documents (calibration YAML, POINTS.json, scenes): replace or delete one leaf ----------------------------------
def _paths(doc, prefix=()):
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, prefix + (i,))


def _apply(doc, path, value, delete: bool):
    doc = copy.deepcopy(doc)
    if not path:
        return value
    d = doc
    for k in path[:-1]:
        d = d[k]
    if delete:
        del d[path[-1]]
    else:
        d[path[-1]] = value
    return doc


def doc_mutations(doc):
    paths = list(_paths(doc))
    return st.lists(st.tuples(st.sampled_from(paths), values, st.booleans()), min_size=1, max_size=3)


def _mutated(doc, mutations):
    for path, value, delete in mutations:
        try:
            doc = _apply(doc, path, value, delete and bool(path))
        except (KeyError, IndexError, TypeError):
            pass            # an earlier mutation removed that place
    return doc


_CAL_DOC = yaml.safe_load(_CAL.read_text())


def _calibration_property(mutations):
    folder = Path(tempfile.mkdtemp(dir=_WORK))
    try:
        shutil.copy(_CAL.with_suffix(".npz"), folder / _CAL.with_suffix(".npz").name)
        (folder / "cal.yaml").write_text(yaml.safe_dump(_mutated(_CAL_DOC, mutations)))
        _outcome(Calibration.read, folder / "cal.yaml")
    finally:
        shutil.rmtree(folder)


@FAST
@given(doc_mutations(_CAL_DOC))
def test_calibration_reader(mutations):
    _calibration_property(mutations)


@pytest.mark.slow
@SLOW
@given(doc_mutations(_CAL_DOC))
def test_calibration_reader_many(mutations):
    _calibration_property(mutations)


def _points_property(mutations):
    from rimproc.calib.bundle.observations import read_points_json

    path = Path(tempfile.mkstemp(dir=_WORK, suffix=".json")[1])
    try:
        path.write_text(json.dumps(_mutated(_POINTS, mutations)))
        _outcome(read_points_json, path)
    finally:
        path.unlink()


@FAST
@given(doc_mutations(_POINTS))
def test_points_reader(mutations):
    _points_property(mutations)


@pytest.mark.slow
@SLOW
@given(doc_mutations(_POINTS))
def test_points_reader_many(mutations):
    _points_property(mutations)


# -- MOTChallenge ---------------------------------------------------------------------------------------------
_TOKENS = st.one_of(st.integers(-5, 2**33).map(str), st.floats(allow_nan=True, allow_infinity=True).map(repr),
                    st.sampled_from(["", " ", "nan", "inf", "-1", "1e999", "x", "1,", '"'])
                    , st.text(max_size=4))
mot_lines = st.lists(st.lists(_TOKENS, min_size=0, max_size=11).map(",".join), min_size=0, max_size=8)


def _mot_property(lines):
    from rimproc.score.tracking import mot_frames_from_array
    from rimproc.track.runner import read_mot

    path = Path(tempfile.mkstemp(dir=_WORK, suffix=".txt")[1])
    try:
        path.write_text("1,1,10,10,20,40,1,-1,-1,-1\n" + "\n".join(lines) + "\n")
        rows = _outcome(read_mot, path)
        if rows is not None:
            frames = mot_frames_from_array(rows, is_gt=True)
            assert len(frames) <= len(rows)
    finally:
        path.unlink()


@FAST
@given(mot_lines)
def test_mot_reader(lines):
    _mot_property(lines)


@pytest.mark.slow
@SLOW
@given(mot_lines)
def test_mot_reader_many(lines):
    _mot_property(lines)


# -- scenes -----------------------------------------------------------------------------------------------------
_SCENE = ROOT / "scenes" / "wall_sr3000.yaml"
_SCENE_DOC = yaml.safe_load(_SCENE.read_text())


def _scene_property(mutations):
    from simbench.scene import load_scene

    path = Path(tempfile.mkstemp(dir=_WORK, suffix=".yaml")[1])
    try:
        path.write_text(yaml.safe_dump(_mutated(_SCENE_DOC, mutations)))
        _outcome(load_scene, path)
    finally:
        path.unlink()


@FAST
@given(doc_mutations(_SCENE_DOC))
def test_scene_loader(mutations):
    _scene_property(mutations)


@pytest.mark.slow
@SLOW
@given(doc_mutations(_SCENE_DOC))
def test_scene_loader_many(mutations):
    _scene_property(mutations)
