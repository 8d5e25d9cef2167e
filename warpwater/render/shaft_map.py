"""Cheap god rays (``Renderer(volume="shafts")``): the sun's beam under the water looked up in a
light-space map of the surface, built once per frame, instead of traced per sample.

**Map**: R x R texels over a square of the plane y = 0 centred under the camera; texel (i, j)
stands for the sun ray that crosses that plane at its centre X_ij. The ray is traced down along
-l from far above to the water surface; the texel keeps the surface point P, the face hit and
its focusing terms (A, q, grad_y of :func:`~warpwater.render.sun_beam.beam_focus`), the
refracted beam direction r, its base factor (1 - F(cos i)) cos i / cos t
(0 where geometry above the water shadows P) and the distance along r from P to the first opaque
hit under the water (a shadow map of the beam, ``inf`` if none).

**Lookup** (:func:`shaft_beam`) at an underwater point x: the texel whose beam passes x. Start at
the flat back-projection of x to y = 0 (along the flat refraction, then the sun); once, move by
the horizontal miss x - B(x_y), B the texel's beam at x's height (B = P + r (P_y - x_y) / -r_y);
then the beam of the four texels around that point, bilinearly weighted: perpendicular
irradiance E w exp(-sigma_t s), w the weighted base focus of the four, s their weighted
distance along the beam down to x's depth, (P_y - x_y) / -r_y (exact for a flat surface
whatever the texel size); a texel's w is 0 where its s is beyond the
shadow-map distance by more than float32 rounding, 1e-4 (1 + distance) (no texel-sized bias: the
samples are in the water, not on the occluders, so there is no self-shadowing to hide; near a
sloped occluder the shadow's edge is a texel wide). ``focus`` is :func:`~warpwater.render.sun_beam.focus_at` of the
texel's stored terms (no mesh reads per sample). Approximations against ``"traced"``: the map's texel size (a beam is a texel
wide), one pre-image per point (as traced), no shadow of geometry between x and the surface other
than along the texel's beam. Points beyond the map get a flat surface's beam below the nearest
texel's surface height, shadowed by geometry along the flat refraction (no shafts there: the
map covers the light's reach about the camera, :func:`shaft_map_region`).
"""

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, check_int
from . import bands
from .optics import refract
from .scene_args import RenderOptions, SceneArgs, ShaftTexel
from .sun_beam import exp3, flat_sun, focus_at, focus_terms
from .tracing import fresnel_mode, occluded, offset_origin, trace_scene, trace_water, water_normal_at

wp.set_module_options(KERNEL_OPTIONS)

SHAFT_MAP_HEIGHT = 1.0e3
"""Height above y = 0 [m] the map's sun rays start from."""


@wp.kernel
def build_shaft_map(scene: SceneArgs, opts: RenderOptions, start_height: float, texels: wp.array(dtype=ShaftTexel),
                    band_start: int):
    """One thread per texel (module docstring): trace its sun ray to the water and store the beam."""
    k = wp.tid()
    k += band_start
    res = scene.shaft_res
    i = k // res
    j = k % res
    x0 = scene.shaft_origin + wp.vec2(float(j) + 0.5, float(i) + 0.5) * scene.shaft_cell
    l = scene.sun_direction
    t = ShaftTexel()
    t.point = wp.vec3(x0[0], 0.0, x0[1])
    t.direction = wp.vec3(0.0, -1.0, 0.0)
    t.base = 0.0
    t.occ = -1.0
    t.focus_a = wp.vec4(0.0)
    t.focus_qg = wp.vec4(0.0)
    texels[k] = t
    if l[1] <= 0.0:
        return
    o = wp.vec3(x0[0], 0.0, x0[1]) + l * (start_height / l[1])
    hw = trace_water(scene, o, -l, opts.max_distance)
    if hw.mesh < 0:
        return
    p = o - l * hw.t
    n = water_normal_at(scene, hw.face, hw.u, hw.v, hw.normal)
    cos_i = wp.dot(n, l)
    if cos_i <= 0.0:
        return
    r, ok = refract(-l, n, 1.0 / scene.water_ior)
    if not ok or r[1] >= 0.0:
        return
    t.point = p
    t.direction = r
    a, q, gy = focus_terms(scene, hw.face, hw.u, hw.v, l)
    t.focus_a = wp.vec4(a[0, 0], a[0, 1], a[1, 0], a[1, 1])
    t.focus_qg = wp.vec4(q[0], q[1], gy[0], gy[1])
    t.occ = 1.0e30
    visible = bool(True)
    if opts.shadows != 0:
        if occluded(scene, offset_origin(p, wp.vec3(0.0, 1.0, 0.0), opts.ray_epsilon), l, opts.max_distance):
            visible = False
        hs = trace_scene(scene, offset_origin(p, -n, opts.ray_epsilon), r, opts.max_distance)
        if hs.mesh >= 0:
            t.occ = hs.t
    if visible:
        f = fresnel_mode(opts.fresnel, cos_i, 1.0, scene.water_ior)
        t.base = (1.0 - f) * cos_i / wp.max(-wp.dot(r, n), 1.0e-3)
    texels[k] = t


SHADOW_TOLERANCE = wp.constant(1.0e-4)
"""Relative float32 tolerance of the shadow-map test: a sample lies behind the occluder only if its
distance along the beam exceeds the occluder's by more than 1e-4 (1 + distance)."""


@wp.func
def texel_beam_at(scene: SceneArgs, x: wp.vec3, k: int):
    """(w, s): texel k's beam at x (module docstring): w = base * focus (0 where shadowed or no
    surface) and s the distance along the beam down to x's depth."""
    t = scene.shaft_texels[k]
    if t.occ < 0.0:
        return 0.0, 0.0
    p = t.point
    dist = wp.max((p[1] - x[1]) / wp.max(-t.direction[1], 1.0e-3), 0.0)  # along the beam
    if dist > t.occ + SHADOW_TOLERANCE * (1.0 + t.occ) or t.base <= 0.0:
        return 0.0, dist
    fa = t.focus_a
    fq = t.focus_qg
    focus = focus_at(wp.mat22(fa[0], fa[1], fa[2], fa[3]), wp.vec2(fq[0], fq[1]), wp.vec2(fq[2], fq[3]),
                     wp.max(p[1] - x[1], 0.0))
    return t.base * focus, dist


@wp.func
def shaft_texel(scene: SceneArgs, xz: wp.vec2):
    """(i, j, fi, fj, inside, nearest): the texel cell of plane point xz for bilinear weights
    (between texel centres) and the index of the texel nearest to it."""
    u = (xz - scene.shaft_origin) / scene.shaft_cell - wp.vec2(0.5)
    res = scene.shaft_res
    inside = int(u[0] >= 0.0 and u[1] >= 0.0 and u[0] <= float(res - 1) and u[1] <= float(res - 1))
    j = wp.clamp(int(wp.floor(u[0])), 0, res - 2)
    i = wp.clamp(int(wp.floor(u[1])), 0, res - 2)
    fi = u[1] - float(i)
    fj = u[0] - float(j)
    nearest = wp.clamp(int(wp.round(u[1])), 0, res - 1) * res + wp.clamp(int(wp.round(u[0])), 0, res - 1)
    return i, j, fi, fj, inside, nearest


@wp.func
def shaft_beam(scene: SceneArgs, opts: RenderOptions, x: wp.vec3):
    """(e_perp, r, z, found) of the sun's beam at underwater point x from the map (module
    docstring); the same outputs as :func:`~warpwater.render.sun_beam.sun_beam_from`."""
    lw, e_flat, cos_t = flat_sun(scene, opts)
    l = scene.sun_direction
    if l[1] <= 0.0:
        return wp.vec3(0.0), -lw, 0.0, 0
    res = scene.shaft_res
    # flat back-projection to y = 0: along lw to the plane, as if the surface were there; then one
    # step by the horizontal miss of the nearest texel's beam at x's height
    xz = wp.vec2(x[0], x[2]) + wp.vec2(lw[0], lw[2]) * (-x[1] / lw[1])
    i, j, fi, fj, inside, kn = shaft_texel(scene, xz)
    t = scene.shaft_texels[kn]
    if t.occ >= 0.0:
        b = t.point + t.direction * ((t.point[1] - x[1]) / (-t.direction[1]))
        xz = xz + wp.vec2(x[0] - b[0], x[2] - b[2])
        i, j, fi, fj, inside, kn = shaft_texel(scene, xz)
    tn = scene.shaft_texels[kn]
    if inside == 0:
        # beyond the map: the flat surface's beam below the nearest texel's surface height,
        # shadowed by geometry along the flat refraction (no shafts)
        z = wp.max(tn.point[1] - x[1], 0.0)
        if opts.shadows != 0:
            if occluded(scene, x, lw, opts.max_distance):
                return wp.vec3(0.0), -lw, z, 1
        return wp.cw_mul(e_flat, exp3(-scene.water_absorption * (z / cos_t))), -lw, z, 1
    k00 = i * res + j
    # bilinear weights of the four texels' w; their distances averaged with the same weights
    # (one attenuation exp per channel; the distances differ by the surface's height between texels)
    w00, s00 = texel_beam_at(scene, x, k00)
    w01, s01 = texel_beam_at(scene, x, k00 + 1)
    w10, s10 = texel_beam_at(scene, x, k00 + res)
    w11, s11 = texel_beam_at(scene, x, k00 + res + 1)
    b00 = (1.0 - fi) * (1.0 - fj)
    b01 = (1.0 - fi) * fj
    b10 = fi * (1.0 - fj)
    b11 = fi * fj
    wsum = b00 * w00 + b01 * w01 + b10 * w10 + b11 * w11
    dsum = b00 * s00 + b01 * s01 + b10 * s10 + b11 * s11
    e = wp.cw_mul(scene.sun_irradiance * wsum, exp3(-scene.water_absorption * dsum))
    return e, tn.direction, tn.point[1] - x[1], int(tn.occ >= 0.0)


class ShaftMap:
    """The device array of the shafts map (one per renderer), ``resolution`` texels a side."""

    def __init__(self, resolution: int, device):
        self.resolution = check_int("shaft_map_resolution", resolution, 2, 4096)
        self.texels = wp.zeros(self.resolution * self.resolution, dtype=ShaftTexel, device=device)
        self.device = device

    def attach(self, args: SceneArgs, centre_xz, half_size: float):
        """Point ``args``' shaft fields at this map, a square of half-size ``half_size`` [m] at ``centre_xz``."""
        args.shaft_res = self.resolution
        args.shaft_cell = float(2.0 * half_size / self.resolution)
        args.shaft_origin = wp.vec2(float(centre_xz[0] - half_size), float(centre_xz[1] - half_size))
        args.shaft_texels = self.texels

    def build(self, args: SceneArgs, opts: RenderOptions):
        bands.launch(build_shaft_map, self.resolution * self.resolution,
                     [args, opts, SHAFT_MAP_HEIGHT],
                     [self.texels], self.device)


def shaft_map_region(extinction, scattering, camera_position, sun_direction, ior: float):
    """(centre (x, z), half-size) [m] of the map: the plane y = 0 below the camera, shifted by the
    camera's flat back-projection when it is under water, covering D = 4 mean free paths of the
    least extinguished scattering channel about it (beyond, light has faded to exp(-4) = 2%) plus
    the horizontal drift of the refracted sun over that depth and the camera's, (D + depth) tan t
    (the map's texels are where the light entered, up-sun of the points it lights); clamped to
    [1, 200] m."""
    ext = np.asarray(extinction, np.float64)
    sca = np.asarray(scattering, np.float64)
    live = ext[sca > 0.0]
    reach = 200.0 if live.size == 0 or live.min() <= 0.0 else 4.0 / live.min()
    l = np.asarray(sun_direction, np.float64)
    pos = np.asarray(camera_position, np.float64)
    depth = max(-pos[1], 0.0)
    drift = np.zeros(2)
    tan_t = 0.0
    if l[1] > 0.0:
        sin_t = min(np.hypot(l[0], l[2]) / ior, 0.999)
        tan_t = sin_t / np.sqrt(1.0 - sin_t * sin_t)
        h = np.hypot(l[0], l[2])
        if h > 0.0:
            drift = np.array([l[0], l[2]]) / h * tan_t * depth  # towards the sun
    centre = (pos[0] + drift[0], pos[2] + drift[1])
    return centre, float(np.clip(reach + (reach + depth) * tan_t, 1.0, 200.0))
