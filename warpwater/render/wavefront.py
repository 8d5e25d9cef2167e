"""Path-tree nodes of the ray tracer's colour pass and the wavefront schedule's queues and kernels.

A ray goes to its first hit (:func:`trace_ray`: Beer-Lambert attenuation and in-scatter under
water); a water hit becomes a :class:`Segment` with up to two children (``water_segment`` in
:func:`~warpwater.render.render_passes.render_kernels`), a ray not traced further gets its
:func:`leaf_radiance`. The wavefront schedule runs one launch per tree level over
:class:`RayQueue` / :class:`HitQueue` (``wavefront_trace``, ``wavefront_water``,
``wavefront_shade``); its launch configuration lives in :mod:`warpwater.render.raytrace`.

Order-independent sums: a pixel's rays of one level are shaded by concurrent threads, so float
atomics would add their radiance in an order that changes from run to run on CUDA (1-ulp
differences in ~1.5 % of the pixels of two identical renders). Everything after the camera ray's
own radiance is therefore added into a fixed-point accumulator, L_acc = sum_i round(L_i 2^32)
(int64 per channel, exact and associative), and :func:`resolve_fixed` adds L_acc 2^-32 to the
pixel once: the same bits on every run and for any thread schedule. The rounding is 2^-33
(1.2e-10) per contribution, below float32's ulp for radiance above 2e-3; the range is +-2^31.
"""

import warp as wp

from ..core import KERNEL_OPTIONS
from .camera import Camera, camera_ray, tile_pixel
from .environment import Environment, environment_lookup
from .scene_args import MAX_BOUNCES_LIMIT, Hit, RenderOptions, SceneArgs
from .shading import shade_surface_in
from .tracing import first_hit
from .volume import leaf_medium, segment_medium

wp.set_module_options(KERNEL_OPTIONS)

@wp.func
def pack_flags(medium: int, disc: int, depth: int) -> int:
    return medium | (disc << 1) | (depth << 2)


COUNT_LEVELS = MAX_BOUNCES_LIMIT + 2
"""Wavefront counters, per level: rays queued [0, L), water hits [L, 2 L), opaque hits [2 L, 3 L)
(L = COUNT_LEVELS); then the rays and hits that found their queue full (3 L)."""
COUNT_WATER = wp.constant(COUNT_LEVELS)
COUNT_SHADE = wp.constant(2 * COUNT_LEVELS)
COUNT_OVERFLOW = wp.constant(3 * COUNT_LEVELS)

FIXED_POINT_SCALE = wp.constant(4294967296.0)
"""2^32: radiance units per accumulator count (module docstring)."""
FIXED_POINT_INV = wp.constant(1.0 / 4294967296.0)


@wp.func
def add_fixed(acc: wp.array3d(dtype=wp.int64), i: int, j: int, radiance: wp.vec3):
    """acc[i, j, c] += round(radiance_c 2^32), c = 0, 1, 2 (integer atomics: order-independent)."""
    for c in range(3):
        wp.atomic_add(acc, i, j, c, wp.int64(wp.round(radiance[c] * FIXED_POINT_SCALE)))


@wp.kernel(module="unique", module_options=KERNEL_OPTIONS)
def resolve_fixed(acc: wp.array3d(dtype=wp.int64), color: wp.array2d(dtype=wp.vec3)):
    """color += acc 2^-32, then acc = 0 (ready for the next frame)."""
    i, j = wp.tid()
    a = wp.vec3(float(acc[i, j, 0]), float(acc[i, j, 1]), float(acc[i, j, 2]))
    color[i, j] = color[i, j] + a * FIXED_POINT_INV
    for c in range(3):
        acc[i, j, c] = wp.int64(0)


TRACE_DONE = wp.constant(0)
TRACE_WATER = wp.constant(1)
TRACE_OPAQUE = wp.constant(2)
TRACE_MISS = wp.constant(3)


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
    """A path-tree node at the water (``water_segment`` in
    :func:`~warpwater.render.render_passes.render_kernels`): radiance already weighted and
    ``count`` (0..2) children rays (o_k, d_k, w_k, flags f_k)."""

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
def trace_ray(scene: SceneArgs, opts: RenderOptions, o: wp.vec3, d: wp.vec3, w: wp.vec3, flags: int,
              z0: float, key: int, leaving: int) -> Trace:
    """Ray (o, d) with weight ``w`` and ``flags`` (medium, disc, bounces left) to its first hit:
    under water, the segment's transmittance T = exp(-sigma_t t) and in-scatter
    (:func:`~warpwater.render.volume.segment_medium`; no hit: endless water, T = 0), ``z0`` the
    water column above o (0 at the surface), ``key`` the pixel (the volume's jitter), ``leaving``
    1 for a ray that leaves the water surface (:func:`~warpwater.render.tracing.trace_water_leaving`); a miss in
    air is TRACE_MISS, for the caller to look up the environment (:func:`leaf_radiance`: with
    the sun disc for ``disc`` rays only)."""
    tr = Trace()
    tr.radiance = wp.vec3(0.0)
    tr.w = w
    tr.kind = TRACE_DONE
    hw, hs, t = first_hit(scene, opts, o, d, leaving)
    if (flags & 1) != 0:
        endless = hs.mesh < 0 and hw.mesh < 0
        ls, trans = segment_medium(scene, opts, scene.volume_state, o, d, t, z0, key, flags)
        tr.radiance = wp.cw_mul(w, ls)
        if endless:
            return tr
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
def leaf_radiance(scene: SceneArgs, env: Environment, env_reflected: Environment, opts: RenderOptions, flags: int,
                  d: wp.vec3, w: wp.vec3) -> wp.vec3:
    """Distant estimate of a ray not traced further: w times the endless water's in-scatter
    under water (:func:`~warpwater.render.volume.leaf_medium`), else the environment along d
    (with the sun disc only for ``disc`` rays)."""
    if (flags & 1) != 0:
        return wp.cw_mul(w, leaf_medium(scene, opts, scene.volume_state, d))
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
                    counts: wp.array(dtype=wp.int32), color: wp.array2d(dtype=wp.vec3),
                    acc: wp.array3d(dtype=wp.int64)):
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
    z0 = float(0.0)
    if level == 0:
        z0 = scene.volume_state[0]
    tr = trace_ray(scene, opts, o, d, w, flags, z0, pix, int(level > 0))
    if tr.kind == TRACE_WATER or tr.kind == TRACE_MISS:  # a miss (hit.mesh -1): its sky in wavefront_water
        enqueue_hit(water, counts, COUNT_WATER + level, o, d, tr, flags, pix)
    elif tr.kind == TRACE_OPAQUE:
        enqueue_hit(opaque, counts, COUNT_SHADE + level, o, d, tr, flags, pix)
    i = pix // cam.width
    j = pix % cam.width
    if level == 0:
        color[i, j] = tr.radiance
    else:
        add_fixed(acc, i, j, tr.radiance)


@wp.kernel(module="unique", module_options=KERNEL_OPTIONS)
def wavefront_shade(scene: SceneArgs, env: Environment, opts: RenderOptions, level: int, width: int,
                    opaque: HitQueue, counts: wp.array(dtype=wp.int32), acc: wp.array3d(dtype=wp.int64)):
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
    add_fixed(acc, pix // width, pix % width, wp.cw_mul(opaque.w[k], radiance))
