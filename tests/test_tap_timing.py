"""Tap timing: a moving step edge mixes the taps in the proportion of time each surface was seen;
a scene that does not move renders the same bytes with timing on or off."""

import dataclasses
from pathlib import Path

import h5py
import numpy as np
import pytest

from simbench.motion import timed_samples
from simbench.tap_timing import TAP_TIMINGS, sample_offsets_s

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def test_preset_windows_and_instants():
    t_int = 0.02
    o = sample_offsets_s(TAP_TIMINGS["SR-3000"], t_int, 1)
    np.testing.assert_allclose(o[:, 0], [-t_int / 4, t_int / 4, -t_int / 4, t_int / 4])
    o = sample_offsets_s(TAP_TIMINGS["SR-2"], t_int, 2)
    np.testing.assert_allclose(o[0], [-t_int / 2 + t_int / 16, -t_int / 2 + 3 * t_int / 16])
    np.testing.assert_allclose(o.ravel(), np.sort(o.ravel()))            # taps 0, 1, 2, 3 in turn
    with pytest.raises(ValueError):
        sample_offsets_s(TAP_TIMINGS["SR-2"], t_int, 0)


@pytest.mark.parametrize("preset", ["SR3000", "SR2"])
def test_step_edge_moving_within_the_frame_mixes_taps_in_proportion_of_time(preset):
    """Surface A (near, bright) left of a vertical edge that moves 6 px right during the integration,
    surface B right of it. Tap i of a pixel the edge crosses is the mixture f_i c_i(A) + (1 - f_i) c_i(B),
    f_i the fraction of tap i's window during which the pixel saw A (continuous time, analytic)."""
    from simbench.sensor import PRESETS, PixelSamples, simulate_taps

    sensor = PRESETS[preset].with_effects_off()
    h, w = sensor.height, sensor.width
    timing = TAP_TIMINGS[sensor.name]
    t_int, m = sensor.integration_time_s, 16
    u0, shift_px = 60.0, 6.0
    surf = {"A": (1.5, 0.8, 1.0), "B": (3.0, 0.5, 0.9)}   # range [m], reflectance, cos incidence
    u = np.arange(w, dtype=float)

    def edge_u(time_s):                                   # frame time 0 = middle of the integration
        return u0 + shift_px * (time_s / t_int + 0.5)

    def trace_at(time_s):
        sees_a = np.broadcast_to(u < edge_u(time_s), (h, w))
        pick = {k: np.where(sees_a, surf["A"][j], surf["B"][j]) for j, k in
                enumerate(("range_sub_m", "reflectance_sub", "cos_sub"))}
        out = {k: v[..., None].astype(np.float32) for k, v in pick.items()}
        out["instance_sub"] = np.where(sees_a, 1, 2).astype(np.uint16)[..., None]
        return out

    timed = timed_samples(trace_at, 0.0, sample_offsets_s(timing, t_int, m))
    taps = simulate_taps([PixelSamples(s["range_sub_m"], s["reflectance_sub"], s["cos_sub"]) for s in timed.per_tap],
                         np.inf, sensor, np.random.default_rng(0))
    pure = {k: simulate_taps(PixelSamples(*(np.full((h, w), v, np.float32) for v in surf[k])), np.inf, sensor,
                             np.random.default_rng(0))[:, 0, :].astype(float) for k in surf}   # [4, W]: LED cone
    # pixel u sees A while u < edge_u(t), i.e. after t_cross = ((u - u0) / shift - 0.5) T
    t_cross = ((u - u0) / shift_px - 0.5) * t_int
    start = (np.asarray(timing.start_fraction) - 0.5) * t_int
    dur = np.asarray(timing.duration_fraction) * t_int
    f = np.clip((start[:, None] + dur[:, None] - t_cross[None, :]) / dur[:, None], 0.0, 1.0)   # [4, W]
    want = f * pure["A"] + (1 - f) * pure["B"]
    got = taps[:, 0, :].astype(float)
    # M instants a window resolve f to 1 / (2M); taps are whole DN
    tol = np.abs(pure["A"] - pure["B"]) / (2 * m) + 1.0
    assert np.all(np.abs(got - want) <= tol)
    crossed = (u > u0) & (u < u0 + shift_px)
    assert np.all(crossed == (np.any((f > 0) & (f < 1), axis=0) | (np.ptp(f, axis=0) > 0)))
    np.testing.assert_array_equal(timed.motion_mixed[0], (u > u0) & (u < u0 + shift_px))
    # and away from the edge's path the taps are those of the pure surfaces
    np.testing.assert_array_equal(got[:, u < u0 - 1], pure["A"][:, u < u0 - 1])
    np.testing.assert_array_equal(got[:, u > u0 + shift_px + 1], pure["B"][:, u > u0 + shift_px + 1])


def _same_content_but_motion_truth(a, b):
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        names_a, names_b = [], []
        fa.visit(names_a.append)
        fb.visit(names_b.append)
        extra = sorted(set(names_b) - set(names_a))
        assert set(names_a) <= set(names_b) and extra == ["truth/motion_mixed", "truth/motion_mixed_fraction",
                                                          "truth/motion_range_span_m"]
        assert dict(fa.attrs) == dict(fb.attrs)
        for n in names_a:
            if isinstance(fa[n], h5py.Dataset):
                np.testing.assert_array_equal(fa[n][()], fb[n][()], err_msg=n)
            assert {k: np.asarray(v).tolist() for k, v in fa[n].attrs.items()} == \
                {k: np.asarray(v).tolist() for k, v in fb[n].attrs.items()}, n
        return fb["truth/motion_mixed"][()], fb["truth/motion_range_span_m"][()]


@pytest.mark.parametrize("scene_name", ["wall_sr3000", "walk_one"])
def test_a_scene_that_does_not_move_renders_the_same_bytes_with_timing_on_or_off(scene_name, tmp_path):
    """The wall, and walk_one with its person standing (start_s after the rendered frames)."""
    from simbench.render import render_scene
    from simbench.scene import load_scene

    scene = load_scene(SCENES / f"{scene_name}.yaml")
    if scene.people:
        scene = dataclasses.replace(scene, people=tuple(dataclasses.replace(p, start_s=100.0) for p in scene.people))
    timed = dataclasses.replace(scene, sensor=dataclasses.replace(scene.sensor, tap_timing=True, time_subsamples=2))
    kw = dict(frames=2, created="1970-01-01T00:00:00+00:00")
    off = render_scene(scene, tmp_path / "off.h5", **kw)
    on = render_scene(timed, tmp_path / "on.h5", **kw)
    mixed, span = _same_content_but_motion_truth(off, on)
    assert not mixed.any() and np.nanmax(span) == 0.0


@pytest.mark.slow
def test_running_person_motion_mixed_pixels_are_found_by_the_tap_consistency_flag(tmp_path):
    """scenes/run_sr3000_25hz.yaml at its seed: precision >= 0.9 and recall >= 0.8 against
    /truth/motion_mixed (rule: MotionTruthRule, half the footprint changing surface, 5 cm apart)."""
    from rimproc.score.flags import score_motion_flags
    from rimproc.stages.decode import decode_recording
    from simbench.render import render_scene
    from simbench.scene import load_scene

    rec = render_scene(load_scene(SCENES / "run_sr3000_25hz.yaml"), tmp_path / "run.h5")
    s = score_motion_flags(decode_recording(rec, tmp_path / "run_dec.h5"))
    assert s["positives"] > 5000
    assert s["precision"] >= 0.9 and s["recall"] >= 0.8, s
