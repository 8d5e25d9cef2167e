"""Shading functions of the ray tracer: surface albedo and emission (constant, per face or
textured), the sun's irradiance in air and through the water, diffuse shading of opaque points
and the sun's specular lobe on the water (survey II.E).

Diffuse: L = emissive + albedo / pi (E_sun + E_ambient), the ambient scaled by exp(-sigma_a h)
under a water column h; under water the sun is refracted through a flat interface
(:func:`sun_under_water`). Specular: GGX or normalised Blinn-Phong with the chosen Fresnel
(:func:`sun_specular`).
"""

import warp as wp

from ..core import KERNEL_OPTIONS
from .environment import Environment, environment_irradiance, environment_lookup
from .optics import GGX_MIN_ALPHA, beer_lambert, blinn_phong, ggx_specular
from .scene_args import SPECULAR_BLINN_PHONG, SPECULAR_GGX, Hit, RenderOptions, SceneArgs
from .texture import sample_texture
from .tracing import fresnel_mode, occluded, offset_origin, trace_water, water_geometric_normal

wp.set_module_options(KERNEL_OPTIONS)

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

