"""Spray particles: thrown off breaking crests (and by bodies), flying ballistically with linear air
drag, removed on re-entry where they feed the foam (issue 21, point 2).

**Motion.** A droplet obeys dv/dt = g - k (v - w) (gravity g = (0, -9.81, 0) m/s^2, drag rate
k [1/s] >= 0, wind w [m/s]). With x0, v0 at emission and age tau the closed form is

    v(tau) = v0 e + w (1 - e) + g phi1,        e = exp(-k tau),
    x(tau) = x0 + v0 phi1 + w (tau - phi1) + g phi2,
    phi1 = (1 - e) / k,   phi2 = (k tau - 1 + e) / k^2

(phi1 -> tau, phi2 -> tau^2 / 2 as k -> 0: the drag-free parabola). Every step evaluates it from
(x0, v0, age) in float64 (series in y = k tau below y = 0.05, where the differences cancel), so
positions carry no integration error: only the float32 rounding of x0, v0 and of the stored
position. The age is (n - n_0) dt, n the step count and n_0 the step of emission.

**Re-entry.** After each step a particle whose height is below the water surface there
(``bodies.water_query.height_at``: the height at the world (x, z), horizontal displacement
solved for) or older than ``lifetime`` is removed; on re-entry it deposits ``foam_area`` [m^2] of
sea foam at its (x, z) (``FoamField.deposit``'s cloud-in-cell). So no particle alive after a step
is below the surface.

**Emission.** An emitter grid of M x M cells (centre, size): the expected count of a cell in a
step is mu = R dt dA max(0, J_s - J) (R [1/(m^2 s)] the rate per unit of Jacobian below the spray
threshold J_s, J at the cell centre); it emits floor(mu) + [xi < frac(mu)] particles (at most 8),
each from a random point of the cell, lifted onto the surface (the sample's displacement, + its
radius along the normal, and at least its radius above the height found at its new (x, z)), with velocity v_surface + V_j (1 + s xi') normalize(N + s h), V_j the jet
speed, s the spread and h a random horizontal vector. Radii are uniform in [r_min, r_max].

**Determinism.** Random numbers come from ``wp.rand_init(hash(seed, n), cell)`` (a counter-based
PCG: the same stream on any device). A cell's particles go to fixed slots: the exclusive prefix sum
of the counts (``wp.utils.array_scan``, exact integers) ranks them, slot = (head + rank) mod C in a
ring of C = ``budget`` slots (the oldest are overwritten when the budget is full; a step emitting
more than C keeps its last C). Ids count every particle ever emitted. No slot depends on thread
order, so the same seed gives the same particles on CPU and CUDA (positions to float rounding).
"""

import dataclasses
import functools

import numpy as np
import warp as wp

from ..bodies.water_query import height_at
from ..core import (GRAVITY, KERNEL_OPTIONS, WarpwaterError, check_finite, check_int, check_positive, check_range,
                    resolve_device)
from ..cpu_threads import launch
from ..waves.base import wave_jacobian, wave_normal
from ..waves.flat import FlatWater
from .field import add_cic

wp.set_module_options(KERNEL_OPTIONS)

MAX_PER_CELL = wp.constant(8)
SERIES_BELOW = 0.05
"""y = k tau below which phi1, phi2 are evaluated by their series (terms to y^6: error < y^7 / 7! ~ 1e-13)."""


@dataclasses.dataclass(frozen=True)
class SpraySettings:
    """Parameters of :class:`SprayParticles` (module docstring; USD ``warpwater:spray_*``).

    budget C in [1, 2^28] particle slots; rate R [1/(m^2 s)] >= 0; threshold J_s; jet V_j [m/s] >= 0;
    spread s in [0, 2]; drag k [1/s] >= 0; wind w [m/s] (3 finite numbers); radius [r_min, r_max] [m]
    > 0; foam_area [m^2] >= 0 per re-entering particle; lifetime [s] > 0; emitter size [m] > 0 and
    resolution M in [1, 4096]; seed an integer in [0, 2^31)."""

    budget: int = 100_000
    rate: float = 2.0
    threshold: float = 0.2
    jet: float = 3.0
    spread: float = 0.4
    drag: float = 0.5
    wind: tuple = (0.0, 0.0, 0.0)
    radius_min: float = 0.01
    radius_max: float = 0.04
    foam_area: float = 0.02
    lifetime: float = 8.0
    emit_size: float = 256.0
    emit_resolution: int = 256
    seed: int = 0

    def __post_init__(self):
        f = object.__setattr__
        f(self, "budget", check_int("spray budget", self.budget, 1, 1 << 28))
        f(self, "rate", float(check_positive("spray rate", self.rate, allow_zero=True)))
        f(self, "threshold", float(check_range("spray threshold", self.threshold, -10.0, 10.0)))
        f(self, "jet", float(check_positive("spray jet", self.jet, allow_zero=True)))
        f(self, "spread", float(check_range("spray spread", self.spread, 0.0, 2.0)))
        f(self, "drag", float(check_positive("spray drag", self.drag, allow_zero=True)))
        w = check_finite("spray wind", self.wind)
        if w.shape != (3,):
            raise WarpwaterError(f"spray wind must be (w_x, w_y, w_z) [m/s], got shape {w.shape}")
        f(self, "wind", tuple(float(v) for v in w))
        f(self, "radius_min", float(check_positive("spray radius_min", self.radius_min)))
        f(self, "radius_max", float(check_positive("spray radius_max", self.radius_max)))
        if self.radius_max < self.radius_min:
            raise WarpwaterError(f"spray radius_max must be >= radius_min ({self.radius_min:g} m), "
                                 f"got {self.radius_max:g}")
        f(self, "foam_area", float(check_positive("spray foam_area", self.foam_area, allow_zero=True)))
        f(self, "lifetime", float(check_positive("spray lifetime", self.lifetime)))
        f(self, "emit_size", float(check_positive("spray emit_size", self.emit_size)))
        f(self, "emit_resolution", check_int("spray emit_resolution", self.emit_resolution, 1, 4096))
        f(self, "seed", check_int("spray seed", self.seed, 0, 2**31 - 1))


def step_hash(seed: int, step: int) -> int:
    """A 31-bit stream key of (seed, step) (splitmix64 finaliser, host integers)."""
    z = (int(seed) * 0x9E3779B97F4A7C15 + int(step) + 1) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
    return int((z ^ (z >> 31)) & 0x7FFFFFFF)


@wp.func
def drag_phis(k: wp.float64, tau: wp.float64) -> wp.vec2d:
    """(phi1, phi2) = ((1 - e) / k, (k tau - 1 + e) / k^2), e = exp(-k tau), in float64."""
    y = k * tau
    if y < wp.float64(SERIES_BELOW):
        one = wp.float64(1.0)
        p1 = tau * (one - y / wp.float64(2.0) * (one - y / wp.float64(3.0) * (one - y / wp.float64(4.0) * (
            one - y / wp.float64(5.0) * (one - y / wp.float64(6.0) * (one - y / wp.float64(7.0)))))))
        p2 = tau * tau * (one - y / wp.float64(3.0) * (one - y / wp.float64(4.0) * (one - y / wp.float64(5.0) * (
            one - y / wp.float64(6.0) * (one - y / wp.float64(7.0) * (one - y / wp.float64(8.0))))))) / wp.float64(2.0)
        return wp.vec2d(p1, p2)
    e = wp.exp(-y)
    return wp.vec2d((wp.float64(1.0) - e) / k, (y - wp.float64(1.0) + e) / (k * k))


@wp.func
def ballistic(x0: wp.vec3, v0: wp.vec3, wind: wp.vec3, k: float, tau: wp.float64) -> wp.vec3:
    """x(tau) of the module docstring (float64 inside, rounded once)."""
    ph = drag_phis(wp.float64(k), tau)
    out = wp.vec3()
    for c in range(3):
        g = wp.float64(0.0)
        if c == 1:
            g = wp.float64(-GRAVITY)
        x = wp.float64(x0[c]) + wp.float64(v0[c]) * ph[0] + wp.float64(wind[c]) * (tau - ph[0]) + g * ph[1]
        out[c] = float(x)
    return out


@functools.cache
def advance_kernel(params_type, sample_func):
    """Kernel: positions at the step's age, removal below the surface or past the lifetime (one
    thread per slot; ``entered`` = 1 where a particle re-entered this step, for ``deposit_entries``).
    No atomics: banded on the CPU (``band_start``)."""
    water = height_at(params_type, sample_func)

    def spray_advance(params: params_type, t: float, step: int, dt: wp.float64, k: float, wind: wp.vec3,
                      lifetime: wp.float64, x0: wp.array(dtype=wp.vec3), v0: wp.array(dtype=wp.vec3),
                      birth: wp.array(dtype=int), alive: wp.array(dtype=int), pos: wp.array(dtype=wp.vec3),
                      entered: wp.array(dtype=int), band_start: int):
        i = wp.tid() + band_start
        entered[i] = 0
        if alive[i] == 0:
            return
        tau = wp.float64(step - birth[i]) * dt
        p = ballistic(x0[i], v0[i], wind, k, tau)
        pos[i] = p
        h = water(params, wp.vec2(p[0], p[2]), t).height
        if p[1] >= h and tau <= lifetime:
            return
        alive[i] = 0
        if p[1] < h:
            entered[i] = 1

    return wp.kernel(spray_advance, module="unique", module_options=KERNEL_OPTIONS)


@wp.kernel
def deposit_entries(entered: wp.array(dtype=int), pos: wp.array(dtype=wp.vec3), foam: wp.array2d(dtype=float),
                    foam_origin: wp.vec2, foam_inv_cell: float, amount: float):
    """Re-entered particles put ``amount`` (foam_area / dx^2) into the foam, cloud-in-cell (atomic
    adds: one CPU thread)."""
    i = wp.tid()
    if entered[i] == 0:
        return
    p = pos[i]
    add_cic(foam, (p[0] - foam_origin[0]) * foam_inv_cell - 0.5, (p[2] - foam_origin[1]) * foam_inv_cell - 0.5, amount)


@functools.cache
def count_kernel(params_type, sample_func):
    """Kernel: per emitter cell the number of particles this step (module docstring)."""

    def spray_count(params: params_type, origin: wp.vec2, cell: float, m: int, t: float, threshold: float,
                    scale: float, key: int, counts: wp.array(dtype=int)):
        c = wp.tid()
        x = origin + wp.vec2((float(c % m) + 0.5) * cell, (float(c // m) + 0.5) * cell)
        mu = scale * (threshold - wave_jacobian(sample_func(params, x, t)))
        n = int(0)
        if mu > 0.0 and wp.isfinite(mu):
            state = wp.rand_init(key, c)
            mu = wp.min(mu, float(MAX_PER_CELL))
            n = int(wp.floor(mu))
            if wp.randf(state) < mu - float(n):
                n += 1
            n = wp.min(n, MAX_PER_CELL)
        counts[c] = n

    return wp.kernel(spray_count, module="unique", module_options=KERNEL_OPTIONS)


@wp.func
def new_velocity(v: wp.vec3, normal: wp.vec3, jet: float, spread: float, r0: float, r1: float, r2: float) -> wp.vec3:
    """v + V_j (1 + s xi') normalize(N + s h) (module docstring); h = (2 r0 - 1, 0, 2 r1 - 1), xi' = r2 - 1/2."""
    speed = jet * (1.0 + spread * (r2 - 0.5))
    return v + speed * wp.normalize(normal + spread * wp.vec3(2.0 * r0 - 1.0, 0.0, 2.0 * r1 - 1.0))


@functools.cache
def emit_kernel(params_type, sample_func):
    """Kernel: write cell c's particles into their ring slots (module docstring); a particle starts
    at least its radius above the height ``height_at`` finds at its (x, z) (what re-entry tests)."""
    water = height_at(params_type, sample_func)

    def spray_emit(params: params_type, origin: wp.vec2, cell: float, m: int, t: float, key: int, step: int,
                   jet: float, spread: float, r_min: float, r_max: float, counts: wp.array(dtype=int),
                   offsets: wp.array(dtype=int), head: wp.array(dtype=int), emitted: wp.array(dtype=int),
                   x0: wp.array(dtype=wp.vec3), v0: wp.array(dtype=wp.vec3), birth: wp.array(dtype=int),
                   alive: wp.array(dtype=int), ids: wp.array(dtype=int), radius: wp.array(dtype=float),
                   pos: wp.array(dtype=wp.vec3)):
        c = wp.tid()
        n = counts[c]
        if n == 0:
            return
        cap = x0.shape[0]
        last = counts.shape[0] - 1
        total = offsets[last] + counts[last]
        state = wp.rand_init(key, c)
        wp.randf(state)  # the count's draw
        for r in range(n):
            rank = offsets[c] + r
            xz = origin + wp.vec2((float(c % m) + wp.randf(state)) * cell, (float(c // m) + wp.randf(state)) * cell)
            s = sample_func(params, xz, t)
            nrm = wave_normal(s)
            rad = r_min + (r_max - r_min) * wp.randf(state)
            r0 = wp.randf(state)
            r1 = wp.randf(state)
            r2 = wp.randf(state)
            vel = new_velocity(s.velocity, nrm, jet, spread, r0, r1, r2)
            if rank >= total - cap:
                slot = (head[0] + rank) % cap
                p = wp.vec3(xz[0], 0.0, xz[1]) + s.displacement + rad * nrm
                p[1] = wp.max(p[1], water(params, wp.vec2(p[0], p[2]), t).height + rad)
                x0[slot] = p
                pos[slot] = p
                v0[slot] = vel
                birth[slot] = step
                alive[slot] = 1
                ids[slot] = emitted[0] + rank
                radius[slot] = rad

    return wp.kernel(spray_emit, module="unique", module_options=KERNEL_OPTIONS)


@wp.kernel
def advance_head(counts: wp.array(dtype=int), offsets: wp.array(dtype=int), cap: int, head: wp.array(dtype=int),
                 emitted: wp.array(dtype=int)):
    last = counts.shape[0] - 1
    total = offsets[last] + counts[last]
    head[0] = (head[0] + total) % cap
    emitted[0] = emitted[0] + total


@wp.kernel
def emit_given(points: wp.array(dtype=wp.vec3), vel: wp.array(dtype=wp.vec3), key: int, step: int, jet: float,
               spread: float, r_min: float, r_max: float, head: wp.array(dtype=int), emitted: wp.array(dtype=int),
               x0: wp.array(dtype=wp.vec3), v0: wp.array(dtype=wp.vec3), birth: wp.array(dtype=int),
               alive: wp.array(dtype=int), ids: wp.array(dtype=int), radius: wp.array(dtype=float),
               pos: wp.array(dtype=wp.vec3)):
    """Particles at given points with given velocities + a jet along +y (``SprayParticles.emit``)."""
    r = wp.tid()
    cap = x0.shape[0]
    count = points.shape[0]
    if r < count - cap:
        return
    state = wp.rand_init(key, r)
    slot = (head[0] + r) % cap
    x0[slot] = points[r]
    pos[slot] = points[r]
    radius[slot] = r_min + (r_max - r_min) * wp.randf(state)
    r0 = wp.randf(state)
    r1 = wp.randf(state)
    r2 = wp.randf(state)
    v0[slot] = new_velocity(vel[r], wp.vec3(0.0, 1.0, 0.0), jet, spread, r0, r1, r2)
    birth[slot] = step
    alive[slot] = 1
    ids[slot] = emitted[0] + r


@wp.kernel
def advance_head_by(count: int, cap: int, head: wp.array(dtype=int), emitted: wp.array(dtype=int)):
    head[0] = (head[0] + count) % cap
    emitted[0] = emitted[0] + count


class SprayParticles:
    """A ring of ``budget`` spray particles (module docstring).

    Args:
        settings: :class:`SpraySettings` (or keyword arguments of it).
        center: (x, z) [m] of the emitter grid's centre.
        foam: a :class:`~warpwater.foam.FoamField` fed on re-entry, or None.
    """

    def __init__(self, settings: SpraySettings | None = None, center=(0.0, 0.0), foam=None, device=None, **kwargs):
        if settings is None:
            settings = SpraySettings(**kwargs)
        elif kwargs:
            settings = dataclasses.replace(settings, **kwargs)
        self.settings = s = settings
        self.device = d = resolve_device(device)
        self.foam = foam
        self.recenter(center)
        cap = s.budget
        self.x0 = wp.zeros(cap, dtype=wp.vec3, device=d)
        self.v0 = wp.zeros(cap, dtype=wp.vec3, device=d)
        self.positions = wp.zeros(cap, dtype=wp.vec3, device=d)
        """Positions [m] of every slot (alive or not) after the last step."""
        self.birth = wp.zeros(cap, dtype=int, device=d)
        self.alive = wp.zeros(cap, dtype=int, device=d)
        self.ids = wp.zeros(cap, dtype=int, device=d)
        self.radius = wp.zeros(cap, dtype=float, device=d)
        m2 = s.emit_resolution**2
        self._counts = wp.zeros(m2, dtype=int, device=d)
        self._offsets = wp.zeros(m2, dtype=int, device=d)
        self._head = wp.zeros(1, dtype=int, device=d)
        self._emitted = wp.zeros(1, dtype=int, device=d)
        self.entered = wp.zeros(cap, dtype=int, device=d)
        """1 where a particle re-entered the water in the last step."""
        self.steps = 0

    def recenter(self, center) -> None:
        c = check_finite("spray center", center)
        if c.shape != (2,):
            raise WarpwaterError(f"spray center must be (x, z) [m], got shape {c.shape}")
        s = self.settings
        self.cell = s.emit_size / s.emit_resolution
        self.origin = (float(c[0]) - s.emit_size / 2, float(c[1]) - s.emit_size / 2)

    def step(self, dt: float, model=None, t: float = 0.0) -> None:
        """Advance every particle to age + dt, remove those below ``model``'s surface at time ``t``
        (the step's end; the model ``update``d to it; None: still water at y = 0) and emit from
        its breaking crests."""
        dt = float(check_positive("spray dt", dt))
        s = self.settings
        d = self.device
        model = model if model is not None else _still_water()
        tau = model.kernel_time(t, d)
        params = model.params(d)
        self.steps += 1
        launch(advance_kernel(model.Params, model.sample), s.budget, device=d,
               inputs=[params, tau, self.steps, wp.float64(dt), s.drag, wp.vec3(*s.wind), wp.float64(s.lifetime),
                       self.x0, self.v0, self.birth, self.alive], outputs=[self.positions, self.entered])
        foam = self.foam
        if foam is not None and s.foam_area > 0.0:
            wp.launch(deposit_entries, s.budget, device=d,
                      inputs=[self.entered, self.positions, foam.sea, wp.vec2(*foam.origin), 1.0 / foam.cell,
                              s.foam_area / foam.cell**2])
        self._dt = dt
        if s.rate == 0.0:
            return
        m = s.emit_resolution
        key = step_hash(s.seed, self.steps)
        origin = wp.vec2(*self.origin)
        wp.launch(count_kernel(model.Params, model.sample), m * m, device=d,
                  inputs=[params, origin, self.cell, m, tau, s.threshold, s.rate * dt * self.cell**2, key],
                  outputs=[self._counts])
        wp.utils.array_scan(self._counts, self._offsets, inclusive=False)
        wp.launch(emit_kernel(model.Params, model.sample), m * m, device=d,
                  inputs=[params, origin, self.cell, m, tau, key, self.steps, s.jet, s.spread, s.radius_min,
                          s.radius_max, self._counts, self._offsets, self._head, self._emitted],
                  outputs=[self.x0, self.v0, self.birth, self.alive, self.ids, self.radius, self.positions])
        wp.launch(advance_head, 1, device=d, inputs=[self._counts, self._offsets, s.budget, self._head, self._emitted])

    def emit(self, points, velocities) -> None:
        """Add particles at world points (K, 3) [m] with velocities (K, 3) [m/s] (+ the jet along
        +y, spread): bodies slamming into the water. They fly from the next step on."""
        p = check_finite("spray points", points)
        v = check_finite("spray velocities", velocities)
        if p.ndim != 2 or p.shape[1] != 3:
            raise WarpwaterError(f"spray points must have shape (K, 3), got {p.shape}")
        if v.shape != p.shape:
            raise WarpwaterError(f"spray velocities must have one (v_x, v_y, v_z) per point: {p.shape[0]} points, "
                                 f"got shape {v.shape}")
        if p.shape[0] == 0:
            return
        s = self.settings
        d = self.device
        pa = wp.array(p.astype(np.float32), dtype=wp.vec3, device=d)
        va = wp.array(v.astype(np.float32), dtype=wp.vec3, device=d)
        key = step_hash(s.seed ^ 0x5A5A5A5A, self.steps)
        wp.launch(emit_given, p.shape[0], device=d,
                  inputs=[pa, va, key, self.steps, s.jet, s.spread, s.radius_min, s.radius_max, self._head,
                          self._emitted],
                  outputs=[self.x0, self.v0, self.birth, self.alive, self.ids, self.radius, self.positions])
        wp.launch(advance_head_by, 1, device=d, inputs=[p.shape[0], s.budget, self._head, self._emitted])

    def reset(self) -> None:
        for a in (self.alive, self._head, self._emitted):
            a.zero_()
        self.steps = 0

    def snapshot(self) -> dict[str, np.ndarray]:
        """The alive particles, ordered by slot: positions (K, 3), widths (K,) = 2 r, ids (K,) int64
        (host arrays, read back: what USD gets)."""
        alive = self.alive.numpy().astype(bool)
        return {"positions": self.positions.numpy()[alive], "widths": 2.0 * self.radius.numpy()[alive],
                "ids": self.ids.numpy()[alive].astype(np.int64)}

    def count(self) -> int:
        """Alive particles (reads back)."""
        return int(self.alive.numpy().sum())

    @property
    def emitted(self) -> int:
        return int(self._emitted.numpy()[0])


@functools.cache
def _still_water() -> FlatWater:
    return FlatWater()
