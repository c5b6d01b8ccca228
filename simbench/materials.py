"""Surface materials at the sensor's wavelength: diffuse albedo, a subsurface range bias, a retro-reflective lobe.

A part of the scene is plain Lambertian grey (its ``reflectance``) unless it
carries materials (:class:`simbench.geometry.Part` ``materials``, one for the
whole part or one a face). :func:`apply_materials` turns a ray's hit into what
the sensor model takes: an effective reflectance (the sensor multiplies it by
the incidence cosine and divides by r^2) and a range that includes the
material's bias.

Named materials (:data:`MATERIALS`; NIR values at ~850 nm, assumptions stated):

* ``skin``: albedo 0.5 (light to medium skin reflects 0.4-0.6 in the NIR) and a
  range bias of +10 mm: light enters the skin and leaves it delayed, so skin
  reads long; the project's sensor notes give 8-15 mm (reported for the Azure
  Kinect) and call it reading *short*; the sign here follows the longer
  optical path, the magnitude the middle of the reported span.
* ``hair``: dark hair, albedo 0.04: returns almost nothing and drops out.
* ``clothing``: albedo 0.45 (the people scenes' default clothes).
* ``retroreflector``: retro-reflective tape: diffuse albedo 0.3 plus a lobe back
  towards the source (camera and LEDs sit together) of peak 200 times a white
  Lambertian surface, falling as ``exp(-(theta / 0.35 rad)^2)`` with the
  entrance angle theta (tape retro-reflects strongly within ~20-30 degrees and
  fades by ~60); it saturates the taps at near angles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Material", "MATERIALS", "material", "apply_materials", "effective_reflectance"]


@dataclass(frozen=True)
class Material:
    """What a surface does to the sensor's light.

    Attributes
    ----------
    name : str
    reflectance : float
        Diffuse NIR albedo in [0, 1].
    range_bias_m : float
        Added to the true range of a hit [m] (subsurface scattering; > 0 reads long).
    retro_gain : float
        Peak of the retro-reflective lobe, as a multiple of a white Lambertian
        surface at normal incidence (0 = none).
    retro_width_rad : float
        Width of the lobe in entrance angle [rad].
    """

    name: str
    reflectance: float
    range_bias_m: float = 0.0
    retro_gain: float = 0.0
    retro_width_rad: float = 0.35

    def __post_init__(self):
        if not (0.0 <= self.reflectance <= 1.0 and self.retro_gain >= 0.0 and self.retro_width_rad > 0.0):
            raise ValueError(f"material {self.name!r}: reflectance in [0, 1], retro_gain >= 0, width > 0")


#: The named materials of scene files (see the module docstring for the numbers' sources).
MATERIALS = {
    "skin": Material("skin", 0.5, range_bias_m=0.010),
    "hair": Material("hair", 0.04),
    "clothing": Material("clothing", 0.45),
    "retroreflector": Material("retroreflector", 0.3, retro_gain=200.0, retro_width_rad=0.35),
}


def material(name: str) -> Material:
    """A named material; ValueError naming the known ones otherwise."""
    if name not in MATERIALS:
        raise ValueError(f"unknown material {name!r} (known: {', '.join(sorted(MATERIALS))})")
    return MATERIALS[name]


def effective_reflectance(mat: Material, cos_incidence: np.ndarray) -> np.ndarray:
    """Reflectance that, times the incidence cosine, gives the material's return towards the camera.

    ``rho + G exp(-(theta / w)^2) / cos(theta)`` (diffuse part plus the retro-reflective lobe).
    """
    c = np.clip(np.asarray(cos_incidence, float), 1e-3, 1.0)
    if mat.retro_gain == 0.0:
        return np.full(c.shape, mat.reflectance)
    theta = np.arccos(c)
    return mat.reflectance + mat.retro_gain * np.exp(-(theta / mat.retro_width_rad) ** 2) / c


def apply_materials(parts, part_idx: np.ndarray, primitive: np.ndarray, range_m: np.ndarray,
                    reflectance: np.ndarray, cos_incidence: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Effective reflectance and biased range of hits on parts with materials.

    Parameters
    ----------
    parts : list of simbench.geometry.Part
    part_idx, primitive : int [...]
        Part index (-1 = no hit) and triangle index of each hit.
    range_m, reflectance, cos_incidence : float [...]
        True range [m], the parts' plain reflectance, incidence cosine.

    Returns
    -------
    range_m, reflectance : float [...]
        With each material's bias and effective reflectance where one applies.
    bias_m : float32 [...]
        The range bias applied (0 elsewhere).
    """
    rng = np.array(range_m, dtype=float, copy=True)
    refl = np.array(reflectance, dtype=float, copy=True)
    bias = np.zeros(np.shape(range_m), np.float32)
    for j, p in enumerate(parts):
        mats = getattr(p, "materials", ())
        if not mats:
            continue
        on = part_idx == j
        if not on.any():
            continue
        face = getattr(p, "face_material", None)
        which = np.zeros(np.count_nonzero(on), int) if face is None else np.asarray(face)[primitive[on]]
        idx = np.flatnonzero(on.ravel())
        for k, mat in enumerate(mats):
            sel = idx[which == k]
            if sel.size == 0:
                continue
            rng.flat[sel] += mat.range_bias_m
            bias.flat[sel] = mat.range_bias_m
            refl.flat[sel] = effective_reflectance(mat, np.asarray(cos_incidence).flat[sel])
    return rng, refl, bias
