"""Synthetic distance-error sensor for the distance-calibration tests (independent of rimproc's models).

The cyclic error comes from demodulating a signal with odd harmonics
(``g(x) = cos x + a3 cos 3x + a5 cos 5x``) by the four-tap DFT, exactly as
PHYSICS.md derives it; the FPN is a smooth bowl plus a per-pixel random part;
the reflectivity offset is ``k ln(A / A0)``; the noise is Gaussian with
``sigma = sigma0 sqrt(A0 / A)``; the warm-up drift is ``b exp(-t / tau)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rimproc.camera import pixel_rays
from rimproc.io import RecordingWriter
from rimproc.model import SPEED_OF_LIGHT_M_S, Distortion, Intrinsics, SensorInfo

F_MOD = 20e6
U_M = SPEED_OF_LIGHT_M_S / F_MOD / 2


@dataclass(frozen=True)
class SynthSensor:
    width: int = 44
    height: int = 36
    a3: float = 0.05
    a5: float = 0.01
    fpn_bowl_m: float = 0.03
    fpn_random_m: float = 0.002
    refl_k_m: float = 0.004
    a0: float = 2000.0          # amplitude [DN] of reflectance 1 at 1 m on axis
    sigma0_m: float = 0.002     # noise at amplitude a0
    drift_b_m: float = 0.04
    drift_tau_s: float = 110.0
    device_seed: int = 7

    @property
    def intrinsics(self) -> Intrinsics:
        f = self.width / 0.88
        return Intrinsics(f, f, (self.width - 1) / 2, (self.height - 1) / 2)

    def info(self) -> SensorInfo:
        return SensorInfo("synth", self.width, self.height, F_MOD, 0.01, 20.0, self.intrinsics, Distortion())

    def rays_z(self) -> np.ndarray:
        return pixel_rays(self.width, self.height, self.intrinsics)[:, :, 0, 2]

    def fpn_m(self) -> np.ndarray:
        rng = np.random.default_rng(self.device_seed)
        v, u = np.mgrid[0:self.height, 0:self.width]
        rr = ((u - (self.width - 1) / 2) ** 2 + (v - (self.height - 1) / 2) ** 2) / (self.width / 2) ** 2
        bowl = self.fpn_bowl_m * rr
        f = bowl + self.fpn_random_m * rng.standard_normal(bowl.shape)
        return f - f.mean()

    def vignetting(self) -> np.ndarray:
        z = self.rays_z()
        return z ** 4

    def cyclic_m(self, distance_m: np.ndarray) -> np.ndarray:
        """Cyclic error at true (phase) distance: four-tap demodulation of the harmonic signal."""
        phi = 4 * np.pi * F_MOD * np.asarray(distance_m) / SPEED_OF_LIGHT_M_S
        taps = [np.cos(phi + i * np.pi / 2) + self.a3 * np.cos(3 * (phi + i * np.pi / 2))
                + self.a5 * np.cos(5 * (phi + i * np.pi / 2)) for i in range(4)]
        est = np.arctan2(taps[3] - taps[1], taps[0] - taps[2])
        dphi = np.angle(np.exp(1j * (est - phi)))
        return dphi * SPEED_OF_LIGHT_M_S / (4 * np.pi * F_MOD)

    def amplitude(self, range_m: np.ndarray, reflectance: np.ndarray) -> np.ndarray:
        return self.a0 * reflectance * self.vignetting() / np.maximum(range_m, 0.05) ** 2

    def drift_m(self, time_s):
        return self.drift_b_m * np.exp(-np.asarray(time_s, dtype=float) / self.drift_tau_s)

    def measure(self, range_m, reflectance, time_s, rng):
        """One frame: distance [m] (wrapped), amplitude [DN], intensity [DN]."""
        amp = self.amplitude(range_m, reflectance)
        fpn = self.fpn_m()
        u = range_m + fpn + self.drift_m(time_s)            # phase-delay terms, before the harmonic folding
        d = u + self.cyclic_m(u) + self.refl_k_m * np.log(amp / self.a0)
        sigma = self.sigma0_m * np.sqrt(self.a0 / amp)
        d = d + sigma * rng.standard_normal(d.shape)
        intensity = 3 * amp + 500.0 * (1 + 0.05 * np.exp(-time_s / self.drift_tau_s))
        return np.mod(d, U_M).astype(np.float32), amp.astype(np.float32), intensity.astype(np.float32)


def plate_reflectance(sensor: SynthSensor, low=0.25, high=0.8) -> np.ndarray:
    r = np.full((sensor.height, sensor.width), high)
    r[:, : sensor.width // 2] = low
    return r


def write_trackline(path, sensor: SynthSensor, distances_m, frames_per_step, seed, with_truth=True,
                    with_amplitude=True):
    rng = np.random.default_rng(seed)
    z = sensor.rays_z()
    refl = plate_reflectance(sensor)
    with RecordingWriter(path, sensor.info(), attrs={"seed": seed, "scene_kind": "trackline"}) as w:
        t = 10_000.0
        for d in distances_m:
            rng_m = d / z
            for _ in range(frames_per_step):
                dist, amp, inten = sensor.measure(rng_m, refl, t, rng)
                frames = {"distance": dist[None]}
                if with_amplitude:
                    frames["amplitude"] = amp[None]
                    frames["intensity"] = inten[None]
                if with_truth:
                    frames.update({"truth/range_m": rng_m[None].astype(np.float32),
                                   "truth/reference_distance_m": np.array([d]), "meta/reference_distance_m": np.array([d]),
                                   "truth/time_since_power_on_s": np.array([t]), "meta/time_since_power_on_s": np.array([t]),
                                   "truth/reflectance": refl[None].astype(np.float32)})
                w.append(time_s=[t], frames=frames)
                t += 0.05
        if with_truth:
            w.write("truth/sensor/fpn_m", sensor.fpn_m())
    return path


def write_wall(path, sensor: SynthSensor, distance_m, frames, seed, time0_s=10_000.0, dt_s=0.05,
               with_truth=True, kind="wall"):
    rng = np.random.default_rng(seed)
    z = sensor.rays_z()
    refl = np.full((sensor.height, sensor.width), 0.8)
    rng_m = distance_m / z
    with RecordingWriter(path, sensor.info(), attrs={"seed": seed, "scene_kind": kind}) as w:
        for i in range(frames):
            t = time0_s + i * dt_s
            dist, amp, inten = sensor.measure(rng_m, refl, t, rng)
            fr = {"distance": dist[None], "amplitude": amp[None], "intensity": inten[None]}
            if with_truth:
                fr.update({"truth/range_m": rng_m[None].astype(np.float32),
                           "truth/reference_distance_m": np.array([distance_m]), "meta/reference_distance_m": np.array([distance_m]),
                           "truth/time_since_power_on_s": np.array([t]), "meta/time_since_power_on_s": np.array([t]),
                           "truth/reflectance": refl[None].astype(np.float32)})
            w.append(time_s=[t], frames=fr)
        if with_truth:
            tt = np.linspace(0, time0_s + frames * dt_s, 400)
            w.write("truth/sensor/fpn_m", sensor.fpn_m())
            w.write("truth/sensor/drift_m", np.stack([tt, sensor.drift_m(tt)], axis=1))
    return path
