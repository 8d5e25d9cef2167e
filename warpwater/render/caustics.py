"""Ray-traced caustics (survey II.E): sun rays refracted through the current water surface,
their floor hits splatted into a caustics map with atomic adds and blended over frames.

**Emission**: sun rays start on a horizontal rectangle at height ``emit_height``: the map's
region grown by ``margin`` on every side and shifted up-sun so that rays refracted by flat
water land on it, one per cell of an n_x x n_z grid at a jittered position (a per-frame hash,
so blended frames cover the cell), travelling along -l; ``rays`` per side of the map sets the
density (n_x = ceil(rays (s_x + 2 margin) / s_x)). A ray stands for the flux
phi = E_sun l_y A_emit / (n_x n_z) (the beam's cross section through its share of the
horizontal emission area A_emit) [W]. The margin catches the rays that waves bend into the map
from outside the flat-water footprint: a facet tilted by alpha turns the refracted ray by
alpha (1 - cos_i / (n cos_t)), which lands it h (that) / cos_t^2 away at depth h; the default
margin is that offset for alpha = 0.5 rad (steep waves) at ``floor_depth``. Without it the
map's border cells lose up to a few % of their flux against a path-traced floor (measured: 3 %
of the mean, tests/render/test_caustics_reference.py).

**Transport**: at its water hit (interpolated vertex normal n) the ray keeps
phi (1 - F(cos_i)) (exact dielectric Fresnel, n_air = 1, n_water = ior), is refracted by Snell's
law and, after s metres to the first opaque hit, phi (1 - F) exp(-sigma_a s) (Beer-Lambert per
channel) is added into the map cell (x, z) of that hit (``wp.atomic_add`` on CUDA; on the CPU the
rays run in bands (:mod:`~warpwater.render.bands`), each writing its flux to its own slot, and
one thread adds them in ray order: the one-thread sums bit for bit). Radiance scaling by
(n_t / n_i)^2 does not apply to flux. Rays that miss the water, or whose opaque hit lies outside
the map, deposit nothing; :attr:`CausticsMap.flux_in` sums the transmitted flux of every ray
that reached the floor, inside the map or not (the conservation check).

**Map**: irradiance E(cell) = sum phi / cell area [W/m^2] on a horizontal receiver; frames blend
as E <- (1 - a) E + a E_frame (``blend`` a; 1 = no history).

**Shading** (:meth:`CausticsMap.apply`): at a water pixel whose refracted primary ray meets an
opaque point P under the water, the floor's direct sun irradiance of the ray tracer (flat
interface, :func:`~warpwater.render.shading.sun_irradiance_at`) is swapped for the map's:
out = color + mask (1 - F) (1 / ior)^2 exp(-sigma_a s) albedo / pi (E_map(P) - E_flat(P)).
Valid for horizontal receivers (floors); other surfaces keep the flat-interface sun.
"""

import math

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError, check_finite, check_int, check_range, resolve_device
from ..waves.base import anchored_phase, split_time
from . import bands
from .camera import Camera
from .optics import beer_lambert, fresnel_dielectric, hash01, refract
from .scene_args import RenderOptions, SceneArgs
from .shading import sun_irradiance_at, surface_albedo
from .tracing import (
    offset_origin,
    refracted_view_hit,
    trace_scene,
    trace_water,
    water_geometric_normal,
    water_normal_at,
)

wp.set_module_options(KERNEL_OPTIONS)


MARGIN_TILT = 0.5
"""Facet tilt [rad] the default emission margin covers (module docstring)."""


@wp.struct
class CausticsArgs:
    origin: wp.vec2
    """(x, z) of the map's min corner [m]."""
    size: wp.vec2
    """Extent in x and z [m]."""
    res: int
    emit_origin: wp.vec2
    emit_size: wp.vec2
    """Extent of the emission rectangle in x and z [m]."""
    emit_height: float
    ray_flux: wp.vec3
    seed: int


@wp.kernel
def splat_caustics(scene: SceneArgs, opts: RenderOptions, args: CausticsArgs, n_rays: wp.vec2i, per_ray: int,
                   flux_map: wp.array2d(dtype=wp.vec3), flux_in: wp.array(dtype=wp.vec3),
                   ray_phi: wp.array2d(dtype=wp.vec3), ray_cell: wp.array2d(dtype=int), band_start: int):
    """Trace one sun ray per emission cell (module docstring) and splat its flux: ``per_ray`` 0
    adds it atomically; 1 writes it to ``ray_phi`` and its map cell (row res + column; -1 off the
    map, -2 no flux) to ``ray_cell`` for :func:`add_ray_flux`. Rows of rays from ``band_start``."""
    a, b = wp.tid()
    a += band_start
    if per_ray != 0:
        ray_cell[a, b] = -2
    l = scene.sun_direction
    ja = hash01(a, b, 2 * args.seed)
    jb = hash01(b, a, 2 * args.seed + 1)
    x = args.emit_origin[0] + (float(b) + ja) / float(n_rays[0]) * args.emit_size[0]
    z = args.emit_origin[1] + (float(a) + jb) / float(n_rays[1]) * args.emit_size[1]
    o = wp.vec3(x, args.emit_height, z)
    d = -l
    hw = trace_water(scene, o, d, opts.max_distance)
    if hw.mesh < 0:
        return
    p = o + d * hw.t
    ng = water_geometric_normal(scene, hw)
    n = water_normal_at(scene, hw.face, hw.u, hw.v, ng)
    if wp.dot(n, d) >= 0.0:
        return
    cos_i = -wp.dot(n, d)
    f = fresnel_dielectric(cos_i, 1.0, scene.water_ior)
    t, ok = refract(d, n, 1.0 / scene.water_ior)
    if not ok:
        return
    if wp.dot(t, ng) >= 0.0:  # shading normal vs facet: keep the ray going into the water
        return
    q = offset_origin(p, -ng, opts.ray_epsilon)
    hs = trace_scene(scene, q, t, opts.max_distance)
    if hs.mesh < 0:
        return
    phi = wp.cw_mul(args.ray_flux * (1.0 - f), beer_lambert(scene.water_absorption, hs.t))
    hit = q + t * hs.t
    u = (hit[0] - args.origin[0]) / args.size[0]
    v = (hit[2] - args.origin[1]) / args.size[1]
    cell = int(-1)
    if u >= 0.0 and v >= 0.0 and u < 1.0 and v < 1.0:
        ci = wp.min(int(v * float(args.res)), args.res - 1)
        cell = ci * args.res + wp.min(int(u * float(args.res)), args.res - 1)
    if per_ray != 0:
        ray_phi[a, b] = phi
        ray_cell[a, b] = cell
        return
    wp.atomic_add(flux_in, 0, phi)
    if cell >= 0:
        wp.atomic_add(flux_map, cell // args.res, cell % args.res, phi)


@wp.kernel
def add_ray_flux(ray_phi: wp.array2d(dtype=wp.vec3), ray_cell: wp.array2d(dtype=int), res: int,
                 flux_map: wp.array2d(dtype=wp.vec3), flux_in: wp.array(dtype=wp.vec3)):
    """One thread: every ray's flux added in launch order (row by row), the sums of the atomic
    splat on one CPU thread bit for bit (the CPU path: the rays themselves run in bands)."""
    for a in range(ray_phi.shape[0]):
        for b in range(ray_phi.shape[1]):
            c = ray_cell[a, b]
            if c >= -1:
                flux_in[0] = flux_in[0] + ray_phi[a, b]
            if c >= 0:
                flux_map[c // res, c % res] = flux_map[c // res, c % res] + ray_phi[a, b]


@wp.kernel
def blend_map(flux_map: wp.array2d(dtype=wp.vec3), cell_area: float, a: float, irr: wp.array2d(dtype=wp.vec3),
              band_start: int):
    """E <- (1 - a) E + a phi / A_cell (rows from ``band_start``, :mod:`~warpwater.render.bands`)."""
    i, j = wp.tid()
    i += band_start
    irr[i, j] = (1.0 - a) * irr[i, j] + (a / cell_area) * flux_map[i, j]


@wp.func
def sample_map(irr: wp.array2d(dtype=wp.vec3), args: CausticsArgs, p: wp.vec3) -> wp.vec3:
    u = (p[0] - args.origin[0]) / args.size[0] * float(args.res) - 0.5
    v = (p[2] - args.origin[1]) / args.size[1] * float(args.res) - 0.5
    x = wp.clamp(u, 0.0, float(args.res - 1))
    y = wp.clamp(v, 0.0, float(args.res - 1))
    c0 = int(wp.floor(x))
    r0 = int(wp.floor(y))
    c1 = wp.min(c0 + 1, args.res - 1)
    r1 = wp.min(r0 + 1, args.res - 1)
    fx = x - float(c0)
    fy = y - float(r0)
    top = (1.0 - fx) * irr[r0, c0] + fx * irr[r0, c1]
    bot = (1.0 - fx) * irr[r1, c0] + fx * irr[r1, c1]
    return (1.0 - fy) * top + fy * bot


@wp.kernel
def caustics_shade(cam: Camera, scene: SceneArgs, opts: RenderOptions, args: CausticsArgs,
                   irr: wp.array2d(dtype=wp.vec3), color: wp.array2d(dtype=wp.vec3),
                   position: wp.array2d(dtype=wp.vec3), normal: wp.array2d(dtype=wp.vec3),
                   mask: wp.array2d(dtype=wp.int32), fresnel: wp.array2d(dtype=float),
                   dummy: wp.array(dtype=int), out: wp.array2d(dtype=wp.vec3), band_start: int):
    """Swap the flat-interface sun on the refracted floor point for the map (module docstring;
    rows from ``band_start``)."""
    i, j = wp.tid()
    i += band_start
    c = color[i, j]
    out[i, j] = c
    if mask[i, j] == 0:
        return
    status, o, t, hs = refracted_view_hit(scene, opts, cam.position, position[i, j], normal[i, j])
    if status < 2:
        return
    hp = o + t * hs.t
    u = (hp[0] - args.origin[0]) / args.size[0]
    w = (hp[2] - args.origin[1]) / args.size[1]
    if u < 0.0 or w < 0.0 or u >= 1.0 or w >= 1.0:
        return
    fn = hs.normal
    if wp.dot(fn, t) > 0.0:
        fn = -fn
    if fn[1] < 0.99:  # horizontal receivers only
        return
    up = wp.vec3(0.0, 1.0, 0.0)
    hw = trace_water(scene, offset_origin(hp, up, opts.ray_epsilon), up, opts.max_distance)
    if hw.mesh < 0:
        return
    e_flat = sun_irradiance_at(scene, opts, hp, fn, 1, hw.t)
    e_map = sample_map(irr, args, hp)
    albedo = surface_albedo(scene, hs.mesh, hs.face, hs.u, hs.v)
    k = (1.0 - fresnel[i, j]) / (scene.water_ior * scene.water_ior)
    delta = wp.cw_mul(albedo, e_map - e_flat) / wp.pi
    out[i, j] = c + k * wp.cw_mul(beer_lambert(scene.water_absorption, hs.t), delta)


class CausticsMap:
    """Ray-traced caustics map over the floor rectangle ``origin`` .. ``origin + size`` (x, z).

    Args:
        origin: (x_min, z_min) [m].
        size: (x extent, z extent) [m].
        resolution: map cells per side.
        rays: sun rays per side of the map (about rays^2 (1 + 2 margin / size)^2 per frame).
        floor_depth: depth below the water (y = 0 plane) used to shift the emission up-sun [m].
        blend: frame blending weight a in (0, 1].
        emit_height: height of the emission plane [m] (above the highest wave).
        margin: growth of the emission rectangle on each side [m] (module docstring); None:
            the offset of a ray refracted by a facet tilted 0.5 rad at ``floor_depth``.
    """

    def __init__(self, origin=(-5.0, -5.0), size=(10.0, 10.0), resolution: int = 128, rays: int = 512,
                 floor_depth: float = 1.0, blend: float = 0.25, emit_height: float = 2.0, margin: float | None = None,
                 device=None):
        self.device = resolve_device(device)
        o = check_finite("origin", origin).reshape(-1)
        s = check_finite("size", size).reshape(-1)
        if o.shape != (2,) or s.shape != (2,) or np.any(s <= 0):
            raise WarpwaterError(f"origin and size must be (x, z) pairs with size > 0, got {o.tolist()}, {s.tolist()}")
        self.origin, self.size = o, s
        self.resolution = check_int("caustics resolution", resolution, 1, 8192)
        self.rays = check_int("caustics rays", rays, 1, 1 << 14)
        self.floor_depth = float(check_range("floor_depth", floor_depth, 0.0, 1.0e4))
        self.blend = float(check_range("blend", blend, 0.0, 1.0, lo_open=True))
        self.emit_height = float(check_finite("emit_height", emit_height))
        self.margin = None if margin is None else float(check_range("margin", margin, 0.0, 1.0e4))
        r = self.resolution
        self.irradiance = wp.zeros((r, r), dtype=wp.vec3, device=self.device)
        """(R, R) vec3 irradiance [W/m^2]; row = z cell, column = x cell."""
        self._flux = wp.zeros((r, r), dtype=wp.vec3, device=self.device)
        self._flux_in = wp.zeros(1, dtype=wp.vec3, device=self.device)
        self._dummy = wp.zeros(1, dtype=int, device=self.device)
        self._ray_phi = self._ray_cell = None  # per-ray flux and cell (the CPU path), on first use
        self.frame = 0
        self.emit_area: float | None = None
        """Area of the last frame's emission rectangle [m^2] (the map's grown by the margin)."""

    def _args(self, scene, ior: float) -> tuple[CausticsArgs, float, tuple[int, int]]:
        l = np.asarray(scene.sun.direction, np.float64)
        if l[1] <= 1e-6:
            raise WarpwaterError(f"caustics need the sun above the horizon, got direction {l.tolist()}")
        eta = 1.0 / ior
        sin_t = eta * np.sqrt(max(0.0, 1.0 - l[1] ** 2))
        cos_t = np.sqrt(1.0 - sin_t ** 2)
        horiz = l[[0, 2]] / max(np.linalg.norm(l[[0, 2]]), 1e-12) if np.linalg.norm(l[[0, 2]]) > 1e-9 else np.zeros(2)
        # a ray through the water surface point x lands at x - horiz tan(t) depth: emit up-sun
        surface_shift = horiz * (sin_t / cos_t) * self.floor_depth
        air_shift = l[[0, 2]] / l[1] * self.emit_height
        margin = self.margin
        if margin is None:  # turn of a ray refracted by a facet tilted 0.5 rad, landed at floor_depth
            margin = self.floor_depth * MARGIN_TILT * abs(1.0 - l[1] / (ior * cos_t)) / cos_t ** 2
        n = tuple(int(math.ceil(self.rays * (s + 2.0 * margin) / s - 1e-9)) for s in self.size)
        emit_size = np.array(n) * self.size / self.rays  # cells of size / rays, as on the map
        a = CausticsArgs()
        a.origin = wp.vec2(*map(float, self.origin))
        a.size = wp.vec2(*map(float, self.size))
        a.res = self.resolution
        eo = self.origin - 0.5 * (emit_size - self.size) + surface_shift + air_shift
        a.emit_origin = wp.vec2(float(eo[0]), float(eo[1]))
        a.emit_size = wp.vec2(float(emit_size[0]), float(emit_size[1]))
        a.emit_height = self.emit_height
        self.emit_area = float(emit_size[0] * emit_size[1])
        a.ray_flux = wp.vec3(*(float(e) * float(l[1]) * self.emit_area / (n[0] * n[1]) for e in scene.sun.irradiance))
        a.seed = self.frame
        return a, float(self.size[0] * self.size[1]), n

    def update(self, renderer, scene) -> wp.array:
        """Trace this frame's sun rays through ``scene``'s water and blend them into the map."""
        if scene.water is None:
            raise WarpwaterError("caustics need a water surface in the scene")
        dev = self.device
        args, area, n = self._args(scene, scene.water.ior)
        self._flux.zero_()
        self._flux_in.zero_()
        per_ray = dev.is_cpu
        shape = (n[1], n[0])  # rows of rays along z, columns along x
        if per_ray and (self._ray_phi is None or self._ray_phi.shape != shape):
            self._ray_phi = wp.empty(shape, dtype=wp.vec3, device=dev)
            self._ray_cell = wp.empty(shape, dtype=int, device=dev)
        bands.launch(splat_caustics, shape,
                     [scene.device_args(dev), renderer.options, args, wp.vec2i(*n), int(per_ray)],
                     [self._flux, self._flux_in, self._ray_phi, self._ray_cell], dev)
        if per_ray:
            wp.launch(add_ray_flux, dim=1, inputs=[self._ray_phi, self._ray_cell, self.resolution],
                      outputs=[self._flux, self._flux_in], device=dev)
        a = 1.0 if self.frame == 0 else self.blend
        cell = area / self.resolution ** 2
        bands.launch(blend_map, (self.resolution, self.resolution), [self._flux, cell, a], [self.irradiance], dev)
        self.frame += 1
        self._last_args = args
        return self.irradiance

    @property
    def flux_in(self) -> np.ndarray:
        """Transmitted flux of the last frame's rays that reached an opaque surface [W] (readback)."""
        return self._flux_in.numpy()[0].astype(np.float64)

    @property
    def flux_map(self) -> wp.array:
        """The last frame's splatted flux per cell [W] (before blending)."""
        return self._flux

    def apply(self, renderer, scene, camera, buffers: dict, color) -> wp.array:
        """Frame pass: update the map and shade the refracted floor with it (module docstring)."""
        self.update(renderer, scene)
        dev = self.device
        shape = (camera.height, camera.width)
        out = wp.zeros(shape, dtype=wp.vec3, device=dev)
        bands.launch(caustics_shade, shape,
                     [camera, scene.device_args(dev), renderer.options, self._last_args, self.irradiance, color,
                      buffers["water_position"], buffers["water_normal"], buffers["water_mask"],
                      buffers["water_fresnel"], self._dummy], [out], dev)
        return out


# --------------------------------------------------------------------------------------------
# procedural texture caustics


@wp.func
def caustic_texture(x: float, z: float, t: float, tile: float, focus: float, waves: wp.array(dtype=wp.vec4),
                    phases: wp.array(dtype=float)) -> float:
    """Tileable animated caustic intensity I = 1 / max(|det(I + f H)|, 1/8) - a focusing estimate of
    a periodic height field h = sum_k a_k sin(k . x - w_k t + phi_k) (H its Hessian, f the focus
    depth); wave vectors are integer multiples of 2 pi / tile, so I tiles with period ``tile``.
    waves[k] = (m_x, m_z, a_k, w_k) with k = 2 pi (m_x, m_z) / tile; ``t`` is the local time tau of
    :func:`~warpwater.waves.base.split_time` and phases[k] = phi_k - w_k t0 (phi_k = k), anchored
    in float64 on the host, so the pattern is right at any t."""
    hxx = float(0.0)
    hxz = float(0.0)
    hzz = float(0.0)
    for k in range(waves.shape[0]):
        wv = waves[k]
        kx = 2.0 * wp.pi * wv[0] / tile
        kz = 2.0 * wp.pi * wv[1] / tile
        sn = wp.sin(kx * x + kz * z - wv[3] * t + phases[k])
        hxx -= wv[2] * kx * kx * sn
        hxz -= wv[2] * kx * kz * sn
        hzz -= wv[2] * kz * kz * sn
    det = (1.0 + focus * hxx) * (1.0 + focus * hzz) - focus * focus * hxz * hxz
    return 1.0 / wp.max(wp.abs(det), 0.125)


@wp.kernel
def texture_caustics_shade(cam: Camera, scene: SceneArgs, opts: RenderOptions, waves: wp.array(dtype=wp.vec4),
                           phases: wp.array(dtype=float), tile: float, focus: float, strength: float, falloff: float, t_anim: float,
                           color: wp.array2d(dtype=wp.vec3), position: wp.array2d(dtype=wp.vec3),
                           normal: wp.array2d(dtype=wp.vec3), mask: wp.array2d(dtype=wp.int32),
                           fresnel: wp.array2d(dtype=float), out: wp.array2d(dtype=wp.vec3), band_start: int):
    """E_floor -> E_flat (1 + s exp(-h / falloff) (I(x_s) - 1)), x_s the floor point projected
    along the refracted sun to the surface (depth h); rows from ``band_start``."""
    i, j = wp.tid()
    i += band_start
    c = color[i, j]
    out[i, j] = c
    if mask[i, j] == 0:
        return
    status, o, tr, hs = refracted_view_hit(scene, opts, cam.position, position[i, j], normal[i, j])
    if status < 2:
        return
    hp = o + tr * hs.t
    fn = hs.normal
    if wp.dot(fn, tr) > 0.0:
        fn = -fn
    up = wp.vec3(0.0, 1.0, 0.0)
    hw = trace_water(scene, offset_origin(hp, up, opts.ray_epsilon), up, opts.max_distance)
    if hw.mesh < 0:
        return
    depth = hw.t
    l = scene.sun_direction
    if l[1] <= 0.0:
        return
    eta = 1.0 / scene.water_ior
    cos_t = wp.sqrt(1.0 - eta * eta * (1.0 - l[1] * l[1]))
    lw = wp.vec3(l[0] * eta, cos_t, l[2] * eta)
    xs = hp + lw * (depth / cos_t)
    e_flat = sun_irradiance_at(scene, opts, hp, fn, 1, depth)
    ic = caustic_texture(xs[0], xs[2], t_anim, tile, focus, waves, phases)
    s = strength * wp.exp(-depth / falloff)
    albedo = surface_albedo(scene, hs.mesh, hs.face, hs.u, hs.v)
    k = (1.0 - fresnel[i, j]) / (scene.water_ior * scene.water_ior)
    delta = wp.cw_mul(albedo, e_flat * (s * (ic - 1.0))) / wp.pi
    out[i, j] = c + k * wp.cw_mul(beer_lambert(scene.water_absorption, hs.t), delta)


class CausticsTexture:
    """Projected procedural caustics (module ``caustic_texture``): animated, tileable, attenuated
    with depth as exp(-h / falloff). ``apply`` is a frame pass (set ``time`` per frame).

    Args:
        tile: period of the pattern [m].
        focus: focusing depth f of the height-field estimate [m].
        strength: contrast s at the surface.
        falloff: attenuation depth [m].
        waves: (K, 4) rows (m_x, m_z, amplitude [m], angular frequency [rad/s]); default 4 waves.
    """

    def __init__(self, tile: float = 2.0, focus: float = 1.0, strength: float = 1.0, falloff: float = 3.0,
                 waves=None, device=None):
        self.device = resolve_device(device)
        self.tile = float(check_range("tile", tile, 0.0, 1.0e4, lo_open=True))
        self.focus = float(check_range("focus", focus, 0.0, 1.0e3))
        self.strength = float(check_range("strength", strength, 0.0, 10.0))
        self.falloff = float(check_range("falloff", falloff, 0.0, 1.0e4, lo_open=True))
        w = np.array([(1, 2, 0.006, 1.3), (-2, 1, 0.005, 1.7), (3, -1, 0.003, 2.3), (1, -3, 0.002, 2.9)]) \
            if waves is None else check_finite("waves", waves)
        if w.ndim != 2 or w.shape[1] != 4 or len(w) == 0:
            raise WarpwaterError(f"waves must have shape (K, 4), got {w.shape}")
        if np.any(w[:, :2] != np.round(w[:, :2])):
            raise WarpwaterError("waves' m_x, m_z must be integers (the pattern tiles)")
        self.waves = wp.array(w.astype(np.float32), dtype=wp.vec4, device=self.device)
        self._omega = w[:, 3].copy()  # float64, for the phase anchor
        self.phases = wp.array(np.arange(len(w), dtype=np.float32), dtype=float, device=self.device)
        self._anchor = 0.0
        self.time = None
        """Animation time [s]; None = the water's time (RenderWater.time)."""

    def kernel_time(self, t: float) -> float:
        """Local time tau for the kernels, with ``phases`` re-anchored in place to t0 (t = t0 + tau,
        :func:`~warpwater.waves.base.split_time`; bound as in ``WaveModel.kernel_time``)."""
        t0, tau = split_time(t)
        if t0 != self._anchor:
            phi = anchored_phase(np.arange(len(self._omega), dtype=np.float64), self._omega, t0)
            self.phases.assign(wp.array(phi.astype(np.float32), dtype=float, device=self.device))
            self._anchor = t0
        return float(tau)

    def intensity(self, xz, t: float = 0.0) -> np.ndarray:
        """I at (N, 2) points (readback; for tests and previews)."""
        p = check_finite("xz", xz)
        pa = wp.array(np.ascontiguousarray(p, np.float32), dtype=wp.vec2, device=self.device)
        out = wp.empty(len(p), dtype=float, device=self.device)
        wp.launch(eval_caustic_texture, dim=len(p), device=self.device,
                  inputs=[pa, self.kernel_time(t), self.tile, self.focus, self.waves, self.phases], outputs=[out])
        return out.numpy()

    def apply(self, renderer, scene, camera, buffers: dict, color) -> wp.array:
        dev = self.device
        shape = (camera.height, camera.width)
        out = wp.zeros(shape, dtype=wp.vec3, device=dev)
        t = float(getattr(scene.water, "time", 0.0) or 0.0) if self.time is None else self.time
        bands.launch(texture_caustics_shade, shape,
                     [camera, scene.device_args(dev), renderer.options, self.waves, self.phases, self.tile,
                      self.focus, self.strength, self.falloff, self.kernel_time(t), color, buffers["water_position"],
                      buffers["water_normal"], buffers["water_mask"], buffers["water_fresnel"]], [out], dev)
        return out


@wp.kernel
def eval_caustic_texture(p: wp.array(dtype=wp.vec2), t: float, tile: float, focus: float,
                         waves: wp.array(dtype=wp.vec4), phases: wp.array(dtype=float), out: wp.array(dtype=float)):
    k = wp.tid()
    out[k] = caustic_texture(p[k][0], p[k][1], t, tile, focus, waves, phases)


__all__ = ["CausticsMap", "CausticsTexture", "caustic_texture"]
