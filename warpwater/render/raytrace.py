"""Ray-traced water over ``wp.Mesh``: a buffers pass and a water-shading pass (survey II.D, II.E).

Scene (:class:`RenderScene`): opaque triangle meshes (one ``wp.Mesh`` each, world space, with a
constant :class:`Material` or per-face diffuse colours), one water surface (:class:`RenderWater`:
a ``wp.Mesh`` whose points the caller updates and ``refit()``s, plus per-vertex normals pointing
out of the water), a :class:`~warpwater.render.environment.Sun` and an
:class:`~warpwater.render.environment.EnvironmentMap`.

:meth:`Renderer.render` launches, per pixel (no host readback):

1. **buffers**: the primary ray against the scene meshes (water excluded) and, separately,
   against the water mesh -> scene-without-water colour, depth, position, normal, material id,
   water mask/depth/position/normal/Fresnel and where the refracted ray lands
   (layout: docs/rendering.md).
2. **colour**: a path tree with an explicit stack (no recursion on the device). At each water
   hit the ray splits into a mirror-reflection ray (weight F) and a Snell refraction ray
   (weight (1 - F)(n_i / n_t)^2 in camera-ray terms, i.e. radiance crossing the interface is
   scaled by (n_t / n_i)^2 in the direction light travels; no refraction ray under total
   internal reflection). ``max_bounces`` caps the water interactions along a path; at the cap
   the reflected and refracted radiance are estimated from the environment (air side) or the
   in-scatter colour (water side). Segments travelled under water are attenuated by
   Beer-Lambert, T = exp(-sigma_a d) per channel, and gain in-scatter (1 - T) * scatter_color.
   The sun adds a specular lobe (GGX or normalised Blinn-Phong, with the chosen Fresnel
   F(v . h)) at air-side water hits; rays reflected off the water therefore see the
   environment *without* the sun disc, so the sun is not counted twice.

Diffuse shading (any opaque hit): L = emissive + albedo / pi * (E_sun + E_ambient), with a
shadow ray to the sun and E_ambient the environment's SH irradiance (no occlusion). A point
under the water (an upward ray meets the underside of the water mesh at height h) receives the
sun refracted through a flat interface, d_w = (l_x / n, cos t, l_z / n): beam irradiance
E_sun (1 - F(cos i)) cos i / cos t times exp(-sigma_a s) along the s metres to the surface,
with shadow rays under and above the surface; its ambient is scaled by exp(-sigma_a h).
Caustics are not modelled.

Water shading normals: with a wave model (``RenderWater.model``) the model's own normal at each
hit's rest point (:func:`render_kernels`, per pixel, optionally Newton-refined onto the model
surface), else the interpolated vertex normals.

Limitations: scene meshes are world-space triangles with flat (face) normals and two-sided
shading (albedo and emission constant, per face, or textured through per-corner uvs);
reflection rays are mirror rays (roughness only widens the sun lobe); shadow rays ignore the
water surface above the water; one ray per pixel (supersample in
:class:`~warpwater.render.scene_adapter.SceneRenderer`).
"""

import functools
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import warp as wp

from ..core import (
    KERNEL_OPTIONS,
    WATER_IOR,
    WarpwaterError,
    check_choice,
    check_finite,
    check_int,
    check_positive,
    check_range,
    resolve_device,
    with_max_registers,
)
from ..waves.base import WaveModel, wave_normal
from .camera import Camera, camera_ray, tile_launch_size, tile_pixel
from .environment import Environment, EnvironmentMap, Sun, _vec3, environment_irradiance, environment_lookup
from .optics import (
    GGX_MIN_ALPHA,
    beer_lambert,
    blinn_phong,
    fresnel_dielectric,
    fresnel_schlick,
    ggx_specular,
    reflect,
    refract,
)
from .texture import Texture, sample_texture

wp.set_module_options(KERNEL_OPTIONS)

FRESNEL_MODES = {"exact": 0, "schlick": 1}
SPECULAR_MODES = {"ggx": 0, "blinn_phong": 1, "none": 2}
FRESNEL_SCHLICK = wp.constant(1)
SPECULAR_GGX = wp.constant(0)
SPECULAR_BLINN_PHONG = wp.constant(1)

SHADING_MIN_COS = wp.constant(1.0e-3)
"""Smallest cosine between a ray and the shading normal / the triangle plane after adaptation."""

STACK_SIZE = 8
"""Ray stack slots per pixel; a depth-first split tree needs max_bounces + 1 of them."""
MAX_BOUNCES_LIMIT = STACK_SIZE - 1

SCHEDULES = ("auto", "megakernel", "wavefront")
"""Colour-pass schedules: one thread per pixel walking its path tree ("megakernel"), or one
kernel launch per tree level over queues of rays plus one per level for the opaque hits
("wavefront": smaller kernels, coherent work per launch); "auto" = wavefront on CUDA devices,
megakernel on the CPU."""

stack_vec3 = wp.types.matrix(shape=(STACK_SIZE, 3), dtype=wp.float32)
stack_int = wp.types.vector(length=STACK_SIZE, dtype=wp.int32)

BUFFER_NAMES = (
    "color", "scene_color", "depth", "position", "normal", "material_id",
    "water_mask", "water_depth", "water_position", "water_normal", "water_fresnel",
    "water_refracted_position", "water_refracted_distance",
)


# --------------------------------------------------------------------------------------------
# device structs


@wp.struct
class SceneArgs:
    """Device view of a :class:`RenderScene` (assembled per render; arrays cached per device)."""

    mesh_ids: wp.array(dtype=wp.uint64)
    mesh_diffuse: wp.array(dtype=wp.vec3)
    mesh_emissive: wp.array(dtype=wp.vec3)
    mesh_face_offset: wp.array(dtype=wp.int32)
    face_diffuse: wp.array(dtype=wp.vec3)
    mesh_uv_offset: wp.array(dtype=wp.int32)
    """Per mesh: index of its first corner uv in ``corner_uv`` (-1: none); corner k of face f at off + 3 f + k."""
    corner_uv: wp.array(dtype=wp.vec2)
    mesh_diffuse_tex: wp.array(dtype=wp.int32)
    """Per mesh: texture index of the albedo (-1: constant / per-face albedo)."""
    mesh_emissive_tex: wp.array(dtype=wp.int32)
    tex_info: wp.array(dtype=wp.vec4i)
    """Per texture: (texel offset, width, height, wrap_s + 4 wrap_t)."""
    tex_scale: wp.array(dtype=wp.vec3)
    tex_bias: wp.array(dtype=wp.vec3)
    texels: wp.array(dtype=wp.vec3)
    mesh_count: int
    has_water: int
    water_id: wp.uint64
    water_indices: wp.array(dtype=wp.int32)
    water_normals: wp.array(dtype=wp.vec3)
    water_foam: wp.array(dtype=float)
    has_foam: int
    foam_albedo: wp.vec3
    water_ior: float
    water_absorption: wp.vec3
    water_scatter: wp.vec3
    water_roughness: float
    sun_direction: wp.vec3
    sun_irradiance: wp.vec3
    sun_angular_radius: float


@wp.struct
class WaterWaveArgs:
    """What the per-pixel wave normal needs besides the model's Params: the water mesh's rest
    points (one per vertex, in the frame of ``local_to_world``) and the time."""

    rest: wp.array(dtype=wp.vec3)
    local_to_world: wp.mat44
    """Column-vector convention (Warp's transform_point)."""
    t: float


@wp.struct
class NoWaveParams:
    """Placeholder Params of the static-water kernels (vertex normals, no wave model)."""

    unused: int


@wp.struct
class RenderOptions:
    fresnel: int
    specular: int
    shininess: float
    max_bounces: int
    reflection: int
    refraction: int
    shadows: int
    ambient: float
    ray_epsilon: float
    max_distance: float
    wave_refine: int


@wp.struct
class Hit:
    """Closest hit: distance t [m], mesh index (-1 miss; 0 for the water), face, barycentrics, normal."""

    t: float
    mesh: int
    face: int
    u: float
    v: float
    normal: wp.vec3


@wp.struct
class Interface:
    """A ray meeting the water surface (all directions unit)."""

    p: wp.vec3
    """Hit point [m]."""
    n_water: wp.vec3
    """Interpolated shading normal, pointing out of the water."""
    n: wp.vec3
    """Shading normal on the incident side."""
    ng: wp.vec3
    """Geometric normal on the incident side."""
    entering: int
    """1 if the ray goes from air into water."""
    n1: float
    n2: float
    cos_i: float
    fresnel: float
    """Reflectance F (1 under total internal reflection)."""
    reflected: wp.vec3
    refracted: wp.vec3
    refract_ok: int


# --------------------------------------------------------------------------------------------
# device functions


@wp.func
def offset_origin(p: wp.vec3, side: wp.vec3, eps: float) -> wp.vec3:
    """Move a surface point off the surface towards ``side``: p + side * eps (1 + max |p_k|)."""
    m = wp.max(wp.max(wp.abs(p[0]), wp.abs(p[1])), wp.abs(p[2]))
    return p + side * (eps * (1.0 + m))


@wp.func
def trace_scene(scene: SceneArgs, o: wp.vec3, d: wp.vec3, tmax: float) -> Hit:
    """Closest hit of ray o + t d (unit d), 0 < t < tmax, over the opaque meshes."""
    h = Hit()
    h.t = tmax
    h.mesh = -1
    h.face = -1
    for m in range(scene.mesh_count):
        q = wp.mesh_query_ray(scene.mesh_ids[m], o, d, h.t)
        if q.result:
            h.t = q.t
            h.mesh = m
            h.face = q.face
            h.u = q.u
            h.v = q.v
            h.normal = q.normal
    return h


@wp.func
def refracted_view_hit(scene: SceneArgs, opts: RenderOptions, eye: wp.vec3, p: wp.vec3, n: wp.vec3):
    """Follow the view ray from ``eye`` through the water point ``p`` (normal ``n`` facing the eye)
    into the water: Snell refraction with n = 1 / ior, then the first opaque hit.

    Returns (status, origin, direction, hit): status 0 = not refracted (seen from below, or total
    internal reflection), 1 = refracted, no opaque hit, 2 = hit at origin + direction * hit.t.
    """
    none = Hit()
    none.mesh = -1
    v = wp.normalize(p - eye)
    if wp.dot(n, v) >= 0.0:
        return 0, p, v, none
    t, ok = refract(v, n, 1.0 / scene.water_ior)
    if not ok:
        return 0, p, v, none
    o = offset_origin(p, -n, opts.ray_epsilon)
    hs = trace_scene(scene, o, t, opts.max_distance)
    if hs.mesh < 0:
        return 1, o, t, hs
    return 2, o, t, hs


@wp.func
def trace_water(scene: SceneArgs, o: wp.vec3, d: wp.vec3, tmax: float) -> Hit:
    """Closest hit of ray o + t d on the water mesh (mesh = 0 on a hit, -1 otherwise)."""
    h = Hit()
    h.t = tmax
    h.mesh = -1
    h.face = -1
    if scene.has_water != 0:
        q = wp.mesh_query_ray(scene.water_id, o, d, tmax)
        if q.result:
            h.t = q.t
            h.mesh = 0
            h.face = q.face
            h.u = q.u
            h.v = q.v
            h.normal = q.normal
    return h


@wp.func
def occluded(scene: SceneArgs, o: wp.vec3, d: wp.vec3, tmax: float) -> bool:
    """True if any opaque mesh intersects o + t d for 0 < t < tmax."""
    hit = bool(False)
    for m in range(scene.mesh_count):
        if not hit:
            if wp.mesh_query_ray_anyhit(scene.mesh_ids[m], o, d, tmax):
                hit = True
    return hit


@wp.func
def water_normal_at(scene: SceneArgs, face: int, u: float, v: float, fallback: wp.vec3) -> wp.vec3:
    """Barycentric interpolation n = u n_0 + v n_1 + (1 - u - v) n_2 of the vertex normals
    (Warp's barycentric convention), normalised; ``fallback`` if it vanishes."""
    i0 = scene.water_indices[3 * face + 0]
    i1 = scene.water_indices[3 * face + 1]
    i2 = scene.water_indices[3 * face + 2]
    n = u * scene.water_normals[i0] + v * scene.water_normals[i1] + (1.0 - u - v) * scene.water_normals[i2]
    length = wp.length(n)
    if length < 1.0e-12:
        return fallback
    return n / length


@wp.func
def water_foam_at(scene: SceneArgs, face: int, u: float, v: float) -> float:
    """Foam coverage in [0, 1] at a water hit: barycentric interpolation of the per-vertex foam
    (0 without a foam array)."""
    if scene.has_foam == 0:
        return 0.0
    i0 = scene.water_indices[3 * face + 0]
    i1 = scene.water_indices[3 * face + 1]
    i2 = scene.water_indices[3 * face + 2]
    f = u * scene.water_foam[i0] + v * scene.water_foam[i1] + (1.0 - u - v) * scene.water_foam[i2]
    return wp.clamp(f, 0.0, 1.0)


@wp.func
def water_geometric_normal(scene: SceneArgs, hit: Hit) -> wp.vec3:
    """Face normal of a water hit turned to agree with the shading normal (out of the water)."""
    ns = water_normal_at(scene, hit.face, hit.u, hit.v, hit.normal)
    ng = hit.normal
    if wp.dot(ng, ns) < 0.0:
        ng = -ng
    return ng


@wp.func
def fresnel_mode(mode: int, cos_i: float, n1: float, n2: float) -> float:
    if mode == FRESNEL_SCHLICK:
        return fresnel_schlick(cos_i, n1, n2)
    return fresnel_dielectric(cos_i, n1, n2)


@wp.func
def water_interface(scene: SceneArgs, opts: RenderOptions, o: wp.vec3, d: wp.vec3, hit: Hit,
                    ns: wp.vec3) -> Interface:
    """Fresnel, reflected and refracted directions where ray (o, d) meets the water at ``hit``.

    ``ns`` is the unit shading normal there, pointing out of the water (interpolated vertex
    normals, or the wave model's normal at the hit's rest point). Where a shading normal and
    the mesh disagree, the directions are adapted continuously (no per-triangle switch, which
    shows the mesh's facets): a shading normal facing away from the ray is tilted towards it
    until n . (-d) = SHADING_MIN_COS, a reflected ray that would dip under the triangle's plane
    (or a refracted ray that would stay above it) is bent back until it leaves the plane at
    SHADING_MIN_COS.
    """
    s = Interface()
    s.p = o + d * hit.t
    ng = hit.normal
    if wp.dot(ng, ns) < 0.0:
        ng = -ng
    s.n_water = ns
    s.entering = 1
    s.n1 = 1.0
    s.n2 = scene.water_ior
    n = ns
    if wp.dot(d, ng) > 0.0:
        s.entering = 0
        s.n1 = scene.water_ior
        s.n2 = 1.0
        n = -ns
        ng = -ng
    cos_i = -wp.dot(d, n)
    if cos_i < SHADING_MIN_COS:
        n = wp.normalize(n - (SHADING_MIN_COS - cos_i) * d)
        cos_i = wp.max(-wp.dot(d, n), 0.0)
    s.n = n
    s.ng = ng
    s.cos_i = cos_i
    r = reflect(d, n)
    rg = wp.dot(r, ng)
    if rg < SHADING_MIN_COS:
        r = wp.normalize(r + (SHADING_MIN_COS - rg) * ng)
    s.reflected = r
    eta = s.n1 / s.n2
    t, ok = refract(d, n, eta)
    tg = wp.dot(t, ng)
    if ok and tg > -SHADING_MIN_COS:
        t = wp.normalize(t - (SHADING_MIN_COS + tg) * ng)
    s.refracted = t
    s.refract_ok = 0
    s.fresnel = 1.0
    if ok:
        s.refract_ok = 1
        s.fresnel = fresnel_mode(opts.fresnel, cos_i, s.n1, s.n2)
    return s


@wp.func
def surface_uv(scene: SceneArgs, mesh: int, face: int, u: float, v: float) -> wp.vec2:
    """Texture coordinates at barycentrics (u, v): u st_0 + v st_1 + (1 - u - v) st_2."""
    off = scene.mesh_uv_offset[mesh]
    if off < 0:
        return wp.vec2(0.0)
    k = off + 3 * face
    return u * scene.corner_uv[k] + v * scene.corner_uv[k + 1] + (1.0 - u - v) * scene.corner_uv[k + 2]


@wp.func
def texture_value(scene: SceneArgs, tex: int, st: wp.vec2) -> wp.vec3:
    """Texture ``tex`` at ``st``, times its scale plus its bias, clamped to >= 0."""
    c = wp.cw_mul(sample_texture(scene.texels, scene.tex_info[tex], st), scene.tex_scale[tex]) + scene.tex_bias[tex]
    return wp.vec3(wp.max(c[0], 0.0), wp.max(c[1], 0.0), wp.max(c[2], 0.0))


@wp.func
def surface_albedo(scene: SceneArgs, mesh: int, face: int, u: float, v: float) -> wp.vec3:
    """Albedo of an opaque hit: texture (via the corner uvs), else per-face, else constant."""
    tex = scene.mesh_diffuse_tex[mesh]
    if tex >= 0:
        return texture_value(scene, tex, surface_uv(scene, mesh, face, u, v))
    off = scene.mesh_face_offset[mesh]
    if off >= 0:
        return scene.face_diffuse[off + face]
    return scene.mesh_diffuse[mesh]


@wp.func
def surface_emissive(scene: SceneArgs, mesh: int, face: int, u: float, v: float) -> wp.vec3:
    tex = scene.mesh_emissive_tex[mesh]
    if tex >= 0:
        return texture_value(scene, tex, surface_uv(scene, mesh, face, u, v))
    return scene.mesh_emissive[mesh]


@wp.func
def water_column(scene: SceneArgs, opts: RenderOptions, p: wp.vec3):
    """(under, h): 1 and the distance h [m] to the water surface if an upward ray from ``p``
    meets the underside of the water mesh, else (0, 0)."""
    up = wp.vec3(0.0, 1.0, 0.0)
    hw = trace_water(scene, offset_origin(p, up, opts.ray_epsilon), up, opts.max_distance)
    if hw.mesh >= 0:
        if wp.dot(up, water_geometric_normal(scene, hw)) > 0.0:
            return 1, hw.t
    return 0, 0.0


@wp.func
def sun_under_water(scene: SceneArgs, opts: RenderOptions, p: wp.vec3, n: wp.vec3, depth: float):
    """(E, h): sun irradiance [W/m^2] on an under-water surface (p, n), refracted through a flat
    interface, and the water column h above ``p``.

    d_w = (l_x / n, cos t, l_z / n); E = E_sun (1 - F(cos i)) cos i / cos t exp(-sigma_a s) (n . d_w)
    with s the distance along d_w to the water mesh (h / cos t where that ray misses it), and
    shadow rays under and above the surface. ``depth`` < 0 means h is unknown: it is then taken
    from the sun ray, h = s cos t (exact under flat water), or, where that ray misses the water
    or the sun is below the horizon, from an upward ray (:func:`water_column`).
    """
    l = scene.sun_direction
    cos_i = l[1]
    o = offset_origin(p, n, opts.ray_epsilon)
    if cos_i <= 0.0:
        if depth < 0.0:
            _u, h = water_column(scene, opts, p)
            return wp.vec3(0.0), h
        return wp.vec3(0.0), depth
    eta = 1.0 / scene.water_ior
    sin2_t = eta * eta * (1.0 - cos_i * cos_i)
    cos_t = wp.sqrt(1.0 - sin2_t)
    lw = wp.vec3(l[0] * eta, cos_t, l[2] * eta)
    nl = wp.dot(n, lw)
    if nl <= 0.0 and depth >= 0.0:
        return wp.vec3(0.0), depth
    hw = trace_water(scene, o, lw, opts.max_distance)
    h = depth
    if hw.mesh >= 0:
        if h < 0.0:
            h = hw.t * cos_t
    elif h < 0.0:
        _u, h = water_column(scene, opts, p)
    if nl <= 0.0:
        return wp.vec3(0.0), h
    beam = scene.sun_irradiance * ((1.0 - fresnel_mode(opts.fresnel, cos_i, 1.0, scene.water_ior)) * cos_i / cos_t)
    dist = h / cos_t
    visible = bool(True)
    if hw.mesh >= 0:
        dist = hw.t
        if opts.shadows != 0:
            if occluded(scene, o, lw, hw.t):
                visible = False
            else:
                s = offset_origin(o + lw * hw.t, wp.vec3(0.0, 1.0, 0.0), opts.ray_epsilon)
                if occluded(scene, s, l, opts.max_distance):
                    visible = False
    elif opts.shadows != 0:
        if occluded(scene, o, lw, opts.max_distance):
            visible = False
    if not visible:
        return wp.vec3(0.0), h
    return wp.cw_mul(beam, beer_lambert(scene.water_absorption, dist)) * nl, h


@wp.func
def sun_in_air(scene: SceneArgs, opts: RenderOptions, p: wp.vec3, n: wp.vec3) -> wp.vec3:
    """Sun irradiance E_sun max(0, n . l) [W/m^2] on a surface (p, n) in air, with a shadow ray."""
    l = scene.sun_direction
    nl = wp.dot(n, l)
    if nl <= 0.0:
        return wp.vec3(0.0)
    if opts.shadows != 0:
        if occluded(scene, offset_origin(p, n, opts.ray_epsilon), l, opts.max_distance):
            return wp.vec3(0.0)
    return scene.sun_irradiance * nl


@wp.func
def sun_irradiance_at(scene: SceneArgs, opts: RenderOptions, p: wp.vec3, n: wp.vec3,
                      under: int, depth: float) -> wp.vec3:
    """Sun irradiance [W/m^2] on a surface (p, n): :func:`sun_in_air`, or with ``under`` 1
    :func:`sun_under_water` below a water column ``depth``."""
    if under == 0:
        return sun_in_air(scene, opts, p, n)
    e, _h = sun_under_water(scene, opts, p, n, depth)
    return e


@wp.func
def shade_surface_in(scene: SceneArgs, env: Environment, opts: RenderOptions, p: wp.vec3, n: wp.vec3,
                     mesh: int, face: int, u: float, v: float, medium: int) -> wp.vec3:
    """Outgoing radiance of an opaque Lambertian point: emissive + albedo / pi (E_sun + E_ambient),
    the ambient scaled by exp(-sigma_a h) under a water column h; (u, v) are the hit's
    barycentrics (for textures). ``medium`` 1: the point was reached through water, so it is
    under water and h comes from the sun ray (:func:`sun_under_water`); 0: an upward ray decides."""
    under = medium
    depth = float(-1.0)
    e = wp.vec3(0.0)
    if medium == 0:
        under, depth = water_column(scene, opts, p)
    if under != 0:
        e, depth = sun_under_water(scene, opts, p, n, depth)
    else:
        e = sun_in_air(scene, opts, p, n)
    amb = environment_irradiance(env, n) * opts.ambient
    if under != 0:
        amb = wp.cw_mul(amb, beer_lambert(scene.water_absorption, depth))
    albedo = surface_albedo(scene, mesh, face, u, v)
    return surface_emissive(scene, mesh, face, u, v) + wp.cw_mul(albedo, e + amb) / wp.pi


@wp.func
def shade_surface(scene: SceneArgs, env: Environment, opts: RenderOptions, p: wp.vec3, n: wp.vec3,
                  mesh: int, face: int, u: float, v: float) -> wp.vec3:
    """:func:`shade_surface_in` for a point whose medium is not known (an upward ray decides)."""
    return shade_surface_in(scene, env, opts, p, n, mesh, face, u, v, 0)


@wp.func
def hit_radiance(scene: SceneArgs, env: Environment, opts: RenderOptions, o: wp.vec3, d: wp.vec3,
                 hs: Hit) -> wp.vec3:
    """Radiance back along ray o + t d given its closest opaque hit ``hs``: the shaded surface
    (normal facing the ray), or the environment on a miss."""
    if hs.mesh < 0:
        return environment_lookup(env, d)
    n = hs.normal
    if wp.dot(n, d) > 0.0:
        n = -n
    return shade_surface(scene, env, opts, o + d * hs.t, n, hs.mesh, hs.face, hs.u, hs.v)


@wp.func
def sun_specular(scene: SceneArgs, opts: RenderOptions, p: wp.vec3, n: wp.vec3, ng: wp.vec3,
                 v: wp.vec3) -> wp.vec3:
    """Sun radiance reflected towards v by the specular lobe at an air-side water point.

    L = E_sun f(n, v, l) (n . l), f = GGX (alpha_eff^2 = alpha^2 + tan^2(r_sun / 2), the sun
    disc's half-vector spread) or (p + 8) / (8 pi) max(0, n . h)^p with p = 2 / alpha_eff^2 - 2
    unless a shininess is given; both times the chosen Fresnel F(v . h).
    """
    if opts.specular != SPECULAR_GGX and opts.specular != SPECULAR_BLINN_PHONG:
        return wp.vec3(0.0)
    l = scene.sun_direction
    nl = wp.dot(n, l)
    nv = wp.dot(n, v)
    if nl <= 0.0 or nv <= 0.0:
        return wp.vec3(0.0)
    h = wp.normalize(v + l)
    alpha = wp.max(scene.water_roughness * scene.water_roughness, GGX_MIN_ALPHA)
    tr = wp.tan(0.5 * scene.sun_angular_radius)
    alpha_eff = wp.sqrt(alpha * alpha + tr * tr)
    f = fresnel_mode(opts.fresnel, wp.clamp(wp.dot(v, h), 0.0, 1.0), 1.0, scene.water_ior)
    brdf = float(0.0)
    if opts.specular == SPECULAR_GGX:
        brdf = ggx_specular(n, v, l, wp.sqrt(alpha_eff), 1.0) * f
    else:
        shin = opts.shininess
        if shin < 0.0:
            shin = 2.0 / (alpha_eff * alpha_eff) - 2.0
        brdf = (shin + 8.0) / (8.0 * wp.pi) * blinn_phong(n, h, shin) * f
    if brdf <= 0.0:
        return wp.vec3(0.0)
    if opts.shadows != 0:
        if occluded(scene, offset_origin(p, ng, opts.ray_epsilon), l, opts.max_distance):
            return wp.vec3(0.0)
    return scene.sun_irradiance * (brdf * nl)


@wp.func
def pack_flags(medium: int, disc: int, depth: int) -> int:
    return medium | (disc << 1) | (depth << 2)


# --------------------------------------------------------------------------------------------
# kernels


@wp.kernel
def classify_camera_medium(scene: SceneArgs, position: wp.vec3, max_distance: float,
                           out: wp.array(dtype=wp.int32)):
    """out[0] = 1 if an upward ray from the camera meets the underside of the water mesh."""
    up = wp.vec3(0.0, 1.0, 0.0)
    hw = trace_water(scene, position, up, max_distance)
    res = int(0)
    if hw.mesh >= 0:
        if wp.dot(up, water_geometric_normal(scene, hw)) > 0.0:
            res = 1
    out[0] = res


# --------------------------------------------------------------------------------------------
# path-tree nodes and the wavefront schedule's queues

COUNT_LEVELS = MAX_BOUNCES_LIMIT + 2
"""Wavefront counters, per level: rays queued [0, L), water hits [L, 2 L), opaque hits [2 L, 3 L)
(L = COUNT_LEVELS); then the rays and hits that found their queue full (3 L)."""
COUNT_WATER = wp.constant(COUNT_LEVELS)
COUNT_SHADE = wp.constant(2 * COUNT_LEVELS)
COUNT_OVERFLOW = wp.constant(3 * COUNT_LEVELS)

TRACE_DONE = wp.constant(0)
TRACE_WATER = wp.constant(1)
TRACE_OPAQUE = wp.constant(2)
TRACE_MISS = wp.constant(3)

WAVEFRONT_BLOCK_DIM = 64
"""CUDA threads per block of the wavefront kernels (H100 sweep, ocean frame at 1080p, no
register cap: 2.94 / 2.59 / 2.56 ms at 256 / 128 / 64 threads)."""

WAVEFRONT_MAX_REGISTERS = 80
"""Register cap a thread of the wavefront kernels on CUDA (None: the compiler's choice, 92-108 on
sm_90; see ``warpwater.core.with_max_registers`` and examples/gpu_sweep.py). H100 sweep, ocean
frame at 1080p, 64 threads a block: 2.56 / 2.56 / 2.46 / 2.65 ms (CUDA graph) uncapped / 96 / 80
/ 64 registers."""

BUFFERS_BLOCK_DIM = 1024
"""CUDA threads per block of the buffers (G-buffer) pass (one block a ``BUFFERS_TILE`` of pixels):
larger blocks share BVH nodes in an SM's cache (H100, the bench ocean frame with the pass at 1080p,
CUDA graph: 6.19 / 5.36 / 4.54 ms at 128 / 256 / 512 threads uncapped, 4.14 at 1024 with 64
registers)."""

BUFFERS_TILE = (32, 32)
"""Pixel tile (rows, columns) a run of threads of the buffers pass covers, row-major inside
(``(1, 1)``: the image row-major); with 1024-thread blocks each block a 32 x 32 square. H100,
the frame with the pass at 1080p, CUDA graph: 4.14 / 4.03 / 4.13 / 4.07 ms row-major / 32 x 32 /
8 x 128 / 4 x 8 (at 256 threads, 96 registers: 4.92 row-major, 4.41 in 16 x 16 tiles)."""

BUFFERS_MAX_REGISTERS = 64
"""Register cap a thread of the buffers pass on CUDA (None: the compiler's choice, 104 on sm_90;
at most 65536 / BUFFERS_BLOCK_DIM, an SM's register file). H100 at 256 threads: 5.36 / 4.94 /
5.38 / 5.14 ms uncapped / 96 / 80 / 64; at 512: 4.54 / 4.55 / 4.53 / 4.90."""

WAVEFRONT_TILE = (16, 16)
"""Pixel tile (rows, columns) the camera rays of the wavefront schedule are launched in
(:func:`~warpwater.render.camera.tile_pixel`; ``(1, 1)``: row-major). Their hits are queued in
that order, so the later levels inherit it. H100 sweep, ocean frame at 1080p, 64 threads and 80
registers, CUDA graph: 2.46 ms row-major, 2.41 / 2.39 / 2.46 / 2.39 in 8 x 8 / 4 x 16 / 2 x 32 /
16 x 16 tiles."""

WAVEFRONT_QUEUE_FACTOR = 2
"""Ray-queue slots per pixel and level (a level holds at most twice the rays of the one before,
so max_bounces <= 1 never fills it; a child that finds it full gets its leaf estimate). The
hit queues hold max(slots, pixels): a level never has more hits than rays."""


@wp.struct
class Trace:
    """A ray to its first hit (:func:`trace_ray`): radiance gathered on the way (in-scatter, or
    the environment on a miss), the weight left after Beer-Lambert, and what it hit
    (``kind``: TRACE_DONE, TRACE_WATER, TRACE_OPAQUE or TRACE_MISS, then ``hit``)."""

    radiance: wp.vec3
    w: wp.vec3
    kind: int
    hit: Hit


@wp.struct
class Segment:
    """A path-tree node at the water (``water_segment`` in :func:`render_kernels`): radiance
    already weighted and ``count`` (0..2) children rays (o_k, d_k, w_k, flags f_k)."""

    radiance: wp.vec3
    count: int
    leaf: int
    """1: no bounces left, the children are estimated (:func:`leaf_radiance`), not traced."""
    o0: wp.vec3
    d0: wp.vec3
    w0: wp.vec3
    f0: int
    o1: wp.vec3
    d1: wp.vec3
    w1: wp.vec3
    f1: int


@wp.struct
class RayQueue:
    """Rays of one wavefront level (structure of arrays): origin, direction, weight, pixel
    index i W + j and flags (medium, disc, bounces left)."""

    o: wp.array(dtype=wp.vec3)
    d: wp.array(dtype=wp.vec3)
    w: wp.array(dtype=wp.vec3)
    pix: wp.array(dtype=wp.int32)
    flags: wp.array(dtype=wp.int32)


@wp.struct
class HitQueue:
    """Rays of one level with their first hit (water or opaque), waiting to be shaded: the ray,
    its weight after the segment's attenuation, and the hit's distance, face, barycentrics and
    face normal."""

    o: wp.array(dtype=wp.vec3)
    d: wp.array(dtype=wp.vec3)
    w: wp.array(dtype=wp.vec3)
    pix: wp.array(dtype=wp.int32)
    flags: wp.array(dtype=wp.int32)
    t: wp.array(dtype=float)
    mesh: wp.array(dtype=wp.int32)
    face: wp.array(dtype=wp.int32)
    uv: wp.array(dtype=wp.vec2)
    normal: wp.array(dtype=wp.vec3)


@wp.func
def trace_ray(scene: SceneArgs, opts: RenderOptions, o: wp.vec3, d: wp.vec3, w: wp.vec3, flags: int) -> Trace:
    """Ray (o, d) with weight ``w`` and ``flags`` (medium, disc, bounces left) to its first hit:
    under water, Beer-Lambert T = exp(-sigma_a t) and in-scatter (1 - T) scatter_color along the
    segment (no hit: endless water, T = 0); a miss in air is TRACE_MISS, for the caller to look
    up the environment (:func:`leaf_radiance`: with the sun disc for ``disc`` rays only)."""
    tr = Trace()
    tr.radiance = wp.vec3(0.0)
    tr.w = w
    tr.kind = TRACE_DONE
    # water first: an opaque mesh behind the water (the floor under it) is then culled by t
    hw = trace_water(scene, o, d, opts.max_distance)
    hs = trace_scene(scene, o, d, hw.t)
    if hs.mesh >= 0:
        hw.mesh = -1  # the opaque hit is nearer
    t = hs.t
    if hw.mesh >= 0:
        t = hw.t
    if (flags & 1) != 0:
        if hs.mesh < 0 and hw.mesh < 0:
            tr.radiance = wp.cw_mul(w, scene.water_scatter)
            return tr
        trans = beer_lambert(scene.water_absorption, t)
        tr.radiance = wp.cw_mul(w, wp.cw_mul(scene.water_scatter, wp.vec3(1.0) - trans))
        tr.w = wp.cw_mul(w, trans)
    if hw.mesh >= 0:
        tr.kind = TRACE_WATER
        tr.hit = hw
    elif hs.mesh >= 0:
        tr.kind = TRACE_OPAQUE
        tr.hit = hs
    else:
        tr.kind = TRACE_MISS
        tr.hit = hs
    return tr


@wp.func
def segment_child(seg: Segment, c: int):
    """(o, d, w, flags) of child ``c`` (0 or 1) of a :class:`Segment`."""
    if c == 0:
        return seg.o0, seg.d0, seg.w0, seg.f0
    return seg.o1, seg.d1, seg.w1, seg.f1


@wp.func
def opaque_point(o: wp.vec3, d: wp.vec3, hit: Hit):
    """(p, n): the hit point o + t d and the face normal turned towards the ray."""
    n = hit.normal
    if wp.dot(n, d) > 0.0:
        n = -n
    return o + d * hit.t, n


@wp.func
def leaf_radiance(scene: SceneArgs, env: Environment, env_reflected: Environment, flags: int, d: wp.vec3,
                  w: wp.vec3) -> wp.vec3:
    """Distant estimate of a ray not traced further: w times the in-scatter colour under water,
    else the environment along d (with the sun disc only for ``disc`` rays)."""
    if (flags & 1) != 0:
        return wp.cw_mul(w, scene.water_scatter)
    if ((flags >> 1) & 1) != 0:
        return wp.cw_mul(w, environment_lookup(env, d))
    return wp.cw_mul(w, environment_lookup(env_reflected, d))


@wp.func
def enqueue_ray(q: RayQueue, counts: wp.array(dtype=wp.int32), level: int, o: wp.vec3, d: wp.vec3, w: wp.vec3,
                flags: int, pix: int) -> bool:
    """Append a ray to ``q`` (counter ``counts[level]``); False (and counted) if it is full."""
    k = wp.atomic_add(counts, level, 1)
    if k >= q.o.shape[0]:
        wp.atomic_add(counts, COUNT_OVERFLOW, 1)
        return False
    q.o[k] = o
    q.d[k] = d
    q.w[k] = w
    q.flags[k] = flags
    q.pix[k] = pix
    return True


@wp.func
def enqueue_hit(q: HitQueue, counts: wp.array(dtype=wp.int32), slot: int, o: wp.vec3, d: wp.vec3, tr: Trace,
                flags: int, pix: int):
    """Append a traced ray and its hit to ``q`` (counter ``counts[slot]``); counted if full."""
    n = wp.atomic_add(counts, slot, 1)
    if n >= q.o.shape[0]:
        wp.atomic_add(counts, COUNT_OVERFLOW, 1)
        return
    q.o[n] = o
    q.d[n] = d
    q.w[n] = tr.w
    q.pix[n] = pix
    q.flags[n] = flags
    q.t[n] = tr.hit.t
    q.mesh[n] = tr.hit.mesh
    q.face[n] = tr.hit.face
    q.uv[n] = wp.vec2(tr.hit.u, tr.hit.v)
    q.normal[n] = tr.hit.normal


@wp.kernel(module="unique", module_options=KERNEL_OPTIONS)
def wavefront_trace(cam: Camera, scene: SceneArgs, opts: RenderOptions, camera_medium: wp.array(dtype=wp.int32),
                    level: int, tile_h: int, tile_w: int, rays: RayQueue, water: HitQueue, opaque: HitQueue,
                    counts: wp.array(dtype=wp.int32), color: wp.array2d(dtype=wp.vec3)):
    """Wavefront, one thread per ray of ``level`` (level 0: the camera rays, which set their
    pixel, in tiles of ``tile_h`` x ``tile_w`` pixels, :func:`~warpwater.render.camera.tile_pixel`):
    :func:`trace_ray`, then the water hits and misses, and the opaque hits, into their queues
    (the environment lookup of a miss waits for ``wavefront_water``, which has one)."""
    k = wp.tid()
    o = wp.vec3()
    d = wp.vec3()
    w = wp.vec3(1.0)
    flags = int(0)
    pix = k
    if level == 0:
        ci, cj = tile_pixel(k, cam.width, tile_h, tile_w)
        if ci >= cam.height or cj >= cam.width:
            return
        pix = ci * cam.width + cj
        o, d = camera_ray(cam, ci, cj)
        flags = pack_flags(camera_medium[0], 1, opts.max_bounces)
    else:
        if k >= wp.min(counts[level], rays.o.shape[0]):
            return
        o = rays.o[k]
        d = rays.d[k]
        w = rays.w[k]
        flags = rays.flags[k]
        pix = rays.pix[k]
    tr = trace_ray(scene, opts, o, d, w, flags)
    if tr.kind == TRACE_WATER or tr.kind == TRACE_MISS:  # a miss (hit.mesh -1): its sky in wavefront_water
        enqueue_hit(water, counts, COUNT_WATER + level, o, d, tr, flags, pix)
    elif tr.kind == TRACE_OPAQUE:
        enqueue_hit(opaque, counts, COUNT_SHADE + level, o, d, tr, flags, pix)
    i = pix // cam.width
    j = pix % cam.width
    if level == 0:
        color[i, j] = tr.radiance
    else:
        wp.atomic_add(color, i, j, tr.radiance)


@wp.kernel(module="unique", module_options=KERNEL_OPTIONS)
def wavefront_shade(scene: SceneArgs, env: Environment, opts: RenderOptions, level: int, width: int,
                    opaque: HitQueue, counts: wp.array(dtype=wp.int32), color: wp.array2d(dtype=wp.vec3)):
    """Wavefront: shade the opaque hits of ``level`` (:func:`shade_surface_in`), add w L to their pixels."""
    k = wp.tid()
    if k >= wp.min(counts[COUNT_SHADE + level], opaque.o.shape[0]):
        return
    hit = Hit()
    hit.t = opaque.t[k]
    hit.normal = opaque.normal[k]
    d = opaque.d[k]
    p, n = opaque_point(opaque.o[k], d, hit)
    uv = opaque.uv[k]
    radiance = shade_surface_in(scene, env, opts, p, n, opaque.mesh[k], opaque.face[k], uv[0], uv[1],
                                opaque.flags[k] & 1)
    pix = opaque.pix[k]
    wp.atomic_add(color, pix // width, pix % width, wp.cw_mul(opaque.w[k], radiance))


class RenderKernels(NamedTuple):
    """The kernels of one water shading (:func:`render_kernels`); the wavefront's trace and
    shade kernels do not depend on it (``wavefront_trace``, ``wavefront_shade``)."""

    buffers: wp.Kernel
    color: wp.Kernel
    wavefront_water: wp.Kernel


@functools.cache
def render_kernels(params_type=None, sample_func=None):
    """The (buffers, colour) kernels for water shaded by ``sample_func`` (cached per pair).

    With a wave model (its ``Params`` struct and ``sample`` @wp.func), the shading normal at a
    water hit is the model's exact normal, N = wave_normal(sample(params, x0, t)), at the hit's
    rest point x0: the rest points of the hit triangle interpolated with the hit's
    barycentrics, x0 = (M (u r_0 + v r_1 + (1 - u - v) r_2))_xz with M the local-to-world
    matrix. Meshing, buoyancy and rendering thus evaluate the same @wp.func. Without one
    (``None, None``: static water) it is the interpolated vertex normal.

    The mesh is a chord of the model surface, so on coarse meshes (and at grazing angles) the
    interpolated x0 is not quite the rest point of the surface point the ray meets; high
    frequency waves then show the triangles as kinks. ``RenderOptions.wave_refine`` Newton
    steps correct it: with P(x0) = (x0, y0) + d(x0) and N its normal, the ray is cut with the
    tangent plane at P (q = o + d_ray N.(P - o) / N.d_ray), and x0 moves by
    J^-1 (q - P)_xz with J = I + [dd/dx, dd/dz]_xz the horizontal Jacobian (each step at most
    the hit triangle's longest edge). The normal is then the model's normal at the rest point
    of the ray's intersection with the model surface (to Newton accuracy).
    """
    if sample_func is None:
        params_type = NoWaveParams

        def shading_normal(scene: SceneArgs, wave: WaterWaveArgs, params: NoWaveParams, opts: RenderOptions,
                           hit: Hit, o: wp.vec3, d: wp.vec3) -> wp.vec3:
            return water_normal_at(scene, hit.face, hit.u, hit.v, hit.normal)

        key = "static"
    else:

        def shading_normal(scene: SceneArgs, wave: WaterWaveArgs, params: params_type, opts: RenderOptions,
                           hit: Hit, o: wp.vec3, d: wp.vec3) -> wp.vec3:
            i0 = scene.water_indices[3 * hit.face + 0]
            i1 = scene.water_indices[3 * hit.face + 1]
            i2 = scene.water_indices[3 * hit.face + 2]
            r0 = wp.transform_point(wave.local_to_world, wave.rest[i0])
            r1 = wp.transform_point(wave.local_to_world, wave.rest[i1])
            r2 = wp.transform_point(wave.local_to_world, wave.rest[i2])
            rw = hit.u * r0 + hit.v * r1 + (1.0 - hit.u - hit.v) * r2
            x0 = wp.vec2(rw[0], rw[2])
            s = sample_func(params, x0, wave.t)
            if opts.wave_refine > 0:
                # Newton steps towards the ray's intersection with the model surface itself:
                # intersect the ray with the tangent plane at P(x0), then solve J dx = (q - P)_xz
                reach = wp.max(wp.max(wp.length(r1 - r0), wp.length(r2 - r1)), wp.length(r0 - r2))
                going = int(1)
                for _it in range(opts.wave_refine):
                    if going != 0:
                        pnt = wp.vec3(x0[0], rw[1], x0[1]) + s.displacement
                        nrm = wave_normal(s)
                        den = wp.dot(nrm, d)
                        a = 1.0 + s.ddx[0]
                        b = s.ddz[0]
                        c = s.ddx[2]
                        e = 1.0 + s.ddz[2]
                        det = a * e - b * c
                        if wp.abs(den) < 1.0e-6 or wp.abs(det) < 1.0e-6:
                            going = 0
                        else:
                            q = o + d * (wp.dot(nrm, pnt - o) / den)
                            rx = q[0] - pnt[0]
                            rz = q[2] - pnt[2]
                            step = wp.vec2((e * rx - b * rz) / det, (a * rz - c * rx) / det)
                            length = wp.length(step)
                            if length > reach:  # stay near the hit triangle
                                step = step * (reach / length)
                            x0 = x0 + step
                            s = sample_func(params, x0, wave.t)
            return wave_normal(s)

        # a name stable across processes (Warp's kernel cache hashes it) and unique per model
        key = "".join(c if c.isalnum() else "_" for c in f"{sample_func.module.name}_{sample_func.key}")
    shading_normal.__name__ = f"water_shading_normal_{key}"
    shading_normal.__qualname__ = shading_normal.__name__
    shading_normal = wp.func(shading_normal)

    def render_buffers(
        cam: Camera,
        scene: SceneArgs,
        wave: WaterWaveArgs,
        params: params_type,
        env: Environment,
        opts: RenderOptions,
        tile_h: int,
        tile_w: int,
        scene_color: wp.array2d(dtype=wp.vec3),
        depth: wp.array2d(dtype=float),
        position: wp.array2d(dtype=wp.vec3),
        normal: wp.array2d(dtype=wp.vec3),
        material_id: wp.array2d(dtype=wp.int32),
        water_mask: wp.array2d(dtype=wp.int32),
        water_depth: wp.array2d(dtype=float),
        water_position: wp.array2d(dtype=wp.vec3),
        water_normal: wp.array2d(dtype=wp.vec3),
        water_fresnel: wp.array2d(dtype=float),
        water_refracted_position: wp.array2d(dtype=wp.vec3),
        water_refracted_distance: wp.array2d(dtype=float),
    ):
        """Per-pixel G-buffer of the primary ray: scene without water, and the water surface (a
        1-D launch in pixel tiles, :func:`~warpwater.render.camera.tile_pixel`)."""
        i, j = tile_pixel(wp.tid(), cam.width, tile_h, tile_w)
        if i >= cam.height or j >= cam.width:
            return
        o, d = camera_ray(cam, i, j)
        hs = trace_scene(scene, o, d, opts.max_distance)
        if hs.mesh >= 0:
            p = o + d * hs.t
            n = hs.normal
            if wp.dot(n, d) > 0.0:
                n = -n
            scene_color[i, j] = shade_surface(scene, env, opts, p, n, hs.mesh, hs.face, hs.u, hs.v)
            depth[i, j] = hs.t
            position[i, j] = p
            normal[i, j] = n
            material_id[i, j] = hs.mesh
        else:
            scene_color[i, j] = environment_lookup(env, d)
            depth[i, j] = wp.inf
            position[i, j] = wp.vec3(0.0)
            normal[i, j] = wp.vec3(0.0)
            material_id[i, j] = -1

        water_mask[i, j] = 0
        water_depth[i, j] = wp.inf
        water_position[i, j] = wp.vec3(0.0)
        water_normal[i, j] = wp.vec3(0.0)
        water_fresnel[i, j] = 0.0
        water_refracted_position[i, j] = wp.vec3(0.0)
        water_refracted_distance[i, j] = wp.inf
        hw = trace_water(scene, o, d, opts.max_distance)
        if hw.mesh >= 0:
            s = water_interface(scene, opts, o, d, hw, shading_normal(scene, wave, params, opts, hw, o, d))
            if hs.mesh < 0 or hw.t < hs.t:
                water_mask[i, j] = 1
            water_depth[i, j] = hw.t
            water_position[i, j] = s.p
            water_normal[i, j] = s.n_water
            water_fresnel[i, j] = s.fresnel
            if s.refract_ok != 0:
                hr = trace_scene(scene, offset_origin(s.p, -s.ng, opts.ray_epsilon), s.refracted, opts.max_distance)
                if hr.mesh >= 0:
                    water_refracted_position[i, j] = s.p + s.refracted * hr.t
                    water_refracted_distance[i, j] = hr.t

    def water_segment(scene: SceneArgs, wave: WaterWaveArgs, params: params_type, env: Environment,
                      env_reflected: Environment, opts: RenderOptions, o: wp.vec3, d: wp.vec3, w: wp.vec3,
                      flags: int, hw: Hit) -> Segment:
        """A path-tree node at the water: ray (o, d) with weight ``w`` (after the segment's
        attenuation) and ``flags`` meets the water at ``hw``: the sun lobe and foam (seen from
        above), then the split into refraction and reflection children, or, with no bounces
        left, their leaf estimates (``Segment.leaf``)."""
        seg = Segment()
        seg.count = 0
        bounces = flags >> 2
        radiance = wp.vec3(0.0)
        ww = w
        s = water_interface(scene, opts, o, d, hw, shading_normal(scene, wave, params, opts, hw, o, d))
        if s.entering != 0:
            # foam: a Lambertian layer covering a fraction phi of the surface seen from above
            phi = water_foam_at(scene, hw.face, hw.u, hw.v)
            if phi > 0.0:
                e = sun_in_air(scene, opts, s.p, s.n) + environment_irradiance(env, s.n) * opts.ambient
                radiance = radiance + wp.cw_mul(ww, wp.cw_mul(scene.foam_albedo, e)) * (phi / wp.pi)
                ww = ww * (1.0 - phi)
            if opts.reflection != 0:
                radiance = radiance + wp.cw_mul(ww, sun_specular(scene, opts, s.p, s.n, s.ng, -d))
        f = s.fresnel
        scale = (s.n1 / s.n2) * (s.n1 / s.n2)
        if opts.refraction != 0 and s.refract_ok != 0 and f < 1.0:
            seg.o0 = offset_origin(s.p, -s.ng, opts.ray_epsilon)
            seg.d0 = s.refracted
            seg.w0 = ww * ((1.0 - f) * scale)
            seg.f0 = pack_flags(s.entering, 1, bounces - 1)
            seg.count = 1
        if opts.reflection != 0 and f > 0.0:
            ro = offset_origin(s.p, s.ng, opts.ray_epsilon)
            rw = ww * f
            rf = pack_flags(1 - s.entering, 1 - s.entering, bounces - 1)
            if seg.count == 0:
                seg.o0 = ro
                seg.d0 = s.reflected
                seg.w0 = rw
                seg.f0 = rf
            else:
                seg.o1 = ro
                seg.d1 = s.reflected
                seg.w1 = rw
                seg.f1 = rf
            seg.count += 1
        seg.leaf = int(bounces <= 0)  # no bounces left: the children get their leaf estimate
        seg.radiance = radiance
        return seg

    water_segment.__name__ = f"water_segment_{key}"
    water_segment.__qualname__ = water_segment.__name__
    water_segment = wp.func(water_segment)

    def render_color(
        cam: Camera,
        scene: SceneArgs,
        wave: WaterWaveArgs,
        params: params_type,
        env: Environment,
        env_reflected: Environment,
        opts: RenderOptions,
        camera_medium: wp.array(dtype=wp.int32),
        color: wp.array2d(dtype=wp.vec3),
    ):
        """Linear radiance per pixel, one thread per pixel ("megakernel"): the path tree
        (:func:`trace_ray`, then ``water_segment`` or :func:`shade_surface_in`) walked depth
        first with an explicit stack."""
        i, j = wp.tid()
        o0, d0 = camera_ray(cam, i, j)
        st_o = stack_vec3()
        st_d = stack_vec3()
        st_w = stack_vec3()
        st_f = stack_int()
        st_o[0] = o0
        st_d[0] = d0
        st_w[0] = wp.vec3(1.0)
        st_f[0] = pack_flags(camera_medium[0], 1, opts.max_bounces)
        sp = int(1)
        radiance = wp.vec3(0.0)
        while sp > 0:
            sp -= 1
            o = st_o[sp]
            d = st_d[sp]
            flags = st_f[sp]
            tr = trace_ray(scene, opts, o, d, st_w[sp], flags)
            radiance = radiance + tr.radiance
            if tr.kind == TRACE_MISS:
                radiance = radiance + leaf_radiance(scene, env, env_reflected, flags & 2, d, tr.w)
            elif tr.kind == TRACE_OPAQUE:
                p, n = opaque_point(o, d, tr.hit)
                radiance = radiance + wp.cw_mul(tr.w, shade_surface_in(
                    scene, env, opts, p, n, tr.hit.mesh, tr.hit.face, tr.hit.u, tr.hit.v, flags & 1))
            elif tr.kind == TRACE_WATER:
                seg = water_segment(scene, wave, params, env, env_reflected, opts, o, d, tr.w, flags, tr.hit)
                radiance = radiance + seg.radiance
                for c in range(seg.count):
                    co, cd, cw, cf = segment_child(seg, c)
                    if seg.leaf != 0 or sp >= STACK_SIZE:
                        radiance = radiance + leaf_radiance(scene, env, env_reflected, cf, cd, cw)
                    else:
                        st_o[sp] = co
                        st_d[sp] = cd
                        st_w[sp] = cw
                        st_f[sp] = cf
                        sp += 1
        color[i, j] = radiance

    def wavefront_water(
        scene: SceneArgs,
        wave: WaterWaveArgs,
        params: params_type,
        env: Environment,
        env_reflected: Environment,
        opts: RenderOptions,
        level: int,
        width: int,
        hits: HitQueue,
        rays_out: RayQueue,
        counts: wp.array(dtype=wp.int32),
        color: wp.array2d(dtype=wp.vec3),
    ):
        """Wavefront: the water hits of ``level`` (``water_segment``; children go to level + 1)
        and the misses (the environment)."""
        k = wp.tid()
        if k >= wp.min(counts[COUNT_WATER + level], hits.o.shape[0]):
            return
        flags = hits.flags[k]
        pix = hits.pix[k]
        seg = Segment()
        if hits.mesh[k] < 0:
            # a miss, queued by wavefront_trace: one leaf "child", the environment along d
            seg.radiance = wp.vec3(0.0)
            seg.count = 1
            seg.leaf = 1
            seg.d0 = hits.d[k]
            seg.w0 = hits.w[k]
            seg.f0 = flags & 2
        else:
            hw = Hit()
            hw.t = hits.t[k]
            hw.mesh = 0
            hw.face = hits.face[k]
            uv = hits.uv[k]
            hw.u = uv[0]
            hw.v = uv[1]
            hw.normal = hits.normal[k]
            seg = water_segment(scene, wave, params, env, env_reflected, opts, hits.o[k], hits.d[k], hits.w[k],
                                flags, hw)
        radiance = seg.radiance
        for c in range(seg.count):
            co, cd, cw, cf = segment_child(seg, c)
            queued = bool(False)
            if seg.leaf == 0:
                queued = enqueue_ray(rays_out, counts, level + 1, co, cd, cw, cf, pix)
            if not queued:
                radiance = radiance + leaf_radiance(scene, env, env_reflected, cf, cd, cw)
        wp.atomic_add(color, pix // width, pix % width, radiance)

    return RenderKernels(
        wp.kernel(render_buffers, module="unique", module_options=KERNEL_OPTIONS),
        wp.kernel(render_color, module="unique", module_options=KERNEL_OPTIONS),
        wp.kernel(wavefront_water, module="unique", module_options=KERNEL_OPTIONS),
    )


@wp.kernel
def accumulate_face_normals(points: wp.array(dtype=wp.vec3), indices: wp.array(dtype=wp.int32),
                            normals: wp.array(dtype=wp.vec3)):
    """normals[v] += (p1 - p0) x (p2 - p0) for each face's vertices (area weighting)."""
    f = wp.tid()
    i0 = indices[3 * f + 0]
    i1 = indices[3 * f + 1]
    i2 = indices[3 * f + 2]
    n = wp.cross(points[i1] - points[i0], points[i2] - points[i0])
    wp.atomic_add(normals, i0, n)
    wp.atomic_add(normals, i1, n)
    wp.atomic_add(normals, i2, n)


@wp.kernel
def normalize_normals(normals: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    n = normals[i]
    length = wp.length(n)
    if length > 1.0e-20:
        normals[i] = n / length
    else:
        normals[i] = wp.vec3(0.0, 1.0, 0.0)


def compute_vertex_normals(mesh: wp.Mesh, out: wp.array | None = None) -> wp.array:
    """Area-weighted vertex normals of ``mesh`` (orientation from the winding: counter-clockwise
    seen from the side the normal points to). Writes into ``out`` if given; no host readback."""
    device = mesh.points.device
    n_points = mesh.points.shape[0]
    if out is None:
        out = wp.zeros(n_points, dtype=wp.vec3, device=device)
    else:
        out.zero_()
    n_faces = mesh.indices.shape[0] // 3
    wp.launch(accumulate_face_normals, dim=n_faces, inputs=[mesh.points, mesh.indices, out], device=device)
    wp.launch(normalize_normals, dim=n_points, inputs=[out], device=device)
    return out


# --------------------------------------------------------------------------------------------
# host-side scene description


@dataclass
class Material:
    """Lambertian material: linear-RGB ``diffuse`` albedo, ``emissive`` radiance [relative units].

    ``face_diffuse`` (optional, (F, 3)) overrides the albedo per triangle (e.g. a checkerboard,
    or USD ``displayColor`` with uniform interpolation). ``diffuse_texture`` /
    ``emissive_texture`` (:class:`~warpwater.render.texture.Texture`) override the albedo /
    emission, looked up at texture coordinates interpolated from ``face_uv`` ((F, 3, 2): the
    (s, t) of each triangle corner, USD convention, (0, 0) = bottom-left of the image).
    """

    diffuse: tuple = (0.8, 0.8, 0.8)
    emissive: tuple = (0.0, 0.0, 0.0)
    face_diffuse: np.ndarray | None = None
    diffuse_texture: Texture | None = None
    emissive_texture: Texture | None = None
    face_uv: np.ndarray | None = None

    def __post_init__(self):
        self.diffuse = _vec3("material diffuse", self.diffuse, nonneg=True)
        self.emissive = _vec3("material emissive", self.emissive, nonneg=True)
        if self.face_diffuse is not None:
            fd = check_positive("material face_diffuse", self.face_diffuse, allow_zero=True)
            if fd.ndim != 2 or fd.shape[1] != 3:
                raise WarpwaterError(f"material face_diffuse must have shape (F, 3), got {fd.shape}")
            self.face_diffuse = fd
        for name in ("diffuse_texture", "emissive_texture"):
            tex = getattr(self, name)
            if tex is not None and not isinstance(tex, Texture):
                raise WarpwaterError(f"material {name} must be a Texture or None, got {type(tex).__name__}")
        if self.face_uv is not None:
            uv = check_finite("material face_uv", self.face_uv)
            if uv.ndim != 3 or uv.shape[1:] != (3, 2):
                raise WarpwaterError(f"material face_uv must have shape (F, 3, 2), got {uv.shape}")
            self.face_uv = uv
        elif self.diffuse_texture is not None or self.emissive_texture is not None:
            raise WarpwaterError("a textured material needs face_uv (F, 3, 2) texture coordinates, got None")


@dataclass
class SceneMesh:
    """An opaque triangle mesh in world space [m] and its material."""

    mesh: wp.Mesh
    material: Material = field(default_factory=Material)
    name: str = ""


@dataclass
class RenderWater:
    """The water surface and the water's optics.

    Attributes:
        mesh: ``wp.Mesh`` of the surface [m]; update ``mesh.points`` and call ``mesh.refit()``
            between renders.
        normals: per-vertex unit normals pointing out of the water (vec3, one per point); None
            computes area-weighted normals from the mesh every render (winding must be
            counter-clockwise seen from above).
        ior: refractive index of the water.
        absorption: Beer-Lambert sigma_a per RGB channel [1/m]; the default is roughly pure
            water at 600/550/460 nm (Pope & Fry 1997).
        scatter_color: in-scattered radiance of an infinitely deep water column (linear RGB).
        roughness: perceptual roughness of the sun's specular lobe (alpha = roughness^2).
        model: the :class:`~warpwater.waves.WaveModel` that displaced the mesh, or None. With a
            model, shading normals are evaluated per hit from the model (see
            :func:`render_kernels`) at ``time``, from ``rest`` (one rest point per mesh vertex, in
            the frame of ``local_to_world``); ``normals`` are then used only to tell the two
            sides apart. Update ``time`` with the mesh.
        rest: wp.array of vec3 rest points (required with ``model``).
        local_to_world: 4x4 matrix of ``rest``'s frame, USD/Gf row-vector convention
            (p_world = [p, 1] M); None = identity.
        time: wave time t [s] of the current mesh.
        foam: per-vertex foam coverage in [0, 1] (float, one per point), e.g. a spectral ocean
            surface's ``WaterSurface.foam``; foam is shaded as a Lambertian layer of
            ``foam_albedo`` covering that fraction of the surface seen from above. None: no foam.
    """

    mesh: wp.Mesh
    normals: wp.array | None = None
    ior: float = WATER_IOR
    absorption: tuple = (0.22, 0.057, 0.010)
    scatter_color: tuple = (0.002, 0.012, 0.022)
    roughness: float = 0.1
    model: WaveModel | None = None
    rest: wp.array | None = None
    local_to_world: np.ndarray | None = None
    time: float = 0.0
    foam: wp.array | None = None
    foam_albedo: tuple = (0.8, 0.82, 0.84)

    def __post_init__(self):
        self.ior = float(check_range("water ior", self.ior, 1.0, 3.0, lo_open=True))
        self.foam_albedo = _vec3("water foam_albedo", self.foam_albedo, nonneg=True)
        self.absorption = _vec3("water absorption", self.absorption, nonneg=True)
        self.scatter_color = _vec3("water scatter_color", self.scatter_color, nonneg=True)
        self.roughness = float(check_range("water roughness", self.roughness, 0.0, 1.0))
        if self.normals is not None:
            if not isinstance(self.normals, wp.array) or self.normals.dtype != wp.vec3:
                raise WarpwaterError(f"water normals must be a wp.array of vec3, got {type(self.normals).__name__}")
            if self.normals.shape[0] != self.mesh.points.shape[0]:
                raise WarpwaterError(f"water normals must have one entry per mesh point "
                                     f"({self.mesh.points.shape[0]}), got {self.normals.shape[0]}")
        if self.model is not None:
            if not isinstance(self.model, WaveModel):
                raise WarpwaterError(f"water model must be a WaveModel or None, got {type(self.model).__name__}")
            if not isinstance(self.rest, wp.array) or self.rest.dtype != wp.vec3 or \
                    self.rest.shape[0] != self.mesh.points.shape[0]:
                raise WarpwaterError(f"water rest must be a wp.array of vec3 with one rest point per mesh point "
                                     f"({self.mesh.points.shape[0]}) when a wave model is given, got {self.rest!r}")
        m = np.eye(4) if self.local_to_world is None else check_finite("water local_to_world", self.local_to_world)
        if m.shape != (4, 4):
            raise WarpwaterError(f"water local_to_world must be 4x4, got shape {m.shape}")
        self.local_to_world = m
        self.time = float(check_finite("water time", self.time))
        self._auto_normals = None


@dataclass
class RenderScene:
    """Everything :meth:`Renderer.render` draws. ``meshes`` items may be (wp.Mesh, Material) pairs.

    Material arrays are uploaded once per device; call :meth:`notify_materials_changed` after
    editing ``meshes``. Water points, water normals and the sun are read every render.
    """

    meshes: list = field(default_factory=list)
    water: RenderWater | None = None
    sun: Sun = field(default_factory=Sun)
    environment: EnvironmentMap | None = None

    def __post_init__(self):
        items = []
        for k, m in enumerate(self.meshes):
            if isinstance(m, SceneMesh):
                items.append(m)
            elif isinstance(m, tuple) and len(m) == 2:
                items.append(SceneMesh(m[0], m[1]))
            else:
                raise WarpwaterError(f"meshes[{k}] must be a SceneMesh or a (wp.Mesh, Material) pair, got {m!r}")
            if not isinstance(items[-1].mesh, wp.Mesh):
                raise WarpwaterError(f"meshes[{k}].mesh must be a wp.Mesh, got {type(items[-1].mesh).__name__}")
            fd = items[-1].material.face_diffuse
            n_faces = items[-1].mesh.indices.shape[0] // 3
            if fd is not None and fd.shape[0] != n_faces:
                raise WarpwaterError(f"meshes[{k}] face_diffuse has {fd.shape[0]} rows; the mesh has {n_faces} faces")
            uv = items[-1].material.face_uv
            if uv is not None and uv.shape[0] != n_faces:
                raise WarpwaterError(f"meshes[{k}] face_uv has {uv.shape[0]} rows; the mesh has {n_faces} faces")
        self.meshes = items
        if not isinstance(self.sun, Sun):
            raise WarpwaterError(f"sun must be a Sun, got {type(self.sun).__name__}")
        self._cache: dict[str, dict] = {}

    def notify_materials_changed(self):
        self._cache.clear()

    def _material_arrays(self, device) -> dict:
        key = str(device)
        if key not in self._cache:
            diffuse = np.array([m.material.diffuse for m in self.meshes] or [(0.0, 0.0, 0.0)], dtype=np.float32)
            emissive = np.array([m.material.emissive for m in self.meshes] or [(0.0, 0.0, 0.0)], dtype=np.float32)
            offsets, faces, total = [], [], 0
            for m in self.meshes:
                if m.material.face_diffuse is None:
                    offsets.append(-1)
                else:
                    offsets.append(total)
                    faces.append(m.material.face_diffuse)
                    total += m.material.face_diffuse.shape[0]
            face_diffuse = np.concatenate(faces).astype(np.float32) if faces else np.zeros((1, 3), np.float32)
            ids = np.array([m.mesh.id for m in self.meshes] or [0], dtype=np.uint64)
            # corner uvs and textures, concatenated
            uv_offsets, uvs, n_uv = [], [], 0
            tex_index, textures = {}, []
            diffuse_tex, emissive_tex = [], []

            def texture_id(tex):
                if tex is None:
                    return -1
                if id(tex) not in tex_index:
                    tex_index[id(tex)] = len(textures)
                    textures.append(tex)
                return tex_index[id(tex)]

            for m in self.meshes:
                mat = m.material
                if mat.face_uv is None:
                    uv_offsets.append(-1)
                else:
                    uv_offsets.append(n_uv)
                    uvs.append(mat.face_uv.reshape(-1, 2))
                    n_uv += uvs[-1].shape[0]
                diffuse_tex.append(texture_id(mat.diffuse_texture))
                emissive_tex.append(texture_id(mat.emissive_texture))
            info, texels, n_texels = [], [], 0
            for tex in textures:
                h, w = tex.image.shape[:2]
                info.append((n_texels, w, h, tex.wrap_code))
                texels.append(tex.image.reshape(-1, 3))
                n_texels += h * w
            corner_uv = np.concatenate(uvs).astype(np.float32) if uvs else np.zeros((1, 2), np.float32)
            texels = np.concatenate(texels).astype(np.float32) if texels else np.zeros((1, 3), np.float32)

            def i32(values):
                return wp.array(np.array(values or [-1], dtype=np.int32), dtype=wp.int32, device=device)

            self._cache[key] = {
                "uv_offset": i32(uv_offsets),
                "corner_uv": wp.array(corner_uv, dtype=wp.vec2, device=device),
                "diffuse_tex": i32(diffuse_tex),
                "emissive_tex": i32(emissive_tex),
                "tex_info": wp.array(np.array(info or [(0, 1, 1, 0)], dtype=np.int32), dtype=wp.vec4i, device=device),
                "tex_scale": wp.array(np.array([t.scale for t in textures] or [(1.0, 1.0, 1.0)], np.float32),
                                      dtype=wp.vec3, device=device),
                "tex_bias": wp.array(np.array([t.bias for t in textures] or [(0.0, 0.0, 0.0)], np.float32),
                                     dtype=wp.vec3, device=device),
                "texels": wp.array(texels, dtype=wp.vec3, device=device),
                "dummy_rest": wp.zeros(1, dtype=wp.vec3, device=device),
                "ids": wp.array(ids, dtype=wp.uint64, device=device),
                "diffuse": wp.array(diffuse, dtype=wp.vec3, device=device),
                "emissive": wp.array(emissive, dtype=wp.vec3, device=device),
                "offset": wp.array(np.array(offsets or [-1], dtype=np.int32), dtype=wp.int32, device=device),
                "face_diffuse": wp.array(face_diffuse, dtype=wp.vec3, device=device),
                "dummy_indices": wp.zeros(3, dtype=wp.int32, device=device),
                "dummy_normals": wp.zeros(1, dtype=wp.vec3, device=device),
                "dummy_foam": wp.zeros(1, dtype=float, device=device),
            }
        return self._cache[key]

    def device_args(self, device) -> SceneArgs:
        """Assemble the :class:`SceneArgs` struct on ``device`` (no host readback)."""
        for k, m in enumerate(self.meshes):
            if m.mesh.points.device != device:
                raise WarpwaterError(f"meshes[{k}] lives on {m.mesh.points.device}, the renderer on {device}; "
                                     f"build the mesh with device={device!s}")
        arrays = self._material_arrays(device)
        a = SceneArgs()
        a.mesh_ids = arrays["ids"]
        a.mesh_diffuse = arrays["diffuse"]
        a.mesh_emissive = arrays["emissive"]
        a.mesh_face_offset = arrays["offset"]
        a.face_diffuse = arrays["face_diffuse"]
        a.mesh_uv_offset = arrays["uv_offset"]
        a.corner_uv = arrays["corner_uv"]
        a.mesh_diffuse_tex = arrays["diffuse_tex"]
        a.mesh_emissive_tex = arrays["emissive_tex"]
        a.tex_info = arrays["tex_info"]
        a.tex_scale = arrays["tex_scale"]
        a.tex_bias = arrays["tex_bias"]
        a.texels = arrays["texels"]
        a.mesh_count = len(self.meshes)
        water = self.water
        if water is not None:
            if water.mesh.points.device != device:
                raise WarpwaterError(f"the water mesh lives on {water.mesh.points.device}, the renderer on {device}")
            normals = water.normals
            if normals is None:
                water._auto_normals = compute_vertex_normals(water.mesh, water._auto_normals)
                normals = water._auto_normals
            a.has_water = 1
            a.water_id = water.mesh.id
            a.water_indices = water.mesh.indices
            a.water_normals = normals
            if water.foam is not None:
                if water.foam.shape[0] != water.mesh.points.shape[0] or water.foam.device != device:
                    raise WarpwaterError(f"water foam must hold one float per mesh point ({water.mesh.points.shape[0]}) "
                                         f"on {device}, got shape {water.foam.shape} on {water.foam.device}")
                a.water_foam = water.foam
                a.has_foam = 1
            else:
                a.water_foam = arrays["dummy_foam"]
                a.has_foam = 0
            a.foam_albedo = wp.vec3(*water.foam_albedo)
            a.water_ior = water.ior
            a.water_absorption = wp.vec3(*water.absorption)
            a.water_scatter = wp.vec3(*water.scatter_color)
            a.water_roughness = water.roughness
        else:
            a.has_water = 0
            a.water_id = wp.uint64(0)
            a.water_indices = arrays["dummy_indices"]
            a.water_normals = arrays["dummy_normals"]
            a.water_foam = arrays["dummy_foam"]
            a.has_foam = 0
            a.foam_albedo = wp.vec3(0.0)
            a.water_ior = WATER_IOR
            a.water_absorption = wp.vec3(0.0)
            a.water_scatter = wp.vec3(0.0)
            a.water_roughness = 0.1
        a.sun_direction = wp.vec3(*self.sun.direction)
        a.sun_irradiance = wp.vec3(*self.sun.irradiance)
        a.sun_angular_radius = self.sun.angular_radius
        return a

    def wave_args(self, device, wave_normals: bool = True):
        """(kernels, WaterWaveArgs, params) for the water's shading normals on ``device``.

        Per-pixel wave normals when the water has a model and ``wave_normals``; else the
        static (interpolated vertex normal) kernels.
        """
        arrays = self._material_arrays(device)
        w = WaterWaveArgs()
        w.rest = arrays["dummy_rest"]
        w.local_to_world = wp.mat44(*np.eye(4, dtype=np.float32).ravel())
        w.t = 0.0
        water = self.water
        if water is None or water.model is None or not wave_normals:
            p = NoWaveParams()
            p.unused = 0
            return render_kernels(None, None), w, p
        if water.rest.device != device:
            raise WarpwaterError(f"the water rest points live on {water.rest.device}, the renderer on {device}")
        w.rest = water.rest
        # Gf matrices are row-vector (p M); Warp's transform_point is column-vector (M p)
        w.local_to_world = wp.mat44(*np.asarray(water.local_to_world, np.float64).T.astype(np.float32).ravel())
        model = water.model
        w.t = model.kernel_time(water.time, device)  # local time; the model's phases are re-anchored
        return render_kernels(model.Params, model.sample), w, model.params(device)


# --------------------------------------------------------------------------------------------
# renderer


class Renderer:
    """Ray-traced water renderer with fixed image size and device.

    Args:
        width: image width W [pixels].
        height: image height H [pixels].
        device: Warp device (None: current).
        fresnel: "exact" (unpolarised dielectric Fresnel) or "schlick" (eq. 1-2 of the survey).
        specular: sun lobe "ggx", "blinn_phong" (eq. 3, energy-normalised) or "none".
        max_bounces: water-surface interactions per path, 0..7 (0: the primary water hit is
            estimated from the environment / in-scatter colour).
        reflection: trace reflection rays and add the sun's specular lobe.
        refraction: trace refraction rays.
        shadows: trace shadow rays to the sun.
        shininess: Blinn-Phong exponent p; None derives it from the water roughness,
            p = 2 / alpha^2 - 2.
        ambient: scale of the environment's irradiance on diffuse surfaces.
        ray_epsilon: relative origin offset of secondary rays, eps (1 + max |p_k|) [m].
        max_distance: ray length limit [m].
        wave_normals: shade water that has a wave model with the model's normal at each hit's
            rest point (per pixel); False uses the interpolated vertex normals.
        wave_refine: Newton steps (0..8) that move that rest point from the mesh hit towards
            the ray's intersection with the model's own surface (see :func:`render_kernels`);
            0 evaluates the normal at the rest point interpolated on the hit triangle.
        schedule: colour-pass schedule, "megakernel", "wavefront" or "auto" (wavefront on CUDA,
            megakernel on the CPU; see ``SCHEDULES``). Both trace the same path tree with the
            same device functions; the wavefront sums a pixel's contributions with atomic adds,
            so on a GPU the last bits of a pixel may vary run to run.
    """

    def __init__(self, width: int, height: int, device=None, *, fresnel: str = "exact", specular: str = "ggx",
                 max_bounces: int = 2, reflection: bool = True, refraction: bool = True, shadows: bool = True,
                 shininess: float | None = None, ambient: float = 1.0, ray_epsilon: float = 2.0e-5,
                 max_distance: float = 1.0e6, wave_normals: bool = True, wave_refine: int = 2,
                 schedule: str = "auto"):
        self.device = resolve_device(device)
        check_choice("schedule", schedule, SCHEDULES)
        if schedule == "auto":
            schedule = "wavefront" if self.device.is_cuda else "megakernel"
        self.schedule = schedule
        """The colour pass's schedule ("megakernel" or "wavefront"; "auto" was resolved per device)."""
        self._wavefront = None
        self.width = check_int("width", width, 1, 1 << 15)
        self.height = check_int("height", height, 1, 1 << 15)
        opts = RenderOptions()
        opts.fresnel = FRESNEL_MODES[check_choice("fresnel", fresnel, FRESNEL_MODES)]
        opts.specular = SPECULAR_MODES[check_choice("specular", specular, SPECULAR_MODES)]
        opts.shininess = -1.0 if shininess is None else float(check_positive("shininess", shininess, allow_zero=True))
        opts.max_bounces = check_int("max_bounces", max_bounces, 0, MAX_BOUNCES_LIMIT)
        opts.reflection = int(bool(reflection))
        opts.refraction = int(bool(refraction))
        opts.shadows = int(bool(shadows))
        opts.ambient = float(check_positive("ambient", ambient, allow_zero=True))
        opts.ray_epsilon = float(check_range("ray_epsilon", ray_epsilon, 0.0, 1.0e-2, lo_open=True))
        opts.max_distance = float(check_range("max_distance", max_distance, 0.0, 1.0e30, lo_open=True))
        opts.wave_refine = check_int("wave_refine", wave_refine, 0, 8)
        self.options = opts
        self.wave_normals = bool(wave_normals)
        shape = (self.height, self.width)
        dev = self.device
        self.buffers: dict[str, wp.array] = {
            "color": wp.zeros(shape, dtype=wp.vec3, device=dev),
            "scene_color": wp.zeros(shape, dtype=wp.vec3, device=dev),
            "depth": wp.zeros(shape, dtype=float, device=dev),
            "position": wp.zeros(shape, dtype=wp.vec3, device=dev),
            "normal": wp.zeros(shape, dtype=wp.vec3, device=dev),
            "material_id": wp.zeros(shape, dtype=wp.int32, device=dev),
            "water_mask": wp.zeros(shape, dtype=wp.int32, device=dev),
            "water_depth": wp.zeros(shape, dtype=float, device=dev),
            "water_position": wp.zeros(shape, dtype=wp.vec3, device=dev),
            "water_normal": wp.zeros(shape, dtype=wp.vec3, device=dev),
            "water_fresnel": wp.zeros(shape, dtype=float, device=dev),
            "water_refracted_position": wp.zeros(shape, dtype=wp.vec3, device=dev),
            "water_refracted_distance": wp.zeros(shape, dtype=float, device=dev),
        }
        """Output arrays, reused by every :meth:`render` (copy them to keep a frame)."""
        self._camera_medium = wp.zeros(1, dtype=wp.int32, device=dev)

    def _wavefront_queues(self):
        """(two RayQueues, water HitQueue, opaque HitQueue, counters) of the wavefront schedule,
        allocated on first use."""
        if self._wavefront is None:
            pixels = self.width * self.height
            cap = max(1, int(WAVEFRONT_QUEUE_FACTOR * pixels))
            dev = self.device

            def arrays(struct, fields, n):
                for name, dtype in fields:
                    setattr(struct, name, wp.empty(n, dtype=dtype, device=dev))
                return struct

            ray = [("o", wp.vec3), ("d", wp.vec3), ("w", wp.vec3), ("pix", wp.int32), ("flags", wp.int32)]
            hit = ray + [("t", float), ("mesh", wp.int32), ("face", wp.int32), ("uv", wp.vec2), ("normal", wp.vec3)]
            self._wavefront = ((arrays(RayQueue(), ray, cap), arrays(RayQueue(), ray, cap)),
                               arrays(HitQueue(), hit, max(cap, pixels)), arrays(HitQueue(), hit, max(cap, pixels)),
                               wp.zeros(3 * COUNT_LEVELS + 1, dtype=wp.int32, device=dev))
        return self._wavefront

    def queue_overflow(self) -> int:
        """Rays (and opaque hits) the last wavefront frame could not queue (they got their leaf
        estimate instead); 0 for the megakernel schedule. Reads one counter back from the device."""
        if self._wavefront is None:
            return 0
        return int(self._wavefront[3].numpy()[COUNT_OVERFLOW])

    def render(self, scene: RenderScene, camera: Camera, camera_in_water: bool | None = None,
               buffers: bool = True) -> dict[str, wp.array]:
        """Render ``scene`` from ``camera``; returns :attr:`buffers` (device arrays, no readback).

        ``camera_in_water`` None decides per frame on the device (an upward ray from the camera
        meets the underside of the water mesh); True/False forces it. ``buffers=False`` skips
        the buffers pass (the G-buffer the screen-space passes read): only ``color`` is
        written, the other arrays keep their previous contents; the colour is the same.
        """
        if not isinstance(scene, RenderScene):
            raise WarpwaterError(f"scene must be a RenderScene, got {type(scene).__name__}")
        if not hasattr(camera, "tan_half_fov_x"):
            raise WarpwaterError(f"camera must be a Camera struct (make_camera), got {type(camera).__name__}")
        if camera.width != self.width or camera.height != self.height:
            raise WarpwaterError(f"camera is {camera.width}x{camera.height} pixels, the renderer "
                                 f"{self.width}x{self.height}; build both with the same size")
        if scene.environment is None:
            raise WarpwaterError("scene.environment must be an EnvironmentMap, got None "
                                 "(use EnvironmentMap.daylight(sun) or EnvironmentMap.constant())")
        if scene.environment.device != self.device:
            raise WarpwaterError(f"scene.environment lives on {scene.environment.device}, the renderer on {self.device}")
        dev = self.device
        args = scene.device_args(dev)
        kernels, wave, params = scene.wave_args(dev, self.wave_normals)
        env = scene.environment.struct(True)
        env_reflected = scene.environment.struct(False)
        b = self.buffers
        shape = (self.height, self.width)
        if camera_in_water is None:
            wp.launch(classify_camera_medium, dim=1, device=dev,
                      inputs=[args, camera.position, self.options.max_distance], outputs=[self._camera_medium])
        else:
            self._camera_medium.fill_(int(bool(camera_in_water)))
        if buffers:
            if dev.is_cuda and BUFFERS_BLOCK_DIM > 256 and (BUFFERS_MAX_REGISTERS or 256) * BUFFERS_BLOCK_DIM > 65536:
                raise WarpwaterError(f"BUFFERS_BLOCK_DIM {BUFFERS_BLOCK_DIM} needs BUFFERS_MAX_REGISTERS <= "
                                     f"{65536 // BUFFERS_BLOCK_DIM} (an SM holds 65536 registers), got "
                                     f"{BUFFERS_MAX_REGISTERS}")
            th, tw = BUFFERS_TILE
            wp.launch(with_max_registers(kernels.buffers, BUFFERS_MAX_REGISTERS, dev),
                      dim=tile_launch_size(*shape, th, tw), device=dev, block_dim=BUFFERS_BLOCK_DIM,
                      inputs=[camera, args, wave, params, env, self.options, th, tw],
                      outputs=[b["scene_color"], b["depth"], b["position"], b["normal"], b["material_id"],
                               b["water_mask"], b["water_depth"], b["water_position"], b["water_normal"],
                               b["water_fresnel"], b["water_refracted_position"], b["water_refracted_distance"]])
        common = [args, wave, params, env, env_reflected, self.options]
        if self.schedule == "megakernel":
            wp.launch(kernels.color, dim=shape, device=dev, inputs=[camera, *common, self._camera_medium],
                      outputs=[b["color"]])
            return b
        queues, water, opaque, counts = self._wavefront_queues()
        counts.zero_()
        pixels = shape[0] * shape[1]
        hit_cap = water.o.shape[0]
        bd = WAVEFRONT_BLOCK_DIM
        k_trace, k_water, k_shade = (with_max_registers(k, WAVEFRONT_MAX_REGISTERS, dev)
                                     for k in (wavefront_trace, kernels.wavefront_water, wavefront_shade))
        th, tw = WAVEFRONT_TILE
        for level in range(self.options.max_bounces + 1):
            rays = queues[level % 2]
            wp.launch(k_trace, dim=tile_launch_size(*shape, th, tw) if level == 0 else rays.o.shape[0], device=dev,
                      block_dim=bd, inputs=[camera, args, self.options, self._camera_medium, level, th, tw, rays,
                                            water, opaque, counts], outputs=[b["color"]])
            wp.launch(k_water, dim=pixels if level == 0 else hit_cap, device=dev, block_dim=bd,
                      inputs=[*common, level, self.width, water, queues[(level + 1) % 2], counts], outputs=[b["color"]])
            wp.launch(k_shade, dim=pixels if level == 0 else hit_cap, device=dev, block_dim=bd,
                      inputs=[args, env, self.options, level, self.width, opaque, counts], outputs=[b["color"]])
        return b
