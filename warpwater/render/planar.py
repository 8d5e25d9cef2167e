"""Planar reflections (survey II.B): the scene rendered from the camera mirrored across the water
plane into a texture, sampled with projective texture coordinates perturbed by the water normal.

**Mirror camera** for the plane y = h: position c' = (c_x, 2h - c_y, c_z) and every basis vector
mirrored, M(x, y, z) = (x, -y, z) (forward, right, up), same field of view; the texture is
(round(s H), round(s W)) for the resolution scale s. Its pixel (i, j) ray is the mirror image of
the camera's ray through the same screen point, so a flat mirror's reflection at water point p
is the texture at the mirror camera's projection of p.

**Clip plane**: each texture ray starts where it crosses y = h + ``clip_offset`` (rays that do not
rise through it see the sky), so nothing under the water is reflected; the first opaque hit
is shaded as the ray tracer does (:func:`~warpwater.render.shading.shade_surface`), a miss is
the environment without the sun disc (the water's sun lobe carries it).

**Lookup** at a reflective pixel with water point p and normal n: (row, col) = project'(p) +
``distortion`` (-(n_t . up'), n_t . right') (sH / 2, sW / 2), n_t = (n_x, 0, n_z) the normal's
tilt, bilinear; outside the texture the sky along the mirror direction is used (status 3).
"""

import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError, check_finite, check_range, resolve_device
from . import bands
from .camera import Camera, camera_project, camera_ray
from .environment import Environment, environment_lookup
from .scene_args import RenderOptions, SceneArgs
from .screen_buffers import frame_buffers
from .shading import hit_radiance
from .ssr_march import STATUS_HIT, STATUS_NONE, STATUS_OFFSCREEN, view_reflection
from .tracing import trace_scene

wp.set_module_options(KERNEL_OPTIONS)


def mirror_camera(camera: Camera, height: float = 0.0, scale: float = 1.0) -> Camera:
    """The camera mirrored across the plane y = ``height`` at resolution ``scale`` (module docstring)."""
    h = float(check_finite("plane height", height))
    s = float(check_range("resolution scale", scale, 0.0, 4.0, lo_open=True))
    m = Camera()
    p = camera.position
    m.position = wp.vec3(p[0], 2.0 * h - p[1], p[2])
    for name in ("forward", "right", "up"):
        v = getattr(camera, name)
        setattr(m, name, wp.vec3(v[0], -v[1], v[2]))
    m.tan_half_fov_x = camera.tan_half_fov_x
    m.tan_half_fov_y = camera.tan_half_fov_y
    m.width = max(1, int(round(camera.width * s)))
    m.height = max(1, int(round(camera.height * s)))
    return m


@wp.kernel
def planar_render_kernel(mcam: Camera, scene: SceneArgs, env_reflected: Environment, opts: RenderOptions,
                         clip_height: float, out: wp.array2d(dtype=wp.vec3), band_start: int):
    """Mirror-camera texture with the clip plane y = clip_height."""
    i, j = wp.tid()
    i += band_start
    o, d = camera_ray(mcam, i, j)
    if d[1] <= 1.0e-7 and o[1] < clip_height:
        out[i, j] = environment_lookup(env_reflected, d)
        return
    t0 = float(0.0)
    if o[1] < clip_height:
        t0 = (clip_height - o[1]) / d[1]
    start = o + d * t0
    out[i, j] = hit_radiance(scene, env_reflected, opts, start, d, trace_scene(scene, start, d, opts.max_distance))


@wp.kernel
def planar_lookup_kernel(cam: Camera, mcam: Camera, tex: wp.array2d(dtype=wp.vec3), env_reflected: Environment,
                         position: wp.array2d(dtype=wp.vec3), normal: wp.array2d(dtype=wp.vec3),
                         mask: wp.array2d(dtype=wp.int32), distortion: float,
                         out: wp.array2d(dtype=wp.vec3), status: wp.array2d(dtype=wp.int32), band_start: int):
    """Projective lookup of the planar texture, perturbed by the normal's tilt (module docstring)."""
    i, j = wp.tid()
    i += band_start
    out[i, j] = wp.vec3(0.0)
    status[i, j] = STATUS_NONE
    if mask[i, j] == 0:
        return
    p = position[i, j]
    n = normal[i, j]
    q = camera_project(mcam, p)
    nt = wp.vec3(n[0], 0.0, n[2])
    h = mcam.height
    w = mcam.width
    row = q[0] - distortion * wp.dot(nt, mcam.up) * 0.5 * float(h)
    col = q[1] + distortion * wp.dot(nt, mcam.right) * 0.5 * float(w)
    if q[2] <= 0.0 or row < 0.0 or col < 0.0 or row > float(h) or col > float(w):
        out[i, j] = environment_lookup(env_reflected, view_reflection(cam, p, n))
        status[i, j] = STATUS_OFFSCREEN
        return
    y = wp.clamp(row - 0.5, 0.0, float(h - 1))
    x = wp.clamp(col - 0.5, 0.0, float(w - 1))
    r0 = int(wp.floor(y))
    c0 = int(wp.floor(x))
    r1 = wp.min(r0 + 1, h - 1)
    c1 = wp.min(c0 + 1, w - 1)
    fy = y - float(r0)
    fx = x - float(c0)
    top = (1.0 - fx) * tex[r0, c0] + fx * tex[r0, c1]
    bottom = (1.0 - fx) * tex[r1, c0] + fx * tex[r1, c1]
    out[i, j] = (1.0 - fy) * top + fy * bottom
    status[i, j] = STATUS_HIT


class PlanarReflection:
    """Planar reflection pass for the water plane y = ``height``.

    Args:
        height: water plane height h [m].
        scale: texture resolution scale s (0.5: half resolution).
        clip_offset: clip plane at y = h + clip_offset [m] (>= 0 hides geometry just above).
        distortion: normal-tilt offset of the projective UVs [NDC per unit tilt].
    """

    def __init__(self, height: float = 0.0, scale: float = 0.5, clip_offset: float = 0.0, distortion: float = 0.05):
        self.height = float(check_finite("plane height", height))
        self.scale = float(check_range("resolution scale", scale, 0.0, 4.0, lo_open=True))
        self.clip_offset = float(check_range("clip_offset", clip_offset, -1.0e3, 1.0e3))
        self.distortion = float(check_range("distortion", distortion, 0.0, 10.0))
        self.texture = None
        self.mirror = None

    def render_texture(self, renderer, scene, camera: Camera) -> wp.array:
        """Render the mirror-camera texture ((sH, sW) vec3) with the ray tracer's shading."""
        dev = renderer.device
        self.mirror = mirror_camera(camera, self.height, self.scale)
        shape = (self.mirror.height, self.mirror.width)
        if self.texture is None or tuple(self.texture.shape) != shape or self.texture.device != dev:
            self.texture = wp.zeros(shape, dtype=wp.vec3, device=dev)
        bands.launch(planar_render_kernel, shape,
                     [self.mirror, scene.device_args(dev), scene.environment.struct(False), renderer.options,
                      self.height + self.clip_offset],
                     [self.texture], dev)
        return self.texture

    def lookup(self, buffers: dict, camera: Camera, environment, device=None) -> dict[str, wp.array]:
        """Sample the texture at each reflective pixel; returns ``reflection`` and ``status``."""
        if self.texture is None:
            raise WarpwaterError("PlanarReflection.lookup needs render_texture first")
        device = resolve_device(device)
        b = frame_buffers(buffers, camera, device, names=("position", "normal", "mask"))
        shape = (camera.height, camera.width)
        out = wp.zeros(shape, dtype=wp.vec3, device=device)
        status = wp.zeros(shape, dtype=wp.int32, device=device)
        bands.launch(planar_lookup_kernel, shape,
                     [camera, self.mirror, self.texture, environment.struct(False), b["position"], b["normal"],
                      b["mask"], self.distortion],
                     [out, status], device)
        return {"reflection": out, "status": status}

    def __call__(self, renderer, scene, camera: Camera, buffers: dict | None = None) -> dict[str, wp.array]:
        """Texture + lookup for one frame (``buffers`` default: ``renderer.buffers``)."""
        self.render_texture(renderer, scene, camera)
        return self.lookup(buffers if buffers is not None else renderer.buffers, camera, scene.environment,
                           renderer.device)


__all__ = ["PlanarReflection", "mirror_camera"]
