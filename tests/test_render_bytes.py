"""Renders hold what they held before the stage-function refactor; /meta is what processing may read.

The digests are of renders made with the code before the refactor (3 frames,
fixed ``created``): every dataset's dtype, shape and bytes and every
attribute, whatever the HDF5 chunking. The refactor added the ``/meta``
group (acquisition metadata that processing reads instead of ``/truth``), so
it is left out of the comparison and checked against the truth it copies.
A deliberate change of the renderer's output changes these digests: update
them in the same commit and say why.
"""

from pathlib import Path

import numpy as np
import pytest

from tests.support.h5digest import content_digest

SCENES = Path(__file__).resolve().parents[1] / "scenes"
BEFORE = {
    "walk_one": "e41a20f7ebe2deae6a0e7a43e33933a096bcdf8150e8ac07642ff5f932f6b2dd",
    "trackline_sr3000": "4499195c558a366a579434e60cfbe251b7178c1c42484c27ec20f01c754df650",
}
META_FROM_TRUTH = ("camera_pose", "time_since_power_on_s", "reference_distance_m", "station")


@pytest.mark.parametrize("scene", sorted(BEFORE))
def test_render_content_is_unchanged_and_meta_copies_the_acquisition_truth(scene, tmp_path):
    import h5py

    from simbench.render import render_scene
    from simbench.scene import load_scene

    out = render_scene(load_scene(SCENES / f"{scene}.yaml"), tmp_path / f"{scene}.h5", frames=3,
                       created="1970-01-01T00:00:00+00:00")
    assert content_digest(out, exclude_groups=("meta",), exclude_root_attrs=("created",)) == BEFORE[scene]
    with h5py.File(out, "r") as f:
        assert set(f["meta"]) <= set(META_FROM_TRUTH) and {"camera_pose", "time_since_power_on_s"} <= set(f["meta"])
        for name in f["meta"]:
            np.testing.assert_array_equal(f["meta"][name][()], f["truth"][name][()])
