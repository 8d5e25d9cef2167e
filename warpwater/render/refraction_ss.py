"""Screen-space refraction (survey II.E): the scene-without-water colour buffer sampled at UVs
offset by the water normal scaled with the water depth, a fallback where the offset lands in
front of the water, and a depth-based absorption tint.

Per water pixel (air-side camera) with surface point p, normal n (out of the water), view
v = normalize(p - c) and the distance behind the surface along the view ray
dz = depth - water_depth (``max_depth`` where nothing is behind):

* refracted direction t = refract(v, n, 1 / ior) (Snell), blended by ``strength``:
  t_s = normalize(v + strength (t - v)); the view ray's floor point lies h = dz (-v . n) below the
  surface, so the refracted path to a floor parallel to the surface is l = h / (-t_s . n) and
  X = p + t_s l (exact for flat water over a flat floor at strength 1); (row, col) = project(X)
  -> nearest pixel s;
* **fallback** (status 2) when s is off screen or its opaque surface lies in front of the water
  (depth[s] < water_depth[s], e.g. a rock standing out of the water): s = the pixel itself;
* **tint**: d = l (dz on a fallback; at most ``max_depth``), T = exp(-sigma_a d),
  L_t = T scene_color[s] + (1 - T) scatter_color.

Compositing (:class:`ScreenSpaceRefraction.apply`) swaps the frame's primary refracted radiance
for L_t: out = color + mask (1 - F) (1 / ior)^2 (L_t - L_rt), L_rt from
:func:`traced_refraction` (the refracted primary ray traced to its first opaque hit, absorbed and
in-scattered as the ray tracer does).
"""

import warp as wp

from ..core import KERNEL_OPTIONS, check_range, resolve_device
from . import bands
from .camera import Camera, camera_project
from .optics import beer_lambert, refract
from .scene_args import RenderOptions, SceneArgs
from .shading import shade_surface
from .tracing import refracted_view_hit
from .environment import Environment
from .screen_buffers import as_buffer

wp.set_module_options(KERNEL_OPTIONS)

STATUS_OFFSET = 1
STATUS_FALLBACK = 2


@wp.kernel
def ss_refraction_kernel(cam: Camera, scene_color: wp.array2d(dtype=wp.vec3), depth: wp.array2d(dtype=float),
                         water_depth: wp.array2d(dtype=float), position: wp.array2d(dtype=wp.vec3),
                         normal: wp.array2d(dtype=wp.vec3), mask: wp.array2d(dtype=wp.int32), ior: float,
                         sigma: wp.vec3, scatter: wp.vec3, strength: float, max_depth: float,
                         out: wp.array2d(dtype=wp.vec3), status: wp.array2d(dtype=wp.int32), band_start: int):
    """L_t per water pixel (module docstring)."""
    i, j = wp.tid()
    i += band_start
    out[i, j] = wp.vec3(0.0)
    status[i, j] = 0
    if mask[i, j] == 0:
        return
    p = position[i, j]
    n = normal[i, j]
    v = wp.normalize(p - cam.position)
    if wp.dot(n, v) >= 0.0:  # camera under water: not handled
        return
    dz = wp.min(depth[i, j] - water_depth[i, j], max_depth)
    h = dz * (-wp.dot(v, n))  # depth of the view ray's floor point below the surface, along n
    t, ok = refract(v, n, 1.0 / ior)
    si = i
    sj = j
    st = STATUS_FALLBACK
    d = dz
    if ok:
        ts = wp.normalize(v + strength * (t - v))
        length = wp.min(h / wp.max(-wp.dot(ts, n), 1.0e-3), max_depth)
        x = p + ts * length
        q = camera_project(cam, x)
        if q[2] > 0.0 and q[0] >= 0.0 and q[1] >= 0.0 and q[0] < float(cam.height) and q[1] < float(cam.width):
            ri = int(q[0])
            ci = int(q[1])
            if depth[ri, ci] >= water_depth[ri, ci]:
                si = ri
                sj = ci
                st = STATUS_OFFSET
                d = length
    tr = beer_lambert(sigma, wp.clamp(d, 0.0, max_depth))
    out[i, j] = wp.cw_mul(tr, scene_color[si, sj]) + wp.cw_mul(wp.vec3(1.0) - tr, scatter)
    status[i, j] = st


@wp.kernel
def traced_refraction_kernel(cam: Camera, scene: SceneArgs, env: Environment, opts: RenderOptions,
                             position: wp.array2d(dtype=wp.vec3), normal: wp.array2d(dtype=wp.vec3),
                             mask: wp.array2d(dtype=wp.int32), out: wp.array2d(dtype=wp.vec3), band_start: int):
    """Ray-traced primary refraction: first opaque hit along t, Beer-Lambert + in-scatter."""
    i, j = wp.tid()
    i += band_start
    out[i, j] = wp.vec3(0.0)
    if mask[i, j] == 0:
        return
    status, o, t, hs = refracted_view_hit(scene, opts, cam.position, position[i, j], normal[i, j])
    if status == 0:
        return
    if status == 1:
        out[i, j] = scene.water_scatter
        return
    nn = hs.normal
    if wp.dot(nn, t) > 0.0:
        nn = -nn
    lo = shade_surface(scene, env, opts, o + t * hs.t, nn, hs.mesh, hs.face, hs.u, hs.v)
    tr = beer_lambert(scene.water_absorption, hs.t)
    out[i, j] = wp.cw_mul(tr, lo) + wp.cw_mul(wp.vec3(1.0) - tr, scene.water_scatter)


@wp.kernel
def composite_refraction_kernel(color: wp.array2d(dtype=wp.vec3), mask: wp.array2d(dtype=wp.int32),
                                fresnel: wp.array2d(dtype=float), scale: float, new_refr: wp.array2d(dtype=wp.vec3),
                                old_refr: wp.array2d(dtype=wp.vec3), out: wp.array2d(dtype=wp.vec3), band_start: int):
    """out = color + mask (1 - F) scale (L_new - L_old), scale = (1 / ior)^2."""
    i, j = wp.tid()
    i += band_start
    c = color[i, j]
    if mask[i, j] != 0:
        c = c + ((1.0 - fresnel[i, j]) * scale) * (new_refr[i, j] - old_refr[i, j])
    out[i, j] = c


def traced_refraction(renderer, scene, camera: Camera, buffers: dict | None = None) -> wp.array:
    """Ray-traced primary refracted radiance L_rt per water pixel (module docstring)."""
    dev = renderer.device
    b = buffers if buffers is not None else renderer.buffers
    shape = (camera.height, camera.width)
    out = wp.zeros(shape, dtype=wp.vec3, device=dev)
    bands.launch(traced_refraction_kernel, shape,
                 [camera, scene.device_args(dev), scene.environment.struct(True), renderer.options,
                  as_buffer("position", b["water_position"], "vec3", shape, dev),
                  as_buffer("normal", b["water_normal"], "vec3", shape, dev),
                  as_buffer("mask", b["water_mask"], "int", shape, dev)],
                 [out], dev)
    return out


class ScreenSpaceRefraction:
    """Screen-space refraction pass (module docstring).

    Args:
        strength: scale of the normal-driven offset (1: the Snell direction; 0: no offset).
        max_depth: cap on the water path where nothing is behind the surface [m].
    """

    def __init__(self, strength: float = 1.0, max_depth: float = 50.0):
        self.strength = float(check_range("strength", strength, 0.0, 10.0))
        self.max_depth = float(check_range("max_depth", max_depth, 0.0, 1.0e6, lo_open=True))

    def refraction(self, buffers: dict, camera: Camera, water, device=None) -> dict[str, wp.array]:
        """L_t and status ((H, W); 0 none, 1 offset sample, 2 fallback) from a frame's buffers
        (``scene_color``, ``depth``, ``water_depth``, ``water_position``, ``water_normal``,
        ``water_mask``; numpy or Warp) and the water's optics (``RenderWater``)."""
        device = resolve_device(device)
        shape = (camera.height, camera.width)
        b = buffers
        args = [as_buffer("scene_color", b["scene_color"], "vec3", shape, device),
                as_buffer("depth", b["depth"], "float", shape, device),
                as_buffer("water_depth", b["water_depth"], "float", shape, device),
                as_buffer("water_position", b["water_position"], "vec3", shape, device),
                as_buffer("water_normal", b["water_normal"], "vec3", shape, device),
                as_buffer("water_mask", b["water_mask"], "int", shape, device)]
        out = wp.zeros(shape, dtype=wp.vec3, device=device)
        status = wp.zeros(shape, dtype=wp.int32, device=device)
        bands.launch(ss_refraction_kernel, shape,
                     [camera, *args, float(water.ior), wp.vec3(*water.absorption), wp.vec3(*water.scatter_color),
                      self.strength, self.max_depth],
                     [out, status], device)
        return {"refraction": out, "status": status}

    def apply(self, renderer, scene, camera, buffers: dict, color) -> wp.array:
        """Swap the frame's ray-traced primary refraction for the screen-space one (module docstring)."""
        dev = renderer.device
        r = self.refraction(buffers, camera, scene.water, dev)
        old = traced_refraction(renderer, scene, camera, buffers)
        shape = (camera.height, camera.width)
        out = wp.zeros(shape, dtype=wp.vec3, device=dev)
        scale = 1.0 / float(scene.water.ior) ** 2
        bands.launch(composite_refraction_kernel, shape,
                     [color, buffers["water_mask"], buffers["water_fresnel"], scale, r["refraction"], old],
                     [out], dev)
        self.last = r
        return out


__all__ = ["ScreenSpaceRefraction", "traced_refraction"]
