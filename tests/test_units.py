"""Camera units (simbench.units): 1,000 drawn units follow the documented distribution; a unit renders as itself."""

from __future__ import annotations

import math

import numpy as np
import pytest

from simbench.sensor_model import SR2, SR3000
from simbench.units import DEFAULT_DISTRIBUTION, draw_unit, unit_sensor

N_UNITS = 1000
#: The spreads the module docstring and the README state (independent of the code's defaults).
DOCUMENTED = dict(focal_rel=0.01, aspect_rel=0.001, principal_point_px=2.0, k1=0.02, k2=0.02, tangential=5e-4,
                  harmonic_amplitude_log=0.15, harmonic_phase_rad=0.3, fpn_log=0.2, fpn_random_log=0.2,
                  prnu_log=0.2, warmup_amplitude_log=0.25, warmup_tau_log=0.2, reflectivity_log=0.25)


def _samples(preset) -> dict[str, np.ndarray]:
    """Each drawn parameter mapped to a variable that the documentation says is N(mean, sd)."""
    rows = [draw_unit(preset, u) for u in range(N_UNITS)]
    p = preset
    out = {
        "fx_rel": [r["intrinsics"].fx / p.intrinsics.fx - 1.0 for r in rows],
        "aspect_rel": [(r["intrinsics"].fy / r["intrinsics"].fx) / (p.intrinsics.fy / p.intrinsics.fx) - 1.0
                       for r in rows],
        "cx": [r["intrinsics"].cx - p.intrinsics.cx for r in rows],
        "cy": [r["intrinsics"].cy - p.intrinsics.cy for r in rows],
        "k1": [r["distortion"].k1 - p.distortion.k1 for r in rows],
        "k2": [r["distortion"].k2 - p.distortion.k2 for r in rows],
        "p1": [r["distortion"].p1 for r in rows],
        "p2": [r["distortion"].p2 for r in rows],
        "fpn_radial": [math.log(r["fpn_radial_m"] / p.fpn_radial_m) for r in rows],
        "fpn_random": [math.log(r["fpn_random_m"] / p.fpn_random_m) for r in rows],
        "prnu": [math.log(r["prnu_sigma"] / p.prnu_sigma) for r in rows],
        "warmup_amplitude": [math.log(r["warmup_offset_m"] / p.warmup_offset_m) for r in rows],
        "warmup_tau": [math.log(r["warmup_time_constant_s"] / p.warmup_time_constant_s) for r in rows],
        "reflectivity": [math.log(r["amplitude_offset_m"] / p.amplitude_offset_m) for r in rows],
    }
    for j, (k, a, t) in enumerate(p.harmonics):
        out[f"harmonic{k}_amplitude"] = [math.log(r["harmonics"][j][1] / a) for r in rows]
        out[f"harmonic{k}_phase"] = [r["harmonics"][j][2] - t for r in rows]
    out["device_seed"] = [r["device_seed"] for r in rows]
    out["fpn_column_over_radial"] = [r["fpn_column_gradient_m"] / r["fpn_radial_m"] for r in rows]
    return {k: np.asarray(v, dtype=float) for k, v in out.items()}


def _documented_sd(name: str, preset) -> float:
    d = DOCUMENTED
    table = {"fx_rel": d["focal_rel"], "aspect_rel": d["aspect_rel"], "cx": d["principal_point_px"],
             "cy": d["principal_point_px"], "k1": d["k1"], "k2": d["k2"], "p1": d["tangential"],
             "p2": d["tangential"], "fpn_radial": d["fpn_log"], "fpn_random": d["fpn_random_log"],
             "prnu": d["prnu_log"], "warmup_amplitude": d["warmup_amplitude_log"],
             "warmup_tau": d["warmup_tau_log"], "reflectivity": d["reflectivity_log"]}
    for k, _, _ in preset.harmonics:
        table[f"harmonic{k}_amplitude"] = d["harmonic_amplitude_log"]
        table[f"harmonic{k}_phase"] = d["harmonic_phase_rad"]
    return table[name]


def test_defaults_are_the_documented_spreads():
    assert DEFAULT_DISTRIBUTION.as_dict() == DOCUMENTED


@pytest.mark.parametrize("preset", [SR2, SR3000], ids=["SR2", "SR3000"])
def test_thousand_units_follow_the_stated_distribution(preset):
    """Sample mean and spread of every parameter over 1,000 units against the stated normal law.

    Each variable is N(0, sd) by the documentation. For n = 1000 draws the sample mean has standard
    error sd / sqrt(n) and the sample standard deviation sd / sqrt(2 (n - 1)); 4 standard errors
    bound each check (with 2 x 21 variables x 2 checks the chance of a false failure is ~0.5 %,
    and the draws are fixed, so a pass or fail is repeatable).
    """
    s = _samples(preset)
    n = N_UNITS
    for name, x in s.items():
        if name in ("device_seed", "fpn_column_over_radial"):
            continue
        sd = _documented_sd(name, preset)
        assert abs(x.mean()) < 4 * sd / math.sqrt(n), (name, x.mean(), sd)
        assert abs(x.std(ddof=1) / sd - 1.0) < 4 / math.sqrt(2 * (n - 1)), (name, x.std(ddof=1), sd)
    # every unit has its own fixed pattern; the FPN's shape (column gradient / bowl) is the preset's
    assert len(np.unique(s["device_seed"])) == n
    np.testing.assert_allclose(s["fpn_column_over_radial"], preset.fpn_column_gradient_m / preset.fpn_radial_m,
                               rtol=1e-12)
    # independent draws: no two of the parameters correlate beyond chance (|r| < 4 / sqrt(n))
    names = [k for k in s if k not in ("device_seed", "fpn_column_over_radial")]
    r = np.corrcoef(np.stack([s[k] for k in names]))
    off = np.abs(r[~np.eye(len(names), dtype=bool)])
    assert off.max() < 4 / math.sqrt(n), off.max()


def test_a_unit_is_one_camera_and_units_differ():
    a, b = draw_unit(SR3000, 3), draw_unit(SR3000, 3)
    assert a == b
    c = draw_unit(SR3000, 4)
    assert c["intrinsics"] != a["intrinsics"] and c["device_seed"] != a["device_seed"]
    # the other model's unit 3 is another draw
    assert draw_unit(SR2, 3)["device_seed"] != a["device_seed"]
    # applying a unit changes only the unit's fields
    scene_sensor = SR3000.replace(integration_time_s=0.01, fpn=False)
    u = unit_sensor(scene_sensor, SR3000, 3)
    assert u.integration_time_s == 0.01 and u.fpn is False
    assert u.intrinsics == a["intrinsics"] and u.harmonics == a["harmonics"]
    with pytest.raises(ValueError):
        draw_unit(SR3000, -1)
