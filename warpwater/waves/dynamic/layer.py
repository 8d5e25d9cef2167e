"""DynamicWaves: a height field that evolves under linear water-wave dynamics (issue 17, step 1).

A periodic N x N grid of side L carries the surface height h and the surface velocity potential
phi. Each step of fixed length dt

    1. absorbs in the border band: h, phi *= exp(-sigma(x) dt), sigma = sigma_max (s_x^2 + s_z^2),
       s = depth into the band / band width (0 outside the band, 1 at the grid edge);
    2. FFTs c = h + i phi, propagates every mode exactly (``kernels.evolve_step``: w^2 = g k tanh(k d),
       damping e^(-(gamma + 2 nu k^2) dt)) and inverse-FFTs back.

Step 2 is the exact solution of the linear problem, so dispersion is exact at any dt and the step
is unconditionally stable; step 1 is a factor in (0, 1]. There is no stability limit on dt; dt
sets how often sources and absorption act (and, in later steps of issue 17, the coupling).

Time: the state lives on the lattice t_n = t_start + n dt. ``update(t)`` takes the state to
n = floor((t - t_start) / dt + 1e-6) by whole steps and writes the sampler's maps at exactly t,
propagating the state over tau = t - t_n < dt (without absorption, which acts per step). So the
state, and the maps at any t, depend only on t and the impulses (added at the state time t_n),
never on how often ``update`` was called. Time only moves forward: a t before t_n is refused
(``reset()`` starts over); t_start is the first update's t unless given.

Following a target: ``recenter(x, z)`` moves the grid by whole cells (state and maps shifted
exactly, the entering strip still), so the waves stay put in the world.

Energy (per unit density, Parseval): E = (g/2) int h^2 dA + (1/2) int phi K phi dA
= (dA / N^2) (1/2) sum_k (g |H|^2 + K |Phi|^2); the exact propagator keeps each mode's share,
damping and absorption only remove energy.
"""

import math

import numpy as np
import warp as wp

from ...core import (GRAVITY, WarpwaterError, check_finite, check_int, check_memory, check_positive,
                    check_power_of_two, check_range, resolve_device)
from ..base import WaveModel, register_model, reject_unknown
from ..fft import MAX_RESOLUTION, MIN_RESOLUTION, FFT2D
from . import kernels as K
from .foam import DynamicFoam
from . import sources as S

BORDER_DEFAULT = 0.125
"""Absorbing band width per side, as a fraction of the grid side."""

ABSORPTION_PER_OMEGA = 0.5
"""sigma_max / w_b of the default absorption (tuned in docs/dynamic_waves.md)."""

STEP_SLACK = 1e-6
"""Fraction of a step by which t may fall short of t_n and still count as t_n (float64 rounding of
t / dt: 0.3 / 0.1 = 2.9999999999999996)."""

IMPULSE_KINDS = ("height", "potential")

TEXEL_BYTES = 8 * 3 + 16 * 3 + 16 + 8 * 2 + 16 * 2
"""Device bytes per sample: field, spectrum and stepped spectrum (vec2), two packed output channels
in and out and the maps (vec4-sized), the coefficient table (vec4), the two FFT plans' scratch and
output (1 and 2 channels)."""


def _scalar(name: str, arr: np.ndarray) -> float:
    if arr.ndim != 0:
        raise WarpwaterError(f"{name} must be a single number, got an array of shape {arr.shape}")
    return float(arr)


def default_absorption(size: float, border: float, gravity: float) -> float:
    """sigma_max [1/s]: ``ABSORPTION_PER_OMEGA`` times w of the wave as long as the band is wide,
    w_b = sqrt(g 2 pi / (border L)) (see docs/dynamic_waves.md for the tuning)."""
    if border <= 0.0:
        return 0.0
    return ABSORPTION_PER_OMEGA * math.sqrt(gravity * 2.0 * math.pi / (border * size))


ATTRIBUTE_NAMES = {"size": "grid_size", "resolution": "grid_resolution", "center": "grid_center"}
"""Constructor argument -> ``warpwater:`` attribute name where they differ: a water prim's own
``size``, ``resolution`` and ``center`` shape its surface mesh (``SURFACE_ATTRIBUTES``)."""

FOAM_ATTRIBUTES = {"threshold": "foam_threshold", "gain": "foam_gain", "half_life": "foam_half_life"}
"""``enable_foam`` argument -> ``warpwater:`` attribute: s_0 (a slope, dimensionless), G [1/s],
T_half [s]. A layer authored with any of them has foam (the others at their defaults)."""


@register_model("dynamic")
class DynamicWaves(WaveModel):
    """Dynamic wave layer: linear water waves on a square grid, exact spectral propagator.

    Args:
        size: grid side L [m] (> 0).
        resolution: N samples per side, a power of two in [64, 1024] (the FFT's range).
        center: world (x, z) [m] of the grid centre; samples sit at center - L/2 + (i, j) L / N.
        depth: water depth d [m] (> 0), or None for deep water.
        dt: step [s] in (0, 1]; any dt is stable (module docstring).
        damping: gamma [1/s] >= 0, uniform decay of every mode (e^(-gamma t)).
        viscosity: nu [m^2/s] >= 0, viscous decay e^(-2 nu k^2 t) (water: 1e-6).
        gravity: g [m/s^2] (> 0).
        border: absorbing band width per side as a fraction of L, in [0, 0.25]; 0 = periodic grid.
        absorption: sigma_max [1/s] at the grid edge (>= 0); None = ``default_absorption``.
        start_time: t_start [s] of the still initial state; None = the first ``update``'s t.
        max_steps_per_update: refuse an ``update`` that would take more steps than this.
        device: where the state lives (a consumer on another device moves it there).

    The sampler (``DynamicParams`` / ``dynamic_sample``) returns a vertical displacement, its
    slopes and dh/dt, bilinear in the maps, zero outside the grid: it adds to any base sea in
    :class:`~warpwater.waves.base.LayeredWaves`.
    """

    Params = K.DynamicParams
    sample = K.dynamic_sample

    def __init__(self, size: float = 64.0, resolution: int = 256, center=(0.0, 0.0), depth: float | None = None,
                 dt: float = 1.0 / 60.0, damping: float = 0.0, viscosity: float = 0.0, gravity: float = GRAVITY,
                 border: float = BORDER_DEFAULT, absorption: float | None = None, start_time: float | None = None,
                 max_steps_per_update: int = 100_000, device=None):
        super().__init__()
        self.size = _scalar("size", check_positive("size", size))
        self.resolution = check_power_of_two("resolution", resolution, MIN_RESOLUTION, MAX_RESOLUTION)
        c = check_finite("center", center)
        if c.shape != (2,):
            raise WarpwaterError(f"center must be (x, z) [m], got shape {c.shape}")
        self.center = (float(c[0]), float(c[1]))
        self.depth = None if depth is None else _scalar("depth", check_positive("depth", depth))
        self.dt = _scalar("dt", check_range("dt", dt, 0.0, 1.0, lo_open=True))
        self.damping = _scalar("damping", check_range("damping", damping, 0.0))
        self.viscosity = _scalar("viscosity", check_range("viscosity", viscosity, 0.0))
        self.gravity = _scalar("gravity", check_positive("gravity", gravity))
        self.border = _scalar("border", check_range("border", border, 0.0, 0.25))
        if absorption is None:
            self.absorption = default_absorption(self.size, self.border, self.gravity)
            self._absorption_given = False
        else:
            self.absorption = _scalar("absorption", check_range("absorption", absorption, 0.0))
            self._absorption_given = True
        self.start_time = None if start_time is None else _scalar("start_time", check_finite("start_time", start_time))
        self.max_steps_per_update = check_int("max_steps_per_update", max_steps_per_update, 1)
        self.device = None
        self._foam = None
        self._allocate(resolve_device(device))
        self.reset()

    # -- geometry ---------------------------------------------------------------------------------
    @property
    def cell(self) -> float:
        """Sample spacing dx = L / N [m]."""
        return self.size / self.resolution

    @property
    def origin(self) -> tuple[float, float]:
        """World (x, z) [m] of sample (0, 0)."""
        return (self.center[0] - 0.5 * self.size, self.center[1] - 0.5 * self.size)

    @property
    def band_samples(self) -> float:
        """Absorbing band width in samples."""
        return self.border * self.resolution

    def grid_xz(self) -> tuple[np.ndarray, np.ndarray]:
        """World x and z [m] of the samples along each axis (float64)."""
        i = np.arange(self.resolution, dtype=np.float64) * self.cell
        return self.origin[0] + i, self.origin[1] + i

    # -- device state -----------------------------------------------------------------------------
    def _allocate(self, device):
        """Allocate everything on ``device``; the state (if any) is copied over."""
        carried = None
        if self.device is not None:
            carried = (self._field.numpy().copy(), self._maps.numpy().copy())
        n = self.resolution
        check_memory("resolution", TEXEL_BYTES * n * n, device, f"a {n} x {n} dynamic wave layer")
        self.device = d = device
        self._field = wp.zeros((n, n), dtype=wp.vec2, device=d)  # h + i phi
        self._spec = wp.zeros((n, n), dtype=wp.vec2, device=d)  # FFT of the field (scratch)
        self._spec_out = wp.zeros((n, n), dtype=wp.vec2, device=d)  # spectrum of the field after a step
        self._channels = wp.zeros((2, n, n), dtype=wp.vec2, device=d)
        self._fields = wp.zeros((2, n, n), dtype=wp.vec2, device=d)
        self._maps = wp.zeros((n, n), dtype=wp.vec4, device=d)
        self._maps_scratch = None  # recenter()'s, allocated on its first use
        self._coef = wp.empty((n, n), dtype=wp.vec4, device=d)
        self._sigma = wp.empty(n, dtype=float, device=d)
        self._keep = wp.empty(n, dtype=float, device=d)
        self._energy_rows = wp.empty(n, dtype=wp.float64, device=d)
        self._fft = FFT2D(n, 1, device=d)
        self._fft2 = FFT2D(n, 2, device=d)
        depth = -1.0 if self.depth is None else self.depth
        wp.launch(K.init_coefficients, (n, n), device=d,
                  inputs=[n, wp.float64(2.0 * math.pi / self.size), wp.float64(depth), wp.float64(self.gravity),
                          wp.float64(self.dt), wp.float64(self.damping), wp.float64(self.viscosity)],
                  outputs=[self._coef])
        wp.launch(K.init_border, n, device=d, inputs=[n, self.band_samples, self.absorption, self.dt],
                  outputs=[self._sigma, self._keep])
        p = K.DynamicParams()
        p.maps = self._maps
        p.origin = wp.array([self.origin], dtype=wp.vec2, device=d)
        p.inv_cell = 1.0 / self.cell
        p.n = n
        self._params = p
        self._params_cache.clear()
        if carried is not None:
            self._field.assign(wp.array(carried[0], dtype=wp.vec2, device=d))
            self._maps.assign(wp.array(carried[1], dtype=wp.vec4, device=d))
        if self._foam is not None:
            self._foam.allocate(d)
        self._spectrum_valid = False

    def _make_params(self, device):
        if device != self.device:
            self._allocate(device)
        return self._params

    def reset(self) -> None:
        """Still water again (h = phi = 0) at step 0; t_start as given (or the next update's t)."""
        self._field.zero_()
        self._maps.zero_()
        if self._foam is not None:
            self._foam.map.zero_()
        self._spectrum_valid = False
        self.steps = 0
        self._t_start = self.start_time
        self.time = None  # t of the maps (last update)
        self._dirty = True

    # -- time -------------------------------------------------------------------------------------
    @property
    def state_time(self) -> float | None:
        """t_n [s] of the state (None before the first update when start_time is None)."""
        return None if self._t_start is None else self._t_start + self.steps * self.dt

    def steps_at(self, t: float) -> int:
        """The step n = floor((t - t_start) / dt + 1e-6) whose state ``update(t)`` samples."""
        return int(math.floor((float(t) - self._t_start) / self.dt + STEP_SLACK))

    def step(self, count: int = 1) -> None:
        """Advance the state by ``count`` >= 0 steps (the maps follow at the next ``update``)."""
        count = check_int("count", count, 0)
        if count and self._t_start is None:
            self._t_start = 0.0 if self.start_time is None else self.start_time
        d, n, fft = self.device, self.resolution, self._fft
        for _ in range(count):
            if self.absorption > 0.0 and self.border > 0.0:
                wp.launch(K.absorb, (n, n), device=d, inputs=[self._field, self._keep])
            fft.forward(self._field, self._spec)
            wp.launch(K.evolve_step, (n, n), device=d, inputs=[self._spec, self._coef, n], outputs=[self._spec_out])
            fft.inverse(self._spec_out, self._field)
            if self._foam is not None:
                self._foam.advance()
        if count:
            self.steps += count
            self._spectrum_valid = True
            self._dirty = True

    def history_steps(self, dt: float) -> int | None:
        """None: the layer's state is its whole past (sources, impulses, bodies), never forgotten."""
        return None

    def update(self, t: float, device=None) -> None:
        """Bring the state to step ``steps_at(t)`` and the sampler's maps to exactly t (module
        docstring). Refuses a t before the state time, and a jump of more than
        ``max_steps_per_update`` steps."""
        t = float(check_finite("t", t))
        if device is not None and resolve_device(device) != self.device:
            self._allocate(resolve_device(device))
        if self._t_start is None:
            self._t_start = t
        target = self.steps_at(t)
        if target < self.steps:
            raise WarpwaterError(
                f"t = {t!r} s is before the dynamic wave layer's state time {self.state_time!r} s (step {self.steps}, "
                f"dt = {self.dt:g} s); the layer only moves forward in time: call reset() to start again")
        if target - self.steps > self.max_steps_per_update:
            raise WarpwaterError(
                f"t = {t!r} s is {target - self.steps} steps of dt = {self.dt:g} s past the state time "
                f"{self.state_time!r} s, more than max_steps_per_update = {self.max_steps_per_update}")
        self.step(target - self.steps)
        if t != self.time or self._dirty:
            self._write_maps(t - self.state_time)
            self.time = t
            self._dirty = False

    def _current_spectrum(self) -> wp.array:
        """Spectrum of the current field (the last step's, or a forward FFT after an edit)."""
        if not self._spectrum_valid:
            self._fft.forward(self._field, self._spec_out)
            self._spectrum_valid = True
        return self._spec_out

    def _write_maps(self, tau: float) -> None:
        d, n = self.device, self.resolution
        spec = self._current_spectrum()
        depth = -1.0 if self.depth is None else self.depth
        wp.launch(K.output_spectra, (n, n), device=d,
                  inputs=[spec, n, 2.0 * math.pi / self.size, depth, self.gravity, self.damping, self.viscosity, tau],
                  outputs=[self._channels])
        self._fft2.inverse(self._channels, self._fields)
        wp.launch(K.write_maps, (n, n), device=d, inputs=[self._fields, self._sigma], outputs=[self._maps])

    # -- following a target -----------------------------------------------------------------------
    def recenter(self, x: float, z: float) -> tuple[int, int]:
        """Move the grid so its centre is the point nearest (x, z) [m] on the sample lattice (whole
        cells), keeping the waves where they are in the world: state and maps are shifted by whole
        samples (exact, no resampling), the strip that enters the grid starts still. Call it each
        frame with a boat's or the camera's position to follow it. Returns the shift (di, dj) in cells."""
        x = float(check_finite("x", x))
        z = float(check_finite("z", z))
        di = int(round((x - self.center[0]) / self.cell))
        dj = int(round((z - self.center[1]) / self.cell))
        if di == 0 and dj == 0:
            return 0, 0
        n, d = self.resolution, self.device
        wp.launch(K.shift_grid, (n, n), device=d, inputs=[self._field, di, dj, wp.vec2(0.0)], outputs=[self._spec])
        wp.copy(self._field, self._spec)
        if self._maps_scratch is None:
            self._maps_scratch = wp.empty_like(self._maps)
        wp.launch(K.shift_grid, (n, n), device=d, inputs=[self._maps, di, dj, wp.vec4(0.0)],
                  outputs=[self._maps_scratch])
        wp.copy(self._maps, self._maps_scratch)
        if self._foam is not None:
            self._foam.shift(di, dj)
        self.center = (self.center[0] + di * self.cell, self.center[1] + dj * self.cell)
        self._params.origin.fill_(wp.vec2(*self.origin))
        self._spectrum_valid = False
        return di, dj

    # -- foam (foam.py) -----------------------------------------------------------------------------
    def enable_foam(self, threshold: float = 0.2, gain: float = 5.0, half_life: float = 2.0) -> DynamicFoam:
        """Give the layer a foam map (``foam.py``): after each step f <- min(1, f 2^(-dt / half_life)
        + dt gain max(0, |grad h| - threshold)). From then on ``has_foam`` is True and surfaces
        can write ``foam``. Returns the :class:`~.foam.DynamicFoam` (also ``self.foam``)."""
        self._foam = DynamicFoam(self, threshold, gain, half_life)
        return self._foam

    @property
    def foam(self) -> DynamicFoam | None:
        """The foam map (None until ``enable_foam``)."""
        return self._foam

    @property
    def has_foam(self) -> bool:
        return self._foam is not None

    def foam_at(self, rest_xz, out=None) -> wp.array:
        """Foam coverage in [0, 1] at world rest points, at the state time t_n (device array)."""
        if self._foam is None:
            raise WarpwaterError("this dynamic wave layer has no foam: call enable_foam() first")
        if isinstance(rest_xz, wp.array) and rest_xz.device != self.device:
            self._allocate(rest_xz.device)
        return self._foam.sample(rest_xz, out)

    def foam_on_grid(self, grid, rest_xz, out) -> wp.array:
        """:meth:`foam_at` (the grid struct is not needed: the foam map is sampled bilinearly)."""
        return self.foam_at(rest_xz, out)

    # -- sources and state ------------------------------------------------------------------------
    def add_impulse(self, x: float, z: float, radius: float, strength: float, kind: str = "height") -> None:
        """Add a Gaussian g(x) = strength exp(-|x - (x, z)|^2 / radius^2) to the state at the state time.

        ``kind="height"``: to h (strength [m]; a dropped bump of water, adding volume
        strength pi radius^2). ``kind="potential"``: to phi (strength [m^2/s]; a pressure impulse
        -rho phi, e.g. a slap, adding no volume; the surface starts to rise where strength > 0).
        The Gaussian is evaluated on the grid, not wrapped; radius below ~dx aliases. Seen by the
        sampler from the next ``update``."""
        x = float(check_finite("x", x))
        z = float(check_finite("z", z))
        radius = float(check_positive("radius", radius))
        strength = float(check_finite("strength", strength))
        if kind not in IMPULSE_KINDS:
            raise WarpwaterError(f"kind must be one of {', '.join(map(repr, IMPULSE_KINDS))}; got {kind!r}")
        if self._t_start is None:
            self._t_start = 0.0 if self.start_time is None else self.start_time
        n = self.resolution
        p = wp.vec2(x, z)  # a line impulse with coinciding ends: the point's Gaussian, bit for bit
        wp.launch(S.add_line_gaussian, (n, n), device=self.device,
                  inputs=[self._field, wp.vec2(*self.origin), self.cell, p, p, 1.0 / (radius * radius), strength,
                          IMPULSE_KINDS.index(kind)])
        self._spectrum_valid = False
        self._dirty = True

    def add_line_impulse(self, x0: float, z0: float, x1: float, z1: float, radius: float, strength: float,
                         kind: str = "height") -> None:
        """Add a Gaussian tube g(x) = strength exp(-d^2 / radius^2) around the segment from (x0, z0)
        to (x1, z1) [m] (d = distance to the segment; a point impulse when the ends coincide), at
        the state time: a paddle, a plank slapped flat, a wave maker. ``kind`` as in
        :meth:`add_impulse`; a height tube adds the volume
        strength (pi radius^2 + sqrt(pi) radius |segment|) (``sources.line_volume``)."""
        S.line_impulse(self, x0, z0, x1, z1, radius, strength, kind, IMPULSE_KINDS)
        self._touch_state()

    def move_volume_sources(self, new_xz, new_volume, radius, old_xz=None, old_volume=None) -> None:
        """Add the change of a distribution of volume sources to h at the state time: each source s
        puts V_s [m^3] at p_s = (x, z) [m], spread by a truncated Gaussian of radius a_s [m]
        normalised on the grid (``sources.py``), so the water added is sum_s (V_new - V_old)
        exactly (float32 rounding); a source that did not change adds exactly 0. This is how a
        floating body's displaced volume enters the layer (``warpwater.bodies.wave_sources``).

        Args: host arrays or ``wp.array`` on the layer's device (device arrays are used as is,
        unchecked): ``new_xz`` (S, 2) / vec2, ``new_volume`` (S,), ``radius`` a number or (S,)
        in (0, ``sources.max_source_radius``], ``old_xz``, ``old_volume`` likewise or both None
        (sources appearing from nothing)."""
        S.move_volume_sources(self, new_xz, new_volume, radius, old_xz, old_volume)
        self._touch_state()

    def _touch_state(self) -> None:
        """The state was edited in place: the spectrum and the maps are stale."""
        if self._t_start is None:
            self._t_start = 0.0 if self.start_time is None else self.start_time
        self._spectrum_valid = False
        self._dirty = True

    def set_state(self, height, potential=None) -> None:
        """Replace the state by host arrays h [m] and phi [m^2/s] of shape (N, N) (index [i, j] at
        x_ij, i along x); phi None = 0."""
        n = self.resolution
        h = check_finite("height", height)
        p = np.zeros_like(h) if potential is None else check_finite("potential", potential)
        for name, a in (("height", h), ("potential", p)):
            if a.shape != (n, n):
                raise WarpwaterError(f"{name} must have shape ({n}, {n}), got {a.shape}")
        self._field.assign(wp.array(np.stack([h, p], axis=-1).astype(np.float32), dtype=wp.vec2, device=self.device))
        if self._t_start is None:
            self._t_start = 0.0 if self.start_time is None else self.start_time
        self._spectrum_valid = False
        self._dirty = True

    def state_numpy(self) -> tuple[np.ndarray, np.ndarray]:
        """(h, phi) of the state at t_n as float64 host arrays (N, N) (reads back)."""
        f = self._field.numpy().astype(np.float64)
        return f[..., 0], f[..., 1]

    def maps_numpy(self) -> np.ndarray:
        """The sampler's maps (N, N, 4): h, dh/dx, dh/dz, dh/dt at the last update's t (reads back)."""
        return self._maps.numpy().astype(np.float64)

    def energy(self) -> float:
        """E / rho [m^5 s^-2] of the state (module docstring), float64 sums on the device."""
        n = self.resolution
        spec = self._current_spectrum()
        depth = -1.0 if self.depth is None else self.depth
        wp.launch(K.mode_energy, n, device=self.device,
                  inputs=[spec, n, wp.float64(2.0 * math.pi / self.size), wp.float64(depth),
                          wp.float64(self.gravity)], outputs=[self._energy_rows])
        return float(self._energy_rows.numpy().sum()) * 0.5 * self.cell**2 / n**2

    # -- attributes -------------------------------------------------------------------------------
    def to_attributes(self):
        """The ``warpwater:`` attributes (``size``, ``resolution``, ``center`` as ``grid_*``, see
        ``ATTRIBUTE_NAMES``; with foam, ``FOAM_ATTRIBUTES``)."""
        attrs = {"grid_size": self.size, "grid_resolution": self.resolution, "grid_center": self.center, "dt": self.dt,
                 "damping": self.damping, "viscosity": self.viscosity, "gravity": self.gravity,
                 "border": self.border}
        if self.depth is not None:
            attrs["depth"] = self.depth
        if self._absorption_given:
            attrs["absorption"] = self.absorption
        if self.start_time is not None:
            attrs["start_time"] = self.start_time
        if self._foam is not None:
            for arg, name in FOAM_ATTRIBUTES.items():
                attrs[name] = getattr(self._foam, arg)
        return attrs

    @classmethod
    def from_attributes(cls, attrs):
        attrs = dict(attrs)
        keys = ("size", "resolution", "center", "depth", "dt", "damping", "viscosity", "gravity", "border",
                "absorption", "start_time")
        names = [ATTRIBUTE_NAMES.get(k, k) for k in keys]
        kw = {k: attrs.pop(name) for k, name in zip(keys, names) if name in attrs}
        foam = {k: attrs.pop(name) for k, name in FOAM_ATTRIBUTES.items() if name in attrs}
        reject_unknown("dynamic", attrs, names + list(FOAM_ATTRIBUTES.values()))
        if "resolution" in kw:
            kw["resolution"] = check_int("grid_resolution", kw["resolution"])
        if "center" in kw:
            kw["center"] = tuple(check_finite("grid_center", kw["center"]).reshape(-1))
        if foam:  # checked before the grid is allocated (names the attribute: foam.DynamicFoam)
            DynamicFoam.check(**foam)
        layer = cls(**kw)
        if foam:
            layer.enable_foam(**foam)
        return layer
