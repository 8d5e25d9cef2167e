"""Gerstner (trochoidal) waves, eq. (12) of the survey (GPU Gems ch. 1, Fournier & Reeves 1986).

    P(x0, t) = ( x + sum Q_i A_i D_ix cos(theta_i),  sum A_i sin(theta_i),  z + sum Q_i A_i D_iz cos(theta_i) ),
    theta_i = k_i D_i . (x, z) - omega_i t + phi_i.

Derivatives (S_i = sin theta_i, C_i = cos theta_i, WA_i = k_i A_i):

    dP/dx = (1 - sum Q_i WA_i D_ix^2 S_i,  sum WA_i D_ix C_i,  -sum Q_i WA_i D_ix D_iz S_i)
    dP/dz = (-sum Q_i WA_i D_ix D_iz S_i,  sum WA_i D_iz C_i,  1 - sum Q_i WA_i D_iz^2 S_i)

The exact normal is normalize(dP/dz x dP/dx); its y component equals the Jacobian
J = det d(P_x, P_z)/d(x, z) of the horizontal map, so the surface folds where J <= 0. J >= 1 -
sum Q_i k_i A_i, hence the fold bound sum Q_i k_i A_i <= 1 (GPU Gems). The GPU Gems normal
(-sum D_ix WA_i C_i, 1 - sum Q_i WA_i S_i, -sum D_iz WA_i C_i) drops the products of sums; it is
exact for a single wave and is offered as :func:`gerstner_normal_gpugems`.

The sampler's t is the local time tau = t - t0 and phi_i the phase anchored at t0 in float64
(:meth:`~warpwater.waves.base.WaveModel.kernel_time`), so any t is as accurate as a small one.
"""

import dataclasses

import numpy as np
import warp as wp

from ..core import WarpwaterError, check_choice
from .base import WaveModel, WaveSample, register_model, reject_unknown, wave_sample_zero
from .waveset import WaveSet, wind_waves


FOLD_TOLERANCE = 1e-9
"""Relative slack on the fold bound sum Q_i k_i A_i <= 1 for float64 rounding of the inputs."""


@wp.struct
class GerstnerWave:
    wavenumber: float  # k = 2 pi / L [rad/m]
    angular_frequency: float  # omega [rad/s]
    amplitude: float  # A [m]
    phase: float  # phi [rad]
    steepness: float  # Q (dimensionless)
    direction: wp.vec2  # unit D


@wp.struct
class GerstnerParams:
    waves: wp.array(dtype=GerstnerWave)
    count: int


@wp.func
def gerstner_sample(p: GerstnerParams, xz: wp.vec2, t: float) -> WaveSample:
    """Eq. (12) displacement, its exact derivatives and the particle velocity dP/dt."""
    s = wave_sample_zero()
    for i in range(p.count):
        w = p.waves[i]
        theta = w.wavenumber * wp.dot(w.direction, xz) - w.angular_frequency * t + w.phase
        sn = wp.sin(theta)
        cs = wp.cos(theta)
        qa = w.steepness * w.amplitude
        dx = w.direction[0]
        dz = w.direction[1]
        s.displacement += wp.vec3(qa * dx * cs, w.amplitude * sn, qa * dz * cs)
        wa = w.wavenumber * w.amplitude
        qwa = w.steepness * wa
        s.ddx += wp.vec3(-qwa * dx * dx * sn, wa * dx * cs, -qwa * dx * dz * sn)
        s.ddz += wp.vec3(-qwa * dx * dz * sn, wa * dz * cs, -qwa * dz * dz * sn)
        om = w.angular_frequency
        s.velocity += wp.vec3(qa * dx * om * sn, -w.amplitude * om * cs, qa * dz * om * sn)
    return s


@wp.func
def gerstner_normal_gpugems(p: GerstnerParams, xz: wp.vec2, t: float) -> wp.vec3:
    """GPU Gems normal N = (-sum D_x WA C, 1 - sum Q WA S, -sum D_z WA C), normalised, at rest point xz
    and local time t (``model.kernel_time(t)``, like every sampler)."""
    n = wp.vec3(0.0, 1.0, 0.0)
    for i in range(p.count):
        w = p.waves[i]
        theta = w.wavenumber * wp.dot(w.direction, xz) - w.angular_frequency * t + w.phase
        wa = w.wavenumber * w.amplitude
        c = wa * wp.cos(theta)
        n += wp.vec3(-w.direction[0] * c, -w.steepness * wa * wp.sin(theta), -w.direction[1] * c)
    return wp.normalize(n)


@register_model("gerstner")
class GerstnerWaves(WaveModel):
    """Gerstner waves with per-wave steepness Q_i.

    Args:
        waves: a :class:`WaveSet` whose ``steepness`` gives Q_i (defaults to 0.5 / (k_i A_i N)).
        on_fold: ``"raise"`` (default): a clear error when sum Q_i k_i A_i > 1 (the surface would
            fold over itself); ``"clamp"``: scale every Q_i down so the sum is exactly 1.
    """

    Params = GerstnerParams
    sample = gerstner_sample

    def __init__(self, waves: WaveSet, on_fold: str = "raise"):
        super().__init__()
        if not isinstance(waves, WaveSet):
            raise WarpwaterError(f"waves must be a WaveSet, got {type(waves).__name__}")
        self.on_fold = check_choice("on_fold", on_fold, ("raise", "clamp"))
        waves = dataclasses.replace(waves)  # steepness may be filled or clamped: keep the caller's set
        k, a = waves.wavenumber, waves.amplitude
        if waves.steepness is None:
            waves.steepness = 0.5 / (k * a * len(waves))
        total = self.fold_measure(waves)
        self.clamped = False
        if total > 1.0 + FOLD_TOLERANCE:
            if on_fold == "raise":
                raise WarpwaterError(
                    f"Gerstner steepness folds the surface: sum(Q_i * k_i * A_i) = {total:.6g} must be <= 1 "
                    f"(Q = steepness, k = 2 pi / wavelength, A = amplitude). Lower the steepness, or pass "
                    f"on_fold='clamp' to scale it down.")
            waves.steepness = waves.steepness / total
            self.clamped = True
        self.waves = waves

    @staticmethod
    def fold_measure(waves: WaveSet) -> float:
        """sum_i Q_i k_i A_i: the surface cannot fold while this is <= 1 (min Jacobian >= 1 - sum)."""
        return float(np.sum(waves.steepness * waves.wavenumber * waves.amplitude))

    @property
    def steepness_sum(self) -> float:
        return self.fold_measure(self.waves)

    @classmethod
    def from_wind(cls, wind_speed=8.0, direction=0.0, spread=30.0, count=8, seed=0, steepness=0.6,
                  band=(0.7, 3.0), on_fold="raise") -> "GerstnerWaves":
        """Waves from wind speed/direction/spread (:func:`~warpwater.waves.waveset.wind_waves`)."""
        return cls(wind_waves(wind_speed, direction, spread, count, seed, band, steepness), on_fold=on_fold)

    def _make_params(self, device, rows=None):
        """The struct on ``device``; ``rows``: use this device array of ``GerstnerWave`` rows (a
        :class:`~warpwater.waves.world_seas.WorldSeas` slice) instead of new ones."""
        w = self.waves
        p = GerstnerParams()
        p.waves = w.device_rows(GerstnerWave, device, self.time_anchor) if rows is None else rows
        p.count = len(w)
        return p

    def _reanchor(self, t0):
        for p in self._params_cache.values():
            self.waves.write_rows(p.waves, GerstnerWave, t0)

    def to_attributes(self):
        w = self.waves
        return {"wavelengths": w.wavelength, "amplitudes": w.amplitude, "directions": w.direction,
                "speeds": w.speed, "phases": w.phase, "steepness": w.steepness, "on_fold": self.on_fold}

    @classmethod
    def from_attributes(cls, attrs):
        attrs = dict(attrs)
        on_fold = attrs.pop("on_fold", "raise")
        if "wavelengths" not in attrs and "wind_speed" in attrs:
            keys = ("wind_speed", "direction", "spread", "count", "seed", "steepness", "band")
            kwargs = {k: attrs.pop(k) for k in keys if k in attrs}
            if "band" in kwargs:
                kwargs["band"] = tuple(kwargs["band"])
            reject_unknown("gerstner", attrs, keys + ("on_fold",))
            return cls.from_wind(on_fold=on_fold, **kwargs)
        for req in ("wavelengths", "amplitudes", "directions"):
            if req not in attrs:
                raise WarpwaterError(f"gerstner water model needs warpwater:{req} (or warpwater:wind_speed)")
        waves = WaveSet(wavelength=attrs.pop("wavelengths"), amplitude=attrs.pop("amplitudes"),
                        direction=attrs.pop("directions"), speed=attrs.pop("speeds", None),
                        phase=attrs.pop("phases", None), steepness=attrs.pop("steepness", None))
        reject_unknown("gerstner", attrs, ("wavelengths", "amplitudes", "directions", "speeds", "phases", "steepness",
                                "on_fold"))
        return cls(waves, on_fold=on_fold)

