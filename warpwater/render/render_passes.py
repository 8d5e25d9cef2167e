"""The ray tracer's per-pixel kernels for one water shading (:func:`render_kernels`: the buffers
pass, the megakernel colour pass and the wavefront's water kernel) and the water mesh's
area-weighted vertex normals (:func:`compute_vertex_normals`)."""

import functools
from typing import NamedTuple

import warp as wp

from ..core import KERNEL_OPTIONS
from ..waves.base import wave_normal
from ..surface.normals import vertex_normals
from .camera import Camera, camera_ray, tile_pixel
from .environment import Environment, environment_irradiance, environment_lookup
from .scene_args import STACK_SIZE, Hit, NoWaveParams, RenderOptions, SceneArgs, WaterWaveArgs
from .shading import shade_surface, shade_surface_in, sun_in_air, sun_specular
from .tracing import (
    first_hit,
    offset_origin,
    trace_scene,
    trace_water,
    water_foam_at,
    water_interface,
    water_normal_at,
)
from .volume import fog_inscatter, march_fog_ratio, traced_inscatter
from .wavefront import (
    COUNT_WATER,
    TRACE_MISS,
    TRACE_OPAQUE,
    TRACE_WATER,
    HitQueue,
    RayQueue,
    Segment,
    add_fixed,
    enqueue_ray,
    leaf_radiance,
    opaque_point,
    pack_flags,
    segment_child,
    trace_ray,
)

wp.set_module_options(KERNEL_OPTIONS)

stack_vec3 = wp.types.matrix(shape=(STACK_SIZE, 3), dtype=wp.float32)
stack_int = wp.types.vector(length=STACK_SIZE, dtype=wp.int32)


class RenderKernels(NamedTuple):
    """The kernels of one water shading (:func:`render_kernels`); the wavefront's trace and
    shade kernels do not depend on it (``wavefront_trace``, ``wavefront_shade``)."""

    buffers: wp.Kernel
    color: wp.Kernel
    wavefront_water: wp.Kernel
    volume_prepass: wp.Kernel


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
        band_start: int,
    ):
        """Per-pixel G-buffer of the primary ray: scene without water, and the water surface (a
        1-D launch in pixel tiles, :func:`~warpwater.render.camera.tile_pixel`; threads from
        ``band_start``, :mod:`~warpwater.render.bands`)."""
        i, j = tile_pixel(wp.tid() + band_start, cam.width, tile_h, tile_w)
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
        band_start: int,
    ):
        """Linear radiance per pixel, one thread per pixel ("megakernel"): the path tree
        (:func:`trace_ray`, then ``water_segment`` or :func:`shade_surface_in`) walked depth
        first with an explicit stack (rows from ``band_start``, :mod:`~warpwater.render.bands`)."""
        i, j = wp.tid()
        i += band_start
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
        first = int(1)
        radiance = wp.vec3(0.0)
        while sp > 0:
            sp -= 1
            o = st_o[sp]
            d = st_d[sp]
            flags = st_f[sp]
            z0 = float(0.0)
            leaving = int(1)
            if first != 0:
                z0 = scene.volume_state[0]
                first = 0
                leaving = 0
            tr = trace_ray(scene, opts, o, d, st_w[sp], flags, z0, i * cam.width + j, leaving)
            radiance = radiance + tr.radiance
            if tr.kind == TRACE_MISS:
                radiance = radiance + leaf_radiance(scene, env, env_reflected, opts, flags & 2, d, tr.w)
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
                        radiance = radiance + leaf_radiance(scene, env, env_reflected, opts, cf, cd, cw)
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
        acc: wp.array3d(dtype=wp.int64),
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
                radiance = radiance + leaf_radiance(scene, env, env_reflected, opts, cf, cd, cw)
        add_fixed(acc, pix // width, pix % width, radiance)  # order-independent (wavefront.py)

    def volume_prepass(cam: Camera, scene: SceneArgs, wave: WaterWaveArgs, params: params_type,
                       opts: RenderOptions, ratio: wp.array2d(dtype=wp.vec3), band_start: int):
        """``volume_resolution`` k > 1: at the centre pixel of every k x k block, the first
        underwater segment of its camera path (the camera ray under water, else its refraction
        into the water) is marched (:func:`~warpwater.render.volume.traced_inscatter`, with the
        pixel's own jitter) and divided by its analytic fog; 1 where the path has no such
        segment. The colour pass multiplies each pixel's own fog by this ratio, interpolated (rows
        of blocks from ``band_start``, :mod:`~warpwater.render.bands`)."""
        a, b = wp.tid()
        a += band_start
        k = opts.volume_resolution
        i = wp.min(a * k + k // 2, cam.height - 1)
        j = wp.min(b * k + k // 2, cam.width - 1)
        key = i * cam.width + j
        o, d = camera_ray(cam, i, j)
        state = scene.volume_state
        out = wp.vec3(1.0)
        hw, hs, t = first_hit(scene, opts, o, d, 0)
        if state[4] > 0.5:
            flags = pack_flags(1, 1, opts.max_bounces)
            out = march_fog_ratio(traced_inscatter(scene, opts, state, o, d, state[0], t, key, flags),
                                  fog_inscatter(scene, opts, state, d, state[0], t))
        elif hw.mesh >= 0 and opts.refraction != 0 and opts.max_bounces >= 1:
            s = water_interface(scene, opts, o, d, hw, shading_normal(scene, wave, params, opts, hw, o, d))
            if s.entering != 0 and s.refract_ok != 0:
                o2 = offset_origin(s.p, -s.ng, opts.ray_epsilon)
                d2 = s.refracted
                _hw2, _hs2, t2 = first_hit(scene, opts, o2, d2, 1)
                flags = pack_flags(1, 1, opts.max_bounces - 1)
                out = march_fog_ratio(traced_inscatter(scene, opts, state, o2, d2, 0.0, t2, key, flags),
                                      fog_inscatter(scene, opts, state, d2, 0.0, t2))
        ratio[a, b] = out

    volume_prepass.__name__ = f"volume_prepass_{key}"
    volume_prepass.__qualname__ = volume_prepass.__name__

    return RenderKernels(
        wp.kernel(render_buffers, module="unique", module_options=KERNEL_OPTIONS),
        wp.kernel(render_color, module="unique", module_options=KERNEL_OPTIONS),
        wp.kernel(wavefront_water, module="unique", module_options=KERNEL_OPTIONS),
        wp.kernel(volume_prepass, module="unique", module_options=KERNEL_OPTIONS),
    )


def compute_vertex_normals(mesh: wp.Mesh, out: wp.array | None = None) -> wp.array:
    """Area-weighted vertex normals of ``mesh`` (:func:`warpwater.surface.normals.vertex_normals`)."""
    return vertex_normals(mesh.points, mesh.indices, out)
