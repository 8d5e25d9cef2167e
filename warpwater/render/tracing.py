"""Ray queries of the ray tracer against the opaque meshes and the water mesh, and the water
interface a ray meets there (Fresnel, mirror reflection, Snell refraction; survey II.E).

:func:`water_interface` adapts the directions where the shading normal and the mesh disagree
(``SHADING_MIN_COS``); whether the camera is under water is decided per frame by
:func:`~warpwater.render.volume.prepare_volume` (an upward ray meets the underside of the water mesh).
"""

import warp as wp

from ..core import KERNEL_OPTIONS
from .optics import fresnel_dielectric, fresnel_schlick, reflect, refract
from .scene_args import FRESNEL_SCHLICK, Hit, Interface, RenderOptions, SceneArgs

wp.set_module_options(KERNEL_OPTIONS)

SELF_HIT = wp.constant(2.0e-5)
"""Water hits nearer than SELF_HIT (1 + triangle size) [m] are the surface a ray leaves (:func:`trace_water_leaving`)."""

DRY_SKIPS = wp.constant(8)
"""Water hits inside dry volumes one ray passes at most (hull masking)."""

SHADING_MIN_COS = wp.constant(1.0e-3)
"""Smallest cosine between a ray and the shading normal / the triangle plane after adaptation."""


@wp.func
def offset_origin(p: wp.vec3, side: wp.vec3, eps: float) -> wp.vec3:
    """Move a surface point off the surface towards ``side``: p + side * eps (1 + max |p_k|)."""
    m = wp.max(wp.max(wp.abs(p[0]), wp.abs(p[1])), wp.abs(p[2]))
    return p + side * (eps * (1.0 + m))


@wp.func
def water_face_size(scene: SceneArgs, face: int) -> float:
    """Longest edge of water triangle ``face`` [m]."""
    pts = wp.mesh_get(scene.water_id).points
    a = pts[scene.water_indices[3 * face + 0]]
    b = pts[scene.water_indices[3 * face + 1]]
    c = pts[scene.water_indices[3 * face + 2]]
    return wp.max(wp.max(wp.length(b - a), wp.length(c - b)), wp.length(a - c))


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
def inside_dry_volume(scene: SceneArgs, p: wp.vec3) -> bool:
    """True if ``p`` lies inside any dry volume (ray-parity sign of its closed mesh, 3 rays;
    a point farther than the volume's reach from its faces is outside)."""
    for k in range(scene.dry_count):
        q = wp.mesh_query_point_sign_parity(scene.dry_ids[k], p, scene.dry_reach[k], 3, 0.1)
        if q.result:
            if q.sign < 0.0:
                return True
    return False


@wp.func
def trace_water_dry(scene: SceneArgs, o: wp.vec3, d: wp.vec3, tmax: float, h: Hit) -> Hit:
    """:func:`trace_water`'s hit ``h`` with the water surface inside dry volumes removed: a hit
    inside one is passed and the ray goes on (at most DRY_SKIPS times; then: no water hit)."""
    for _k in range(DRY_SKIPS):
        if not inside_dry_volume(scene, o + d * h.t):
            return h
        start = h.t + SELF_HIT * (1.0 + water_face_size(scene, h.face))
        h.mesh = -1
        h.face = -1
        if start >= tmax:
            h.t = tmax
            return h
        q = wp.mesh_query_ray(scene.water_id, o + d * start, d, tmax - start)
        if not q.result:
            h.t = tmax
            return h
        h.t = start + q.t
        h.mesh = 0
        h.face = q.face
        h.u = q.u
        h.v = q.v
        h.normal = q.normal
    h.t = tmax
    h.mesh = -1
    h.face = -1
    return h


@wp.func
def trace_water(scene: SceneArgs, o: wp.vec3, d: wp.vec3, tmax: float) -> Hit:
    """Closest hit of ray o + t d on the water mesh (mesh = 0 on a hit, -1 otherwise), outside
    the dry volumes (:func:`trace_water_dry`; none: the plain closest hit)."""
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
            if scene.dry_count > 0:
                h = trace_water_dry(scene, o, d, tmax, h)
    return h


@wp.func
def trace_water_leaving(scene: SceneArgs, o: wp.vec3, d: wp.vec3, tmax: float) -> Hit:
    """:func:`trace_water` for a ray that leaves the water surface (from :func:`offset_origin`).

    A hit nearer than SELF_HIT (1 + the triangle's longest edge) is the surface it leaves (a
    ray-triangle test errs by float32 rounding of the triangle's own coordinates, so an offset
    ray can meet a large triangle, a two-triangle lake, again): the query restarts beyond it."""
    h = trace_water(scene, o, d, tmax)
    if h.mesh >= 0:
        skip = SELF_HIT * (1.0 + water_face_size(scene, h.face))
        if h.t < skip:
            h = trace_water(scene, o + d * skip, d, tmax - skip)
            h.t = h.t + skip
    return h


@wp.func
def first_hit(scene: SceneArgs, opts: RenderOptions, o: wp.vec3, d: wp.vec3, leaving: int):
    """(hw, hs, t): ray (o, d)'s water hit (mesh -1 when an opaque hit is nearer), its opaque hit
    and the distance t to the nearer of them (1e30: none). ``leaving`` 1: the ray leaves the
    water surface (:func:`trace_water_leaving`). The water is traced first, so an opaque mesh
    behind it (the floor under it) is culled by t."""
    hw = Hit()
    if leaving != 0:
        hw = trace_water_leaving(scene, o, d, opts.max_distance)
    else:
        hw = trace_water(scene, o, d, opts.max_distance)
    hs = trace_scene(scene, o, d, hw.t)
    t = float(1.0e30)
    if hs.mesh >= 0:
        hw.mesh = -1  # the opaque hit is nearer
        t = hs.t
    elif hw.mesh >= 0:
        t = hw.t
    return hw, hs, t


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
