"""The flow-mapped river surface: wave model ``flow``.

Height field H(p, t) = level + h(p, t), with h the two-phase advected detail of
:func:`~warpwater.flow.advection.advected_detail` (small stationary sines carried along the flow
map v and reset every cycle T). Its exact gradient gives the normals (eq. 7-9 of the survey), so
the mesher, the renderer's per-pixel normals and buoyancy all call the same ``flow_sample``.
``WaveSample.velocity`` = (v_x, dh/dt, v_z): the current itself, so floating bodies drift with
it through drag.

Time: h is periodic in t with period T (the cycle), so the sampler is handed the local time
tau = t - t0 of :meth:`~warpwater.waves.base.WaveModel.kernel_time` and adds the anchor's
remainder (t0 mod T), kept in float64 on the host and stored in a one-entry device array
(``time_shift``, rewritten in place on re-anchoring); the kernel's time stays below W + T.
"""

import os

import numpy as np
import warp as wp

from .. import cpu_threads
from ..core import WarpwaterError, check_finite, check_positive, check_range, resolve_device
from ..waves.base import WaveModel, WaveSample, register_model, reject_unknown, wave_sample_zero
from .advection import AdvectionParams, advect_grid_kernel, advected_detail, stretch_kernel
from .flowmap import FlowMap, FlowMapParams, flow_sample
from .generate import generate_flow


@wp.struct
class FlowWaterParams:
    flow: FlowMapParams
    adv: AdvectionParams
    level: float
    time_shift: wp.array(dtype=float)  # (t0 mod T) [s] of the time anchor t0, one entry


@wp.func
def flow_water_sample(p: FlowWaterParams, xz: wp.vec2, t: float) -> WaveSample:
    """d = (0, level + h, 0), dd/dx = (0, dh/dx, 0), dd/dz = (0, dh/dz, 0), velocity = (v_x, dh/dt, v_z);
    h at the time t + (t0 mod T), equal to h at the absolute time t0 + t (period T)."""
    a = advected_detail(p.flow, p.adv, xz, t + p.time_shift[0])
    v = flow_sample(p.flow, xz)
    s = wave_sample_zero()
    s.displacement = wp.vec3(0.0, p.level + a[0], 0.0)
    s.ddx = wp.vec3(0.0, a[1], 0.0)
    s.ddz = wp.vec3(0.0, a[2], 0.0)
    s.velocity = wp.vec3(v[0], a[3], v[1])
    return s


GENERATOR_KEYS = ("centerline", "width", "speed", "profile_exponent", "direction", "obstacle_circles",
                  "obstacle_polygon_points", "obstacle_polygon_counts", "flow_resolution")
MODEL_KEYS = ("cycle", "strength", "detail_amplitude", "detail_wavelength", "phase_noise", "noise_scale", "level")
FLOW_KEYS = ("flow_center", "flow_size", "flow_map", "flow_max_speed", "flow_values")


@register_model("flow")
class FlowWater(WaveModel):
    """River water: flow-map advected detail on a still level, moving with the current.

    Args:
        flow: the :class:`FlowMap` (velocity [m/s] over its rectangle).
        cycle: T [s], the reset period of each layer (> 0).
        strength: s, pattern speed / flow speed (0 freezes the detail; 1 = moves with the water).
        detail_amplitude: A [m] of the advected detail height.
        detail_wavelength: L [m] of its longest sine (k = 2 pi / L).
        phase_noise: a in [0, 1], per-point phase offset (cycles) from value noise.
        noise_scale: noise cell size [m].
        level: still water height [m].
    """

    Params = FlowWaterParams
    sample = flow_water_sample

    def __init__(self, flow: FlowMap, cycle: float = 1.0, strength: float = 1.0, detail_amplitude: float = 0.02,
                 detail_wavelength: float = 0.8, phase_noise: float = 0.0, noise_scale: float = 3.0,
                 level: float = 0.0):
        super().__init__()
        if not isinstance(flow, FlowMap):
            raise WarpwaterError(f"flow must be a FlowMap, got {type(flow).__name__}")
        self.flow = flow
        self.cycle = float(check_positive("cycle", cycle))
        self.strength = float(check_range("strength", strength, 0.0, 100.0))
        self.detail_amplitude = float(check_range("detail_amplitude", detail_amplitude, 0.0, 10.0))
        self.detail_wavelength = float(check_positive("detail_wavelength", detail_wavelength))
        self.phase_noise = float(check_range("phase_noise", phase_noise, 0.0, 1.0))
        self.noise_scale = float(check_positive("noise_scale", noise_scale))
        self.level = float(check_finite("level", level))

    def advection_params(self) -> AdvectionParams:
        a = AdvectionParams()
        a.cycle = self.cycle
        a.strength = self.strength
        a.noise_amplitude = self.phase_noise
        a.noise_scale = self.noise_scale
        a.amplitude = self.detail_amplitude
        a.wavenumber = 2.0 * np.pi / self.detail_wavelength
        return a

    def _make_params(self, device):
        p = FlowWaterParams()
        p.flow = self.flow.params(device)
        p.adv = self.advection_params()
        p.level = self.level
        p.time_shift = wp.array([self.time_shift], dtype=float, device=device)
        return p

    @property
    def time_shift(self) -> float:
        """t0 mod T [s] (float64, in [0, T)) of the time anchor t0: the flow field at absolute time
        t0 + tau is the one at local time tau + time_shift (h has period T)."""
        return self.time_anchor % self.cycle

    def _reanchor(self, t0):
        shift = np.array([self.time_shift], dtype=np.float32)
        for p in self._params_cache.values():
            wp.copy(p.time_shift, wp.array(shift, dtype=float, device="cpu"))

    def local_time(self, t: float, device=None) -> float:
        """The periodic-equivalent time tau + (t0 mod T) in [0, W + T) for kernels that take an
        :class:`AdvectionParams` and a time directly (``advect_grid``); float64."""
        tau = self.kernel_time(t, device)
        return tau + self.time_shift

    # -- grids ---------------------------------------------------------------------------------
    def advect_grid(self, origin, spacing, shape, t: float, device=None, out=None):
        """(h, dh/dx, dh/dz, dh/dt) on an (nz, nx) = ``shape`` node grid -> wp.array(vec4) (N = nz nx)."""
        device = resolve_device(device)
        nz, nx = int(shape[0]), int(shape[1])
        out = out if out is not None else wp.empty(nx * nz, dtype=wp.vec4, device=device)
        cpu_threads.launch(advect_grid_kernel, nx * nz,
                           [self.flow.params(device), self.advection_params(), wp.vec2(*map(float, origin)),
                            wp.vec2(*map(float, spacing)), nx, float(self.local_time(t, device))], [out], device)
        return out

    def stretch(self, cycle: float | None = None, quantile: float = 1.0, device=None) -> float:
        """The mid-cycle lookup stretch ||(s T / 2) dv/dp||_2 over the flow-map cells: its max
        (``quantile`` = 1) or a quantile in [0, 1] (e.g. 0.95, to leave out walls of rocks and banks)."""
        quantile = float(check_range("quantile", quantile, 0.0, 1.0))
        device = resolve_device(device)
        T = self.cycle if cycle is None else float(check_positive("cycle", cycle))
        nx, nz = self.flow.resolution
        # sample at cell centres (the bilinear gradient is continuous there)
        sx, sz = self.flow.spacing
        origin = (self.flow.origin[0] + 0.5 * sx, self.flow.origin[1] + 0.5 * sz)
        out = wp.empty((nx - 1) * (nz - 1), dtype=float, device=device)
        wp.launch(stretch_kernel, dim=out.shape[0], device=device,
                  inputs=[self.flow.params(device), 0.5 * self.strength * T, wp.vec2(*origin), wp.vec2(sx, sz),
                          nx - 1], outputs=[out])
        return float(np.quantile(out.numpy(), quantile))

    # -- attributes ----------------------------------------------------------------------------
    def to_attributes(self):
        attrs = {"cycle": self.cycle, "strength": self.strength, "detail_amplitude": self.detail_amplitude,
                 "detail_wavelength": self.detail_wavelength, "phase_noise": self.phase_noise,
                 "noise_scale": self.noise_scale, "level": self.level,
                 "flow_center": tuple(self.flow.center), "flow_size": tuple(self.flow.size)}
        src = dict(self.flow.source)
        if src:
            attrs.update(src)
        else:
            nx, nz = self.flow.resolution
            attrs["flow_resolution"] = (nx, nz)
            attrs["flow_values"] = self.flow.values.reshape(-1, 2).astype(np.float64)
        return attrs

    @classmethod
    def from_attributes(cls, attrs):
        attrs = dict(attrs)
        allowed = FLOW_KEYS + GENERATOR_KEYS + MODEL_KEYS
        center = attrs.pop("flow_center", (0.0, 0.0))
        if "flow_size" not in attrs:
            raise WarpwaterError("flow water model needs warpwater:flow_size (x, z extent of the flow map [m])")
        size = attrs.pop("flow_size")
        kwargs = {k: attrs.pop(k) for k in MODEL_KEYS if k in attrs}
        if "flow_map" in attrs:
            path = os.fspath(attrs.pop("flow_map"))
            flow = FlowMap.from_file(path, center, size, max_speed=attrs.pop("flow_max_speed", 1.0))
        elif "flow_values" in attrs:
            if "flow_resolution" not in attrs:
                raise WarpwaterError("warpwater:flow_values needs warpwater:flow_resolution (nx, nz)")
            nx, nz = attrs.pop("flow_resolution")
            vals = np.asarray(attrs.pop("flow_values"), dtype=np.float64)
            if vals.shape != (nx * nz, 2):
                raise WarpwaterError(f"warpwater:flow_values must hold nx * nz = {nx * nz} (u_x, u_z) pairs for "
                                     f"flow_resolution ({nx}, {nz}), got shape {vals.shape}")
            flow = FlowMap(vals.reshape(nz, nx, 2), center, size)
        else:
            gen = {}
            if "centerline" in attrs:
                gen["centerline"] = attrs.pop("centerline")
            for k in ("width", "speed", "profile_exponent", "direction"):
                if k in attrs:
                    gen[k] = attrs.pop(k)
            if "flow_resolution" in attrs:
                gen["resolution"] = attrs.pop("flow_resolution")
            if "obstacle_circles" in attrs:
                gen["circles"] = attrs.pop("obstacle_circles")
            if "obstacle_polygon_points" in attrs or "obstacle_polygon_counts" in attrs:
                pts = np.asarray(attrs.pop("obstacle_polygon_points", np.zeros((0, 2))), dtype=np.float64)
                counts = [int(c) for c in attrs.pop("obstacle_polygon_counts", [])]
                if sum(counts) != len(pts):
                    raise WarpwaterError(f"warpwater:obstacle_polygon_counts sum to {sum(counts)} but "
                                         f"warpwater:obstacle_polygon_points holds {len(pts)} points")
                gen["polygons"] = np.split(pts, np.cumsum(counts)[:-1]) if counts else []
            reject_unknown("flow", attrs, allowed)
            flow, _ = generate_flow(size, center, **gen)
        reject_unknown("flow", attrs, allowed)
        return cls(flow, **kwargs)
