"""Sum of sines (survey section III.A): eq. (4)-(9), fBm octaves, domain warping (eq. 10),
and the exp(sin - 1) sharpening, all with exact analytic derivatives.

Height field H(x, z, t) = sum_i W_i(q_i, t) with

    W_i(q, t) = A_i (f_s(theta_i) - mean_s),   theta_i = k_i D_i . q - omega_i t + phi_i,
    f_0(theta) = sin(theta),  f_s(theta) = exp(s (sin(theta) - 1)) for sharpness s > 0,

where ``mean_s`` = e^-s I_0(s) is the mean of f_s over a period, removed so the mean water level
stays at y = 0. Domain warping (eq. 10) moves each wave's sample point by the gradient of the
previous wave: q_0 = (x, z), q_{i+1} = q_i + w grad W_i(q_i) with warp strength w [m].
The gradient of H with respect to (x, z) is sum_i J_i^T grad W_i(q_i), J_i = dq_i / d(x, z),
J_{i+1} = (I + w Hess W_i(q_i)) J_i; the same chain rule carries dq_i/dt for the velocity.
Normals follow eq. (7)-(9): N = normalize(B x T) with B = (1, dH/dx, 0), T = (0, dH/dz, 1)
(up to the orientation convention of ``wave_normal``).

The sampler's t is the local time tau = t - t0 and phi_i the phase anchored at t0 in float64
(:meth:`~warpwater.waves.base.WaveModel.kernel_time`), so any t is as accurate as a small one.
"""

import numpy as np
import warp as wp

from ..core import WarpwaterError, check_finite, check_range
from .base import WaveModel, WaveSample, register_model, reject_unknown, wave_sample_zero
from .waveset import WaveSet, fbm_waves


@wp.struct
class SineWave:
    wavenumber: float  # k = 2 pi / L [rad/m]
    angular_frequency: float  # omega = S k [rad/s]
    amplitude: float  # A [m]
    phase: float  # phi [rad]
    direction: wp.vec2  # unit D


@wp.struct
class SinesParams:
    waves: wp.array(dtype=SineWave)
    count: int
    sharpness: float  # s >= 0; 0 = plain sine
    mean: float  # mean of f_s over a period (0 for s = 0)
    warp: float  # domain-warp strength w [m]


@wp.func
def sine_shape(theta: float, s: float) -> wp.vec3:
    """(f, f', f'') of f_s(theta): sin for s = 0, exp(s (sin theta - 1)) otherwise."""
    sn = wp.sin(theta)
    cs = wp.cos(theta)
    if s == 0.0:
        return wp.vec3(sn, cs, -sn)
    f = wp.exp(s * (sn - 1.0))
    return wp.vec3(f, s * cs * f, (s * s * cs * cs - s * sn) * f)


@wp.func
def sines_sample(p: SinesParams, xz: wp.vec2, t: float) -> WaveSample:
    """Sum of (warped, sharpened) sines at rest point ``xz`` and time ``t``; see the module docstring."""
    q = xz
    jq = wp.identity(n=2, dtype=float)  # dq/d(x, z)
    qt = wp.vec2(0.0)  # dq/dt
    h = float(0.0)
    grad = wp.vec2(0.0)
    ht = float(0.0)
    for i in range(p.count):
        w = p.waves[i]
        kd = w.wavenumber * w.direction
        theta = wp.dot(kd, q) - w.angular_frequency * t + w.phase
        f = sine_shape(theta, p.sharpness)
        g = w.amplitude * f[1] * kd  # grad_q W
        h += w.amplitude * (f[0] - p.mean)
        grad += wp.transpose(jq) @ g
        ht += wp.dot(g, qt) - w.amplitude * f[1] * w.angular_frequency
        if p.warp != 0.0:
            hess = (w.amplitude * f[2]) * wp.outer(kd, kd)
            g_t = (-w.amplitude * f[2] * w.angular_frequency) * kd  # d(grad_q W)/dt at fixed q
            qt = qt + p.warp * (hess @ qt + g_t)
            jq = jq + p.warp * (hess @ jq)
            q = q + p.warp * g
    s = wave_sample_zero()
    s.displacement = wp.vec3(0.0, h, 0.0)
    s.ddx = wp.vec3(0.0, grad[0], 0.0)
    s.ddz = wp.vec3(0.0, grad[1], 0.0)
    s.velocity = wp.vec3(0.0, ht, 0.0)
    return s


def sharpened_mean(sharpness: float) -> float:
    """Mean of exp(s (sin theta - 1)) over theta: e^-s I_0(s) (0 for the plain sine, s = 0)."""
    return 0.0 if sharpness == 0.0 else float(np.exp(-sharpness) * np.i0(sharpness))


@register_model("sines")
class SineWaves(WaveModel):
    """Sum-of-sines height field (eq. 4-5) with optional exp-sine sharpening and domain warping.

    Args:
        waves: a :class:`WaveSet` (see :func:`~warpwater.waves.waveset.fbm_waves` for fBm octaves).
        sharpness: s >= 0 in f_s = exp(s (sin - 1)); 0 keeps the plain sine.
        warp: domain-warping strength w [m] of eq. (10); 0 disables it.
    """

    Params = SinesParams
    sample = sines_sample

    def __init__(self, waves: WaveSet, sharpness: float = 0.0, warp: float = 0.0):
        super().__init__()
        if not isinstance(waves, WaveSet):
            raise WarpwaterError(f"waves must be a WaveSet, got {type(waves).__name__}")
        self.waves = waves
        self.sharpness = float(check_range("sharpness", sharpness, 0.0, 50.0))
        self.warp = float(check_finite("warp", warp))

    @classmethod
    def fbm(cls, octaves=8, wavelength=20.0, amplitude=0.3, amplitude_gain=0.82, frequency_gain=1.18,
            direction=0.0, spread=180.0, seed=0, speed_scale=1.0, sharpness=0.0, warp=0.0) -> "SineWaves":
        """fBm sum of sines: see :func:`~warpwater.waves.waveset.fbm_waves`."""
        waves = fbm_waves(octaves, wavelength, amplitude, amplitude_gain, frequency_gain, direction,
                          spread, seed, speed_scale)
        return cls(waves, sharpness=sharpness, warp=warp)

    def _make_params(self, device, rows=None):
        """The struct on ``device``; ``rows``: use this device array of ``SineWave`` rows (a
        :class:`~warpwater.waves.world_seas.WorldSeas` slice) instead of new ones."""
        w = self.waves
        p = SinesParams()
        p.waves = w.device_rows(SineWave, device, self.time_anchor) if rows is None else rows
        p.count = len(w)
        p.sharpness = self.sharpness
        p.mean = sharpened_mean(self.sharpness)
        p.warp = self.warp
        return p

    def _reanchor(self, t0):
        for p in self._params_cache.values():
            self.waves.write_rows(p.waves, SineWave, t0)

    def to_attributes(self):
        w = self.waves
        return {
            "wavelengths": w.wavelength, "amplitudes": w.amplitude, "directions": w.direction,
            "speeds": w.speed, "phases": w.phase, "sharpness": self.sharpness, "warp": self.warp,
        }

    @classmethod
    def from_attributes(cls, attrs):
        attrs = dict(attrs)
        if "wavelengths" not in attrs and "octaves" in attrs:
            fbm_keys = ("octaves", "wavelength", "amplitude", "amplitude_gain", "frequency_gain", "direction",
                        "spread", "seed", "speed_scale", "sharpness", "warp")
            kwargs = {k: attrs.pop(k) for k in fbm_keys if k in attrs}
            reject_unknown("sines", attrs, fbm_keys)
            return cls.fbm(**kwargs)
        keys = ("wavelengths", "amplitudes", "directions", "speeds", "phases", "sharpness", "warp")
        for req in ("wavelengths", "amplitudes", "directions"):
            if req not in attrs:
                raise WarpwaterError(f"sines water model needs warpwater:{req} (or warpwater:octaves for fBm)")
        waves = WaveSet(wavelength=attrs.pop("wavelengths"), amplitude=attrs.pop("amplitudes"),
                        direction=attrs.pop("directions"), speed=attrs.pop("speeds", None),
                        phase=attrs.pop("phases", None))
        sharpness = attrs.pop("sharpness", 0.0)
        warp = attrs.pop("warp", 0.0)
        reject_unknown("sines", attrs, keys)
        return cls(waves, sharpness=sharpness, warp=warp)

