"""Renders hold what they held before the stage-function refactor; /meta is what processing may read.

The digests are of renders made with the code before the refactor (3 frames,
fixed ``created``): every dataset's dtype, shape and bytes and every
attribute, whatever the HDF5 chunking. The refactor added the ``/meta``
group (acquisition metadata that processing reads instead of ``/truth``), so
it is left out of the comparison and checked against the truth it copies.
Format version 2 (per-pixel flags) changed only the root ``format_version``
attribute of a render: it is left out of the digest and checked on its own
(the digests without it, computed from the renders of the version-1 code,
are those below).
A deliberate change of the renderer's output changes these digests: update
them in the same commit and say why.
"""

from pathlib import Path

import numpy as np
import pytest

from tests.support.h5digest import content_digest

SCENES = Path(__file__).resolve().parents[1] / "scenes"
BEFORE = {
    "walk_one": "6ae393d15a4e9a4b3fafdd69e6d0a151459c27e8df6a3ce9103cdda0b9cac3fe",
    "trackline_sr3000": "7a293a3817c714b9e727eb205e1b852cd8e22c8efdf71eb70e988f3229011cc1",
}
META_FROM_TRUTH = ("camera_pose", "time_since_power_on_s", "reference_distance_m", "station")


@pytest.mark.parametrize("scene", sorted(BEFORE))
def test_render_content_is_unchanged_and_meta_copies_the_acquisition_truth(scene, tmp_path):
    import h5py

    from simbench.render import render_scene
    from simbench.scene import load_scene

    out = render_scene(load_scene(SCENES / f"{scene}.yaml"), tmp_path / f"{scene}.h5", frames=3,
                       created="1970-01-01T00:00:00+00:00")
    assert content_digest(out, exclude_groups=("meta",), exclude_root_attrs=("created", "format_version")) \
        == BEFORE[scene]
    with h5py.File(out, "r") as f:
        assert f.attrs["format_version"] == 2
        assert set(f["meta"]) <= set(META_FROM_TRUTH) and {"camera_pose", "time_since_power_on_s"} <= set(f["meta"])
        for name in f["meta"]:
            np.testing.assert_array_equal(f["meta"][name][()], f["truth"][name][()])
