"""A world-space foam density field that persists, moves with the water and decays (issue 21, point 1).

Two densities on an N x N grid of cells (size L, cell dx = L / N, cell (i, j) centred at
o + (i + 1/2, j + 1/2) dx, o = centre - L / 2), in the rest coordinates (x, z) every foam consumer
samples (a surface's world rest points, as the spectral ocean's and the dynamic layer's foam maps):
sea foam f_s (breaking crests, shores, spray) and wake foam f_w (bodies, the dynamic layer), each
with its own half-life. A density is foam-covered area per cell area; it may exceed 1 where foam
gathers, the coverage written out is c = min(1, f_s + f_w).

One :meth:`FoamField.step` of dt, at the time t the wave model was updated to:

1. velocity and sources, per cell centre x from the wave sample s(x, t):
   u = U + a (v_x, v_z) (U a uniform current, a = ``wave_velocity``: 1 where the model's horizontal
   velocity is a current, the flow and flat models; 0 where it is an orbit the surface's
   displacement already carries, Gerstner and spectral waves), and

       f_s += dt [G_c max(0, J_0 - J) + G_b max(0, 2 |eta| / d - gamma)]   (wet cells)

   with J the Jacobian of the horizontal map (Tessendorf's folding measure), J_0 the crest
   threshold, eta the wave height, d = -y_bed the still-water depth over the bed (``set_bed``) and
   gamma = 0.78 the depth-limited breaking index H / d (McCowan). Dry cells (d <= 0) hold no foam
   and are walls: no flux crosses their faces, so foam gathers at the waterline.
2. advection, dimensionally split (x sweep then z sweep; the order alternates every step), each
   sweep a conservative finite-volume update

       f_i <- f_i - (F_i+1/2 - F_i-1/2),   F_i+1/2 = c f*_i+1/2,   c = u_i+1/2 dt / dx,

   u at a face the mean of its two cells, f* the upwind MUSCL face value f_up +- (1 - |c|) s_up / 2
   with the van Leer slope s = 2 ab / (a + b) (0 where a b <= 0; a, b the one-sided differences),
   TVD for |c| <= 1. Faces are computed once into an array and read by both cells, so the sum of f
   changes only by what crosses the grid's edge (outside the grid f = 0: foam leaving is lost) and
   float32 rounding. |c| > 1 (or a NaN velocity) is clamped to +-1 (0) and flagged
   (:attr:`FoamField.cfl_flags`); on a uniform current the first moment moves exactly u dt a step.
3. decay: after the last sweep f <- q f, q = 2^(-dt / T_half) per class (computed in float64,
   rounded once), so without sources or outflow each total decays by exactly q per step.

``inject_slope`` adds f += dt G max(0, |grad eta| - s_0) of a model's slope (a dynamic layer's
foam law, into the wake class). ``deposit`` adds foam areas A_k [m^2] at points, cloud-in-cell (bilinear weights summing to 1:
the total grows by exactly sum A_k / dx^2 cells' worth, to rounding); spray re-entry and hull
waterlines use it. ``recenter`` follows a camera in whole cells (new cells empty).
"""

import dataclasses
import functools

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError, check_finite, check_int, check_positive, check_range, resolve_device
from ..cpu_threads import launch
from ..waves.base import wave_jacobian

wp.set_module_options(KERNEL_OPTIONS)

BREAKING_INDEX = 0.78
"""gamma: waves break where their height H exceeds gamma d (McCowan's depth-limited breaking)."""

CFL_CLAMPED = wp.constant(1)
CFL_NAN = wp.constant(2)


@dataclasses.dataclass(frozen=True)
class FoamSettings:
    """Parameters of a :class:`FoamField` (USD: ``warpwater:foamfield_*``, docs/usd-schema.md).

    size [m] > 0 and resolution N in [4, 8192] cells per side; crest_threshold J_0 (Jacobian below
    which crests break); crest_rate G_c [1/s] >= 0; shore_rate G_b [1/s] >= 0; sea_half_life and
    wake_half_life T [s] > 0; current U [m/s] (2 finite numbers); wave_velocity a in [0, 1]."""

    size: float = 256.0
    resolution: int = 512
    crest_threshold: float = 0.4
    crest_rate: float = 4.0
    shore_rate: float = 2.0
    sea_half_life: float = 3.0
    wake_half_life: float = 10.0
    current: tuple = (0.0, 0.0)
    wave_velocity: float = 0.0

    def __post_init__(self):
        f = object.__setattr__
        f(self, "size", float(check_positive("foam size", self.size)))
        f(self, "resolution", check_int("foam resolution", self.resolution, 4, 8192))
        f(self, "crest_threshold", float(check_range("foam crest_threshold", self.crest_threshold, -10.0, 10.0)))
        f(self, "crest_rate", float(check_positive("foam crest_rate", self.crest_rate, allow_zero=True)))
        f(self, "shore_rate", float(check_positive("foam shore_rate", self.shore_rate, allow_zero=True)))
        f(self, "sea_half_life", float(check_positive("foam sea_half_life", self.sea_half_life)))
        f(self, "wake_half_life", float(check_positive("foam wake_half_life", self.wake_half_life)))
        cur = check_finite("foam current", self.current)
        if cur.shape != (2,):
            raise WarpwaterError(f"foam current must be (u_x, u_z) [m/s], got shape {cur.shape}")
        f(self, "current", (float(cur[0]), float(cur[1])))
        f(self, "wave_velocity", float(check_range("foam wave_velocity", self.wave_velocity, 0.0, 1.0)))


def decay_factor(dt: float, half_life: float) -> float:
    """q = 2^(-dt / T_half), in float64 rounded once to float32."""
    return float(np.float32(2.0 ** (-float(dt) / float(half_life))))


# --------------------------------------------------------------------------------------------
# kernels


@wp.func
def van_leer(a: float, b: float) -> float:
    """Limited slope 2 a b / (a + b) where a b > 0, else 0."""
    p = a * b
    if p > 0.0:
        return 2.0 * p / (a + b)
    return 0.0


@wp.func
def face_value(fm: float, f0: float, f1: float, f2: float, c: float) -> float:
    """Upwind MUSCL value at the face between cells 0 and 1 for Courant number c (module docstring)."""
    if c >= 0.0:
        return f0 + 0.5 * (1.0 - c) * van_leer(f0 - fm, f1 - f0)
    return f1 - 0.5 * (1.0 + c) * van_leer(f1 - f0, f2 - f1)


@wp.func
def cell_at(f: wp.array2d(dtype=float), i: int, j: int, axis: int, k: int) -> float:
    """f at index k along ``axis`` in row (i, j); 0 outside the grid."""
    n = f.shape[0]
    if k < 0 or k >= n:
        return 0.0
    if axis == 0:
        return f[k, j]
    return f[i, k]


@wp.kernel
def uniform_velocity(current: wp.vec2, vel: wp.array2d(dtype=wp.vec2), band_start: int):
    i, j = wp.tid()
    i += band_start
    vel[i, j] = current


@wp.kernel
def face_fluxes(sea: wp.array2d(dtype=float), wake: wp.array2d(dtype=float), vel: wp.array2d(dtype=wp.vec2),
                wet: wp.array2d(dtype=float), axis: int, dt_dx: float, flux: wp.array2d(dtype=wp.vec2),
                flags: wp.array(dtype=int), band_start: int):
    """Flux (sea, wake) through face k = 0..N along ``axis`` of row m (face k lies between cells
    k - 1 and k); thread (k, m)."""
    k, m = wp.tid()
    k += band_start
    n = sea.shape[0]
    # row coordinates: along axis 0 the row is j = m; along axis 1 it is i = m
    i = m
    j = m
    lo = k - 1
    hi = k
    ulo = float(0.0)
    uhi = float(0.0)
    wlo = float(1.0)
    whi = float(1.0)
    cnt = int(0)
    if lo >= 0:
        if axis == 0:
            ulo = vel[lo, j][0]
            wlo = wet[lo, j]
        else:
            ulo = vel[i, lo][1]
            wlo = wet[i, lo]
        cnt += 1
    if hi < n:
        if axis == 0:
            uhi = vel[hi, j][0]
            whi = wet[hi, j]
        else:
            uhi = vel[i, hi][1]
            whi = wet[i, hi]
        cnt += 1
    u = (ulo + uhi) / float(cnt)
    c = u * dt_dx
    if not wp.isfinite(c):
        flags[0] = CFL_NAN
        c = 0.0
    elif c > 1.0:
        flags[0] = CFL_CLAMPED
        c = 1.0
    elif c < -1.0:
        flags[0] = CFL_CLAMPED
        c = -1.0
    if wlo == 0.0 or whi == 0.0:
        c = 0.0
    fs = face_value(cell_at(sea, i, j, axis, lo - 1), cell_at(sea, i, j, axis, lo), cell_at(sea, i, j, axis, hi),
                    cell_at(sea, i, j, axis, hi + 1), c)
    fw = face_value(cell_at(wake, i, j, axis, lo - 1), cell_at(wake, i, j, axis, lo), cell_at(wake, i, j, axis, hi),
                    cell_at(wake, i, j, axis, hi + 1), c)
    flux[k, m] = wp.vec2(c * fs, c * fw)


@wp.kernel
def apply_fluxes(sea: wp.array2d(dtype=float), wake: wp.array2d(dtype=float), flux: wp.array2d(dtype=wp.vec2),
                 axis: int, q_sea: float, q_wake: float, out_sea: wp.array2d(dtype=float),
                 out_wake: wp.array2d(dtype=float), band_start: int):
    """f <- q (f - (F_k+1 - F_k)) along ``axis`` (q = 1 on a sweep without decay)."""
    i, j = wp.tid()
    i += band_start
    k = i
    m = j
    if axis == 1:
        k = j
        m = i
    d = flux[k + 1, m] - flux[k, m]
    out_sea[i, j] = q_sea * (sea[i, j] - d[0])
    out_wake[i, j] = q_wake * (wake[i, j] - d[1])


@functools.cache
def sources_kernel(params_type, sample_func):
    """Kernel: per cell the advection velocity and the sea-foam sources of step 1 (module docstring)."""

    def foam_sources(params: params_type, origin: wp.vec2, cell: float, t: float, current: wp.vec2,
                     wave_velocity: float, threshold: float, crest: float, shore: float, gamma: float,
                     bed: wp.array2d(dtype=float), has_bed: int, sea: wp.array2d(dtype=float),
                     wake: wp.array2d(dtype=float), vel: wp.array2d(dtype=wp.vec2), wet: wp.array2d(dtype=float),
                     band_start: int):
        i, j = wp.tid()
        i += band_start
        x = origin + wp.vec2((float(i) + 0.5) * cell, (float(j) + 0.5) * cell)
        s = sample_func(params, x, t)
        u = current + wave_velocity * wp.vec2(s.velocity[0], s.velocity[2])
        add = crest * wp.max(threshold - wave_jacobian(s), 0.0)
        w = float(1.0)
        if has_bed != 0:
            d = -bed[i, j]
            if d <= 0.0:
                w = 0.0
            else:
                add += shore * wp.max(2.0 * wp.abs(s.displacement[1]) / d - gamma, 0.0)
        if w == 0.0:
            sea[i, j] = 0.0
            wake[i, j] = 0.0
            u = wp.vec2(0.0, 0.0)
        elif add > 0.0 and wp.isfinite(add):
            sea[i, j] = sea[i, j] + add
        vel[i, j] = u
        wet[i, j] = w

    return wp.kernel(foam_sources, module="unique", module_options=KERNEL_OPTIONS)


@functools.cache
def slope_kernel(params_type, sample_func):
    """Kernel: f += dt G max(0, |grad eta| - s_0) per cell (|grad eta| = |(dd_y/dx, dd_y/dz)| of the
    sample: a dynamic layer's own foam injection law, waves/dynamic/foam.py), on wet cells."""

    def foam_slope(params: params_type, origin: wp.vec2, cell: float, t: float, threshold: float, inject: float,
                   wet: wp.array2d(dtype=float), f: wp.array2d(dtype=float), band_start: int):
        i, j = wp.tid()
        i += band_start
        s = sample_func(params, origin + wp.vec2((float(i) + 0.5) * cell, (float(j) + 0.5) * cell), t)
        g = wp.sqrt(s.ddx[1] * s.ddx[1] + s.ddz[1] * s.ddz[1])
        add = inject * wp.max(g - threshold, 0.0)
        if add > 0.0 and wp.isfinite(add) and wet[i, j] != 0.0:
            f[i, j] = f[i, j] + add

    return wp.kernel(foam_slope, module="unique", module_options=KERNEL_OPTIONS)


@wp.func
def add_cic(f: wp.array2d(dtype=float), u: float, v: float, amount: float):
    """f += ``amount`` spread bilinearly over the four cells around the grid point (u, v) (cell
    units, cell centres at integers; atomic adds; weights falling outside the grid are lost; a
    non-finite point adds nothing): cloud-in-cell, whose weights sum to 1."""
    if not wp.isfinite(u * v):
        return
    n = f.shape[0]
    i0 = int(wp.floor(u))
    j0 = int(wp.floor(v))
    wu = u - float(i0)
    wv = v - float(j0)
    for di in range(2):
        for dj in range(2):
            ii = i0 + di
            jj = j0 + dj
            if ii >= 0 and ii < n and jj >= 0 and jj < n:
                w = 1.0 - wu
                if di == 1:
                    w = wu
                if dj == 1:
                    w *= wv
                else:
                    w *= 1.0 - wv
                wp.atomic_add(f, ii, jj, amount * w)


@wp.kernel
def deposit_cic(f: wp.array2d(dtype=float), origin: wp.vec2, inv_cell: float, xz: wp.array(dtype=wp.vec2),
                area: wp.array(dtype=float), inv_cell_area: float):
    """f += A_k / dx^2 spread bilinearly over the four cells around x_k (:func:`add_cic`). A_k = 0
    or a NaN point adds nothing."""
    t = wp.tid()
    a = area[t] * inv_cell_area
    if a == 0.0:
        return
    add_cic(f, (xz[t][0] - origin[0]) * inv_cell - 0.5, (xz[t][1] - origin[1]) * inv_cell - 0.5, a)


@wp.kernel
def sample_coverage(sea: wp.array2d(dtype=float), wake: wp.array2d(dtype=float), origin: wp.vec2, inv_cell: float,
                    xz: wp.array(dtype=wp.vec2), out: wp.array(dtype=float)):
    """c = min(1, f_s + f_w), bilinear between cell centres (edge cells held out to the grid's
    edge), 0 outside the grid (NaN too)."""
    t = wp.tid()
    n = sea.shape[0]
    u = (xz[t][0] - origin[0]) * inv_cell
    v = (xz[t][1] - origin[1]) * inv_cell
    c = float(0.0)
    fn = float(n)
    if u >= 0.0 and u <= fn and v >= 0.0 and v <= fn:
        u = wp.clamp(u - 0.5, 0.0, fn - 1.0)
        v = wp.clamp(v - 0.5, 0.0, fn - 1.0)
        i0 = wp.min(int(wp.floor(u)), n - 2)
        j0 = wp.min(int(wp.floor(v)), n - 2)
        wu = u - float(i0)
        wv = v - float(j0)
        f00 = sea[i0, j0] + wake[i0, j0]
        f10 = sea[i0 + 1, j0] + wake[i0 + 1, j0]
        f01 = sea[i0, j0 + 1] + wake[i0, j0 + 1]
        f11 = sea[i0 + 1, j0 + 1] + wake[i0 + 1, j0 + 1]
        a = f00 * (1.0 - wu) + f10 * wu
        b = f01 * (1.0 - wu) + f11 * wu
        c = wp.clamp(a * (1.0 - wv) + b * wv, 0.0, 1.0)
    out[t] = c


@wp.kernel
def shift_cells(src: wp.array2d(dtype=float), di: int, dj: int, out: wp.array2d(dtype=float)):
    """out[i, j] = src[i + di, j + dj] (0 outside)."""
    i, j = wp.tid()
    n = src.shape[0]
    a = i + di
    b = j + dj
    v = float(0.0)
    if a >= 0 and a < n and b >= 0 and b < n:
        v = src[a, b]
    out[i, j] = v


# --------------------------------------------------------------------------------------------


class FoamField:
    """Sea and wake foam densities on a grid following ``center`` (module docstring)."""

    def __init__(self, settings: FoamSettings | None = None, center=(0.0, 0.0), device=None, **kwargs):
        if settings is None:
            settings = FoamSettings(**kwargs)
        elif kwargs:
            settings = dataclasses.replace(settings, **kwargs)
        self.settings = settings
        self.device = resolve_device(device)
        c = check_finite("foam center", center)
        if c.shape != (2,):
            raise WarpwaterError(f"foam center must be (x, z) [m], got shape {c.shape}")
        n = settings.resolution
        self.cell = settings.size / n
        self.origin = (float(c[0]) - settings.size / 2, float(c[1]) - settings.size / 2)
        d = self.device
        self.sea = wp.zeros((n, n), dtype=float, device=d)
        self.wake = wp.zeros((n, n), dtype=float, device=d)
        self._tmp_sea = wp.zeros((n, n), dtype=float, device=d)
        self._tmp_wake = wp.zeros((n, n), dtype=float, device=d)
        self.velocity = wp.zeros((n, n), dtype=wp.vec2, device=d)
        self.wet = wp.full((n, n), 1.0, dtype=float, device=d)
        self._flux = wp.zeros((n + 1, n), dtype=wp.vec2, device=d)
        self.bed = wp.zeros((1, 1), dtype=float, device=d)
        self._has_bed = 0
        self.cfl_flags = wp.zeros(1, dtype=int, device=d)
        """0, or CFL_CLAMPED / CFL_NAN after a step whose Courant number was clamped / NaN."""
        self.steps = 0

    # -- inputs --------------------------------------------------------------------------------
    def set_bed(self, bed_y) -> None:
        """Bed height y_bed [m] (world y, still water at 0) per cell, shape (N, N): a host array
        (checked, copied) or a float wp.array on the field's device (used as it is, e.g. from
        ``foam.bed.SceneryBed.cells``); None: deep water."""
        if bed_y is None:
            self.bed = wp.zeros((1, 1), dtype=float, device=self.device)
            self._has_bed = 0
            self.wet.fill_(1.0)
            return
        n = self.settings.resolution
        if isinstance(bed_y, wp.array):
            if bed_y.shape != (n, n) or bed_y.dtype != wp.float32 or bed_y.device != self.device:
                raise WarpwaterError(f"foam bed must be a ({n}, {n}) float32 array on {self.device}, got "
                                     f"{bed_y.shape} {bed_y.dtype} on {bed_y.device}")
            self.bed = bed_y
            self._has_bed = 1
            return
        arr = check_finite("foam bed", bed_y)
        if arr.shape != (n, n):
            raise WarpwaterError(f"foam bed must have one height per cell, shape ({n}, {n}); got {arr.shape}")
        self.bed = wp.array(arr.astype(np.float32), dtype=float, device=self.device)
        self._has_bed = 1

    def cell_centers(self) -> np.ndarray:
        """(N, N, 2) world (x, z) of the cell centres [m] (float64)."""
        n = self.settings.resolution
        k = (np.arange(n) + 0.5) * self.cell
        x = self.origin[0] + k
        z = self.origin[1] + k
        return np.stack(np.meshgrid(x, z, indexing="ij"), axis=-1)

    # -- stepping ------------------------------------------------------------------------------
    def step(self, dt: float, model=None, t: float = 0.0) -> None:
        """Sources (from ``model`` sampled at time ``t``, already ``update``d; None: the current
        U alone, no sources), advection and decay over ``dt`` [s] > 0 (module docstring)."""
        dt = float(check_positive("foam dt", dt))
        s = self.settings
        n = s.resolution
        d = self.device
        if model is None:
            launch(uniform_velocity, (n, n), inputs=[wp.vec2(*s.current)], outputs=[self.velocity], device=d)
        else:
            kernel = sources_kernel(model.Params, model.sample)
            tau = model.kernel_time(t, d)
            launch(kernel, (n, n), device=d,
                   inputs=[model.params(d), wp.vec2(*self.origin), self.cell, tau, wp.vec2(*s.current),
                           s.wave_velocity, s.crest_threshold, s.crest_rate * dt, s.shore_rate * dt, BREAKING_INDEX,
                           self.bed, self._has_bed],
                   outputs=[self.sea, self.wake, self.velocity, self.wet])
        self.advect(dt)

    def advect(self, dt: float) -> None:
        """Advection by :attr:`velocity` (both sweeps) and decay over ``dt`` (steps 2 and 3)."""
        s = self.settings
        q_sea, q_wake = decay_factor(dt, s.sea_half_life), decay_factor(dt, s.wake_half_life)
        axes = (0, 1) if self.steps % 2 == 0 else (1, 0)
        for k, axis in enumerate(axes):
            last = k == 1
            self._sweep(axis, dt, q_sea if last else 1.0, q_wake if last else 1.0)
        self.steps += 1

    def _sweep(self, axis: int, dt: float, q_sea: float, q_wake: float) -> None:
        n = self.settings.resolution
        d = self.device
        launch(face_fluxes, (n + 1, n), device=d,
               inputs=[self.sea, self.wake, self.velocity, self.wet, axis, dt / self.cell],
               outputs=[self._flux, self.cfl_flags])
        launch(apply_fluxes, (n, n), device=d, inputs=[self.sea, self.wake, self._flux, axis, q_sea, q_wake],
               outputs=[self._tmp_sea, self._tmp_wake])
        self.sea, self._tmp_sea = self._tmp_sea, self.sea
        self.wake, self._tmp_wake = self._tmp_wake, self.wake

    def inject_slope(self, model, t: float, dt: float, threshold: float = 0.2, gain: float = 5.0,
                     target: str = "wake") -> None:
        """f += dt G max(0, |grad eta| - s_0) from ``model`` sampled at time ``t`` (a dynamic layer:
        the wakes and rings it carries become persistent, advected foam of class ``target``)."""
        if target not in ("sea", "wake"):
            raise WarpwaterError(f"foam inject_slope target must be 'sea' or 'wake', got {target!r}")
        dt = float(check_positive("foam dt", dt))
        threshold = float(check_positive("foam slope threshold", threshold, allow_zero=True))
        gain = float(check_positive("foam slope gain", gain, allow_zero=True))
        n = self.settings.resolution
        d = self.device
        launch(slope_kernel(model.Params, model.sample), (n, n), device=d,
               inputs=[model.params(d), wp.vec2(*self.origin), self.cell, model.kernel_time(t, d), threshold,
                       gain * dt, self.wet], outputs=[self.sea if target == "sea" else self.wake])

    def deposit(self, xz: wp.array, area: wp.array, target: str = "sea") -> None:
        """Add foam areas A_k [m^2] >= 0 at world points x_k (device arrays vec2 / float on the
        field's device, used as they are), cloud-in-cell, to the ``target`` class ("sea" or "wake")."""
        if target not in ("sea", "wake"):
            raise WarpwaterError(f"foam deposit target must be 'sea' or 'wake', got {target!r}")
        if xz.shape[0] != area.shape[0]:
            raise WarpwaterError(f"foam deposit: xz and area must have one entry per point, got {xz.shape[0]} "
                                 f"and {area.shape[0]}")
        if xz.shape[0] == 0:
            return
        f = self.sea if target == "sea" else self.wake
        wp.launch(deposit_cic, xz.shape[0], device=self.device,
                  inputs=[f, wp.vec2(*self.origin), 1.0 / self.cell, xz, area, 1.0 / self.cell**2])

    def add(self, points_xz, areas, target: str = "sea") -> None:
        """``deposit`` from host arrays: points (K, 2) [m] and areas (K,) [m^2] >= 0, checked."""
        pts = check_finite("foam points", points_xz).reshape(-1, 2)
        a = check_positive("foam area", areas, allow_zero=True).reshape(-1)
        if a.size == 1 and pts.shape[0] > 1:
            a = np.full(pts.shape[0], float(a[0]))
        d = self.device
        self.deposit(wp.array(pts.astype(np.float32), dtype=wp.vec2, device=d),
                     wp.array(a.astype(np.float32), dtype=float, device=d), target)

    def recenter(self, center) -> None:
        """Move the grid by whole cells so that it is centred nearest ``center`` (x, z) [m]."""
        c = check_finite("foam center", center)
        s = self.settings
        di = int(round((float(c[0]) - s.size / 2 - self.origin[0]) / self.cell))
        dj = int(round((float(c[1]) - s.size / 2 - self.origin[1]) / self.cell))
        if di == 0 and dj == 0:
            return
        n = s.resolution
        for name, tmp in (("sea", "_tmp_sea"), ("wake", "_tmp_wake")):
            wp.launch(shift_cells, (n, n), device=self.device, inputs=[getattr(self, name), di, dj],
                      outputs=[getattr(self, tmp)])
            a, b = getattr(self, name), getattr(self, tmp)
            setattr(self, name, b)
            setattr(self, tmp, a)
        self.origin = (self.origin[0] + di * self.cell, self.origin[1] + dj * self.cell)

    def reset(self) -> None:
        self.sea.zero_()
        self.wake.zero_()
        self.cfl_flags.zero_()
        self.steps = 0

    # -- outputs -------------------------------------------------------------------------------
    def sample(self, rest_xz, out=None) -> wp.array:
        """Coverage c = min(1, f_s + f_w) at world rest points (x, z) [m] (device array)."""
        d = self.device
        if not isinstance(rest_xz, wp.array):
            rest_xz = wp.array(np.asarray(check_finite("rest_xz", rest_xz), dtype=np.float32).reshape(-1, 2),
                               dtype=wp.vec2, device=d)
        if out is None:
            out = wp.empty(rest_xz.shape[0], dtype=float, device=d)
        wp.launch(sample_coverage, rest_xz.shape[0], device=d,
                  inputs=[self.sea, self.wake, wp.vec2(*self.origin), 1.0 / self.cell, rest_xz], outputs=[out])
        return out

    def total(self, which: str = "all") -> float:
        """sum f dx^2 [m^2] of "sea", "wake" or "all" (float64 sum of the float32 cells; reads back)."""
        parts = {"sea": (self.sea,), "wake": (self.wake,), "all": (self.sea, self.wake)}[which]
        return float(sum(p.numpy().astype(np.float64).sum() for p in parts)) * self.cell**2

    def check_cfl(self) -> None:
        """Raise if a step since the last check had a NaN velocity; return the flag otherwise
        (a clamped Courant number is reported, not raised: the foam stays bounded)."""
        flag = int(self.cfl_flags.numpy()[0])
        self.cfl_flags.zero_()
        if flag == CFL_NAN:
            raise WarpwaterError("foam velocity is NaN somewhere on the foam grid (the wave model's velocity or "
                                 "foam current); foam cannot be advected")
        return flag
