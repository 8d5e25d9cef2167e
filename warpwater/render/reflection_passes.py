"""Reflection passes shared by the techniques (:mod:`warpwater.render.hybrid`): the probe /
cubemap reflection, the ray-traced single-bounce reference, compositing a pass into a frame,
and the error metrics against the ray-traced frame.

Compositing: :func:`composite_reflection` replaces the primary mirror reflection of a frame,
out = color + mask F (L_new - L_old); with ``L_old`` from :func:`traced_reflection` (the
ray-traced single-bounce reflection) this swaps the ray-traced reflection for the pass's, the
rest of the frame (refraction, sun lobe, absorption) unchanged, so the error against the
ray-traced frame is the technique's alone. Pixels whose mirror ray meets the water again
(grazing ripples: the ray tracer followed an inter-reflection no screen-space technique
models) keep the ray tracer's value (``single`` mask of :func:`traced_reflection`).
"""

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError, check_range, resolve_device
from . import bands
from .camera import Camera
from .environment import Environment
from .optics import reflect
from .probes import ProbeArgs, ReflectionProbe, probe_lookup
from .scene_args import RenderOptions, SceneArgs
from .shading import hit_radiance
from .tracing import offset_origin, trace_scene, trace_water
from .screen_buffers import _zeros, as_buffer, frame_buffers
from .ssr_march import STATUS_HIT, view_reflection

wp.set_module_options(KERNEL_OPTIONS)


@wp.kernel
def probe_reflection_kernel(cam: Camera, position: wp.array2d(dtype=wp.vec3), normal: wp.array2d(dtype=wp.vec3),
                            mask: wp.array2d(dtype=wp.int32), probe: ProbeArgs, roughness: float,
                            out: wp.array2d(dtype=wp.vec3), band_start: int):
    """Cubemap / probe reflection: probe_lookup(p, r, roughness) at each reflective pixel."""
    i, j = wp.tid()
    i += band_start
    if mask[i, j] == 0:
        out[i, j] = wp.vec3(0.0)
        return
    p = position[i, j]
    out[i, j] = probe_lookup(probe, p, view_reflection(cam, p, normal[i, j]), roughness)


@wp.kernel
def traced_reflection_kernel(cam: Camera, scene: SceneArgs, env_reflected: Environment, opts: RenderOptions,
                             position: wp.array2d(dtype=wp.vec3), normal: wp.array2d(dtype=wp.vec3),
                             mask: wp.array2d(dtype=wp.int32), out: wp.array2d(dtype=wp.vec3),
                             single: wp.array2d(dtype=wp.int32), band_start: int):
    """Ray-traced single-bounce mirror reflection: shade the first opaque hit along r, else the sky;
    ``single`` = 1 unless the mirror ray meets the water again first (grazing ripples)."""
    i, j = wp.tid()
    i += band_start
    single[i, j] = 0
    if mask[i, j] == 0:
        out[i, j] = wp.vec3(0.0)
        return
    p = position[i, j]
    v = wp.normalize(p - cam.position)
    n = normal[i, j]
    if wp.dot(n, v) > 0.0:
        n = -n
    r = reflect(v, n)
    o = offset_origin(p, n, opts.ray_epsilon)
    hs = trace_scene(scene, o, r, opts.max_distance)
    if trace_water(scene, o, r, hs.t).mesh < 0:
        single[i, j] = 1
    out[i, j] = hit_radiance(scene, env_reflected, opts, o, r, hs)


@wp.kernel
def composite_kernel(color: wp.array2d(dtype=wp.vec3), mask: wp.array2d(dtype=wp.int32),
                     fresnel: wp.array2d(dtype=float), new_refl: wp.array2d(dtype=wp.vec3),
                     old_refl: wp.array2d(dtype=wp.vec3), out: wp.array2d(dtype=wp.vec3), band_start: int):
    """out = color + mask F (L_new - L_old)."""
    i, j = wp.tid()
    i += band_start
    c = color[i, j]
    if mask[i, j] != 0:
        c = c + fresnel[i, j] * (new_refl[i, j] - old_refl[i, j])
    out[i, j] = c


def probe_reflection(buffers: dict, camera: Camera, probe: ReflectionProbe, roughness: float = 0.0,
                     device=None, out: wp.array | None = None) -> wp.array:
    """Cubemap / probe reflection at every reflective pixel (``position``, ``normal``, ``mask``),
    into ``out`` (an (H, W) vec3 array on the device) if given."""
    if not isinstance(probe, ReflectionProbe):
        raise WarpwaterError(f"probe must be a ReflectionProbe, got {type(probe).__name__}")
    device = resolve_device(device)
    if probe.device != device:
        raise WarpwaterError(f"the probe lives on {probe.device}, the pass on {device}")
    rough = float(check_range("roughness", roughness, 0.0, 1.0))
    b = frame_buffers(buffers, camera, device, names=("position", "normal", "mask"))
    shape = (camera.height, camera.width)
    if out is None or out.shape != shape or out.device != device or out.dtype != wp.vec3:
        out = _zeros(shape, wp.vec3, device)
    bands.launch(probe_reflection_kernel, shape,
                 [camera, b["position"], b["normal"], b["mask"], probe.struct(), rough],
                 [out], device)
    return out


def traced_reflection(renderer, scene, camera: Camera, buffers: dict | None = None, single=None) -> wp.array:
    """Ray-traced single-bounce reflection radiance L_rt along each reflective pixel's mirror ray
    (opaque hit shaded as the renderer does, else the sky without the sun disc). ``single``: an
    optional (H, W) int32 array set to 1 where the mirror ray does not meet the water again
    (there L_rt is exactly the ray tracer's primary reflection; elsewhere the ray tracer
    followed a water-water inter-reflection)."""
    dev = renderer.device
    b = frame_buffers(buffers if buffers is not None else renderer.buffers, camera, dev,
                      names=("position", "normal", "mask"))
    shape = (camera.height, camera.width)
    out = _zeros(shape, wp.vec3, dev)
    single = _zeros(shape, wp.int32, dev) if single is None else single
    bands.launch(traced_reflection_kernel, shape,
                 [camera, scene.device_args(dev), scene.environment.struct(False), renderer.options,
                  b["position"], b["normal"], b["mask"]],
                 [out, single], dev)
    return out


def composite_reflection(color, mask, fresnel, reflection, replaced=None, device=None, out=None) -> wp.array:
    """out = color + mask F (reflection - replaced): add a reflection pass to a frame rendered
    without one (``replaced`` None = 0), or swap a frame's ray-traced reflection for it."""
    device = resolve_device(device)
    shape = tuple(getattr(color, "shape", np.shape(color)))[:2]
    c = as_buffer("color", color, "vec3", shape, device)
    m = as_buffer("mask", mask, "int", shape, device)
    f = as_buffer("fresnel", fresnel, "float", shape, device)
    r = as_buffer("reflection", reflection, "vec3", shape, device)
    o = _zeros(shape, wp.vec3, device) if replaced is None else as_buffer("replaced", replaced, "vec3", shape, device)
    out = _zeros(shape, wp.vec3, device) if out is None else out
    bands.launch(composite_kernel, shape,
                 [c, m, f, r, o],
                 [out], device)
    return out


def image_errors(image, reference, mask=None) -> dict[str, float]:
    """Mean absolute error, PSNR (peak = max of the reference) [dB] of linear radiance; readback."""
    a = image.numpy() if isinstance(image, wp.array) else np.asarray(image)
    r = reference.numpy() if isinstance(reference, wp.array) else np.asarray(reference)
    a = a.astype(np.float64)
    r = r.astype(np.float64)
    if mask is not None:
        m = (mask.numpy() if isinstance(mask, wp.array) else np.asarray(mask)) != 0
        a, r = a[m], r[m]
    if a.size == 0:
        return {"mae": 0.0, "psnr": float("inf")}
    mse = float(np.mean((a - r) ** 2))
    peak = float(np.max(r)) if r.size else 1.0
    psnr = float("inf") if mse == 0.0 else 10.0 * np.log10(max(peak, 1e-30) ** 2 / mse)
    return {"mae": float(np.mean(np.abs(a - r))), "psnr": psnr}


def fallback_fraction(status, mask) -> float:
    """Fraction of reflective pixels whose reflection is not an SSR hit (readback)."""
    s = status.numpy() if isinstance(status, wp.array) else np.asarray(status)
    m = (mask.numpy() if isinstance(mask, wp.array) else np.asarray(mask)) != 0
    n = int(m.sum())
    return 0.0 if n == 0 else float(np.mean(s[m] != STATUS_HIT))

