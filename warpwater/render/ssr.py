"""Screen-space reflections (survey II.A, Algorithm 1): settings, the per-pixel pass and its host call.

**Buffers** (all ``(H, W)``, row 0 at the top, the layout of ``Renderer.buffers``, see
docs/rendering.md); numpy arrays (``(H, W, 3)`` float for vec3, ``(H, W)`` float / int) or Warp
arrays on the pass's device are accepted:

| name | dtype | meaning |
| --- | --- | --- |
| ``color`` | vec3 | colour to reflect: the scene **without** water (``scene_color``) |
| ``depth`` | float32 | distance [m] along the unit primary ray to that colour's surface, ``+inf`` = sky |
| ``position`` | vec3 | world point of the reflective surface (``water_position``) |
| ``normal`` | vec3 | its unit normal (``water_normal``; flipped to face the camera) |
| ``mask`` | int32 | 1 where the pixel is reflective (``water_mask``) |

and optionally ``water_depth`` (float32, distance to the water surface along the primary ray,
``+inf`` where none): a ray whose distance passes it at a pixel has gone under the water
there and misses (the depth buffer behind the water is the floor, not a reflector). Plus the
:class:`~warpwater.render.camera.Camera` of the frame (its basis and field of view
are the view and projection matrices).

**March** (per reflective pixel, :mod:`warpwater.render.ssr_march`): the mirror ray r of the view
ray is walked in screen space against the depth buffer within a reach of ``max_steps`` x
``stride`` pixels, ``method="linear"`` every ``stride`` pixels or (default) ``method="hiz"``
through the min-depth pyramid of :mod:`warpwater.render.hiz`; a hit is refined by
``refine_steps`` bisections and the colour buffer read there (nearest pixel).

**Confidence** w = smoothstep(0, 1, e / (``edge_fade`` min(W, H))) with e the hit's
distance to the nearest screen edge [pixels] (w = 1 with ``edge_fade`` = 0), 0 on a miss; the
reflection is w L_ssr + (1 - w) L_fallback, the fallback being a probe / sky cubemap lookup along
r (:mod:`warpwater.render.probes`) or any ``(H, W)`` fallback buffer (planar reflection:
the hybrid).

``status`` per pixel: 0 not reflective, 1 SSR hit, 2 miss, 3 left the screen, 4 toward camera,
5 the Hi-Z march spent its ``max_iterations`` cell visits before its reach (a miss).

The probe, ray-traced and compositing passes and the error metrics are in
:mod:`warpwater.render.reflection_passes`; the buffer checks in :mod:`warpwater.render.screen_buffers`.
"""

import functools
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..core import (
    KERNEL_OPTIONS,
    WarpwaterError,
    check_choice,
    check_int,
    check_positive,
    check_range,
    resolve_device,
    with_max_registers,
)
from . import bands
from .camera import Camera, camera_project, tile_launch_size, tile_pixel
from .hiz import HiZ, build_hiz as build_hiz
from .probes import ProbeArgs, ReflectionProbe, probe_lookup
from .reflection_passes import (  # re-exported: their home until the split, imported from here by tests
    composite_reflection as composite_reflection,
    fallback_fraction as fallback_fraction,
    image_errors as image_errors,
    probe_reflection as probe_reflection,
    traced_reflection as traced_reflection,
)
from .screen_buffers import _zeros, as_buffer as as_buffer, frame_buffers as frame_buffers
from .ssr_march import (
    STATUS_HIT as STATUS_HIT,
    STATUS_MISS,
    STATUS_NONE as STATUS_NONE,
    STATUS_OFFSCREEN as STATUS_OFFSCREEN,
    STATUS_OUT_OF_STEPS as STATUS_OUT_OF_STEPS,
    STATUS_TOWARD_CAMERA,
    MarchResult,
    SSROptions,
    edge_weight,
    hiz_march,
    linear_march,
    march_distance_height,
    view_reflection as view_reflection,
)

wp.set_module_options(KERNEL_OPTIONS)

SSR_METHODS = ("hiz", "linear")

SSR_BLOCK_DIM = 64
"""CUDA threads per block of the SSR pass (H100 sweep at 1080p, whole pass replayed from a CUDA
graph, uncapped: 0.285 / 0.242 / 0.241 ms at 256 / 128 / 64 threads)."""

SSR_TILE_ROWS = 1
"""Pixel rows a 32-thread warp of the SSR pass covers (1: 32 pixels of a row; 2, 4: 16 x 2,
8 x 4 tiles). Tiles take 5 % fewer warp steps in the bench frame (CPU count) but were slower on
the H100: 0.247 / 0.255 ms against 0.241 for rows (uncapped)."""

SSR_FAST_MATH = False
"""Compile the SSR pass on CUDA with fast math (approximate division and square root, denormals
flushed). H100, uncapped: 0.218 against 0.241 ms, the same statuses in the bench frame; off by
default so that the CUDA pass computes what the CPU pass does."""

SSR_MAX_REGISTERS = 80
"""Register cap a thread of the SSR pass on CUDA (None: the compiler's choice, 91 on sm_90). H100
sweep at 1080p, 64 threads a block, whole pass replayed: 0.241 / 0.242 / 0.242 / 0.221 ms
uncapped / 96 / 88 / 80 (SSR kernel 0.208 -> 0.187 ms at 80: 24 warps an SM instead of 20)."""


@dataclass
class SSRSettings:
    """SSR parameters: ``max_steps`` linear steps of ``stride`` pixels, a hit when the ray is
    behind the depth buffer by at most ``thickness`` [m], ``refine_steps`` bisections, world
    ray length ``max_distance`` [m], edge fade over ``edge_fade`` x min(W, H) pixels; ``method``
    "hiz" (default) skips screen cells the ray passes in front of through a min-depth pyramid
    and tests every pixel it crosses within the same reach (max_steps x stride pixels), visiting
    at most ``max_iterations`` cells (None: ``max_steps``, the linear march's budget; a ray that
    spends them is a miss, status 5), "linear" samples every ``stride`` pixels. The budget bounds
    the rays that walk along a silhouette (bench frame at 1080p: 516 of 1.26M rays stop, no hit
    lost; H100 pass 0.299 ms without a budget, 0.222 with it)."""

    max_steps: int = 96
    stride: float = 2.0
    thickness: float = 0.5
    refine_steps: int = 6
    max_distance: float = 100.0
    edge_fade: float = 0.05
    method: str = "hiz"
    max_iterations: int | None = None

    def struct(self) -> SSROptions:
        o = SSROptions()
        o.max_steps = check_int("max_steps", self.max_steps, 1, 1 << 16)
        o.stride = float(check_range("stride", self.stride, 0.0, 1.0e4, lo_open=True))
        o.thickness = float(check_positive("thickness", self.thickness))
        o.refine_steps = check_int("refine_steps", self.refine_steps, 0, 32)
        o.max_distance = float(check_positive("max_distance", self.max_distance))
        o.edge_fade = float(check_range("edge_fade", self.edge_fade, 0.0, 0.5))
        check_choice("method", self.method, SSR_METHODS)
        o.hiz_levels = 0  # set by screen_space_reflections once the pyramid is built
        o.hiz_pitch = 0
        o.hiz_cells = 0
        o.max_iterations = o.max_steps if self.max_iterations is None else check_int(
            "max_iterations", self.max_iterations, 1, 1 << 20)
        return o


# here, not in hiz.py: screen_space_reflections reads it at call time and examples/gpu_sweep.py reassigns it
def hiz_top_level(settings: "SSRSettings", shape: tuple[int, int]) -> int:
    """Top pyramid level a march of ``settings`` uses: the first whose cells span the reach R =
    max_steps x stride pixels (2^L >= R; a wider cell only adds pixels the ray cannot get to,
    so it passes its test more rarely), and none past the 1 x 1 level; at least level 1."""
    reach = max(float(settings.max_steps) * float(settings.stride), 1.0)
    full = int(np.ceil(np.log2(max(shape)))) if max(shape) > 1 else 0
    return max(1, min(full, int(np.ceil(np.log2(reach)))))


FALLBACK_NONE = wp.constant(0)
FALLBACK_PROBE = wp.constant(1)
FALLBACK_BUFFER = wp.constant(2)


@wp.func
def ssr_pixel(cam: Camera, color: wp.array2d(dtype=wp.vec3), depth: wp.array2d(dtype=float),
              p0: wp.vec3, r: wp.vec3, water_depth: wp.array2d(dtype=float), opts: SSROptions,
              hiz: wp.array(dtype=wp.vec3)):
    """Algorithm 1 for one reflective pixel at ``p0`` with mirror direction ``r`` (module
    docstring, :mod:`warpwater.render.ssr_march`): (SSR colour, confidence, status)."""
    if wp.dot(r, cam.forward) <= 1.0e-4:
        return wp.vec3(0.0), 0.0, STATUS_TOWARD_CAMERA
    p1 = p0 + r * opts.max_distance
    q0 = camera_project(cam, p0)
    q1 = camera_project(cam, p1)
    if q0[2] <= 0.0:
        return wp.vec3(0.0), 0.0, STATUS_OFFSCREEN
    iz0 = 1.0 / q0[2]
    iz1 = 1.0 / q1[2]
    a = iz0 * (p0 - cam.position)
    e = iz1 * (p1 - cam.position) - a
    diz = iz1 - iz0
    cy = cam.position[1]
    dr = q1[0] - q0[0]
    dc = q1[1] - q0[1]
    npix = wp.max(wp.abs(dr), wp.abs(dc))
    if npix < 1.0e-3:
        return wp.vec3(0.0), 0.0, STATUS_MISS
    ds = opts.stride / npix
    h = cam.height
    w = cam.width
    m = MarchResult()
    if opts.hiz_levels > 0:
        m = hiz_march(cam, depth, water_depth, hiz, opts, a, e, iz0, diz, q0, dr, dc, ds)
    else:
        m = linear_march(cam, depth, water_depth, opts, a, e, iz0, diz, q0, dr, dc, ds)
    if m.s_hit < 0.0:
        return wp.vec3(0.0), 0.0, m.status
    s_hit = m.s_hit
    slack = m.slack
    lo = m.s_prev
    hi = s_hit
    for _k in range(opts.refine_steps):
        mid = 0.5 * (lo + hi)
        row = q0[0] + mid * dr
        col = q0[1] + mid * dc
        sd = depth[int(row), int(col)]
        rd_mid, _y = march_distance_height(a, e, iz0, diz, cy, mid)
        if rd_mid >= sd:
            hi = mid
        else:
            lo = mid
    row = q0[0] + hi * dr
    col = q0[1] + hi * dc
    ri = wp.clamp(int(row), 0, h - 1)
    ci = wp.clamp(int(col), 0, w - 1)
    # the bisection may end on a nearer surface's edge: accept only within the thickness
    rd, _y = march_distance_height(a, e, iz0, diz, cy, hi)
    sd = depth[ri, ci]
    if rd < sd - slack or rd > sd + slack:
        ri = wp.clamp(int(q0[0] + s_hit * dr), 0, h - 1)
        ci = wp.clamp(int(q0[1] + s_hit * dc), 0, w - 1)
        row = q0[0] + s_hit * dr
        col = q0[1] + s_hit * dc
    return color[ri, ci], edge_weight(row, col, h, w, opts.edge_fade), STATUS_HIT


@wp.kernel(module="unique", module_options=KERNEL_OPTIONS)
def ssr_kernel(cam: Camera, color: wp.array2d(dtype=wp.vec3), depth: wp.array2d(dtype=float),
               position: wp.array2d(dtype=wp.vec3), normal: wp.array2d(dtype=wp.vec3),
               mask: wp.array2d(dtype=wp.int32), water_depth: wp.array2d(dtype=float), opts: SSROptions,
               hiz: wp.array(dtype=wp.vec3), fallback_mode: int, probe: ProbeArgs, roughness: float,
               tile_rows: int, ssr_color: wp.array2d(dtype=wp.vec3), confidence: wp.array2d(dtype=float),
               status: wp.array2d(dtype=wp.int32), fallback: wp.array2d(dtype=wp.vec3),
               reflection: wp.array2d(dtype=wp.vec3), band_start: int):
    """One pass per pixel (a 1-D launch, :func:`~warpwater.render.camera.tile_pixel`): :func:`ssr_pixel`, the fallback
    where its confidence w < 1 (probe lookup along r, a given buffer, or black) and the blend
    w L_ssr + (1 - w) L_fallback. ``fallback`` is written unless it is the caller's buffer
    (FALLBACK_BUFFER)."""
    i, j = tile_pixel(wp.tid() + band_start, cam.width, tile_rows, 32 // tile_rows)
    if i >= cam.height or j >= cam.width:
        return
    c = wp.vec3(0.0)
    w = float(0.0)
    st = STATUS_NONE
    fb = wp.vec3(0.0)
    reflective = mask[i, j] != 0
    p0 = wp.vec3(0.0)
    r = wp.vec3(0.0)
    if reflective:
        p0 = position[i, j]
        r = view_reflection(cam, p0, normal[i, j])
        if fallback_mode == FALLBACK_PROBE:
            fb = probe_lookup(probe, p0, r, roughness)
    # the fallback stored before the march (the caller's buffer already holds it) and read back
    # for the blend: no registers held over the march
    if fallback_mode != FALLBACK_BUFFER:
        fallback[i, j] = fb
    if reflective:
        c, w, st = ssr_pixel(cam, color, depth, p0, r, water_depth, opts, hiz)
    ssr_color[i, j] = c
    confidence[i, j] = w
    status[i, j] = st
    reflection[i, j] = w * c + (1.0 - w) * fallback[i, j]


# --------------------------------------------------------------------------------------------
# host API


def screen_space_reflections(buffers: dict, camera: Camera, fallback=None, settings: SSRSettings | None = None,
                             device=None, roughness: float = 0.0, out: dict | None = None,
                             **kwargs) -> dict[str, wp.array]:
    """SSR post-process (Algorithm 1) over a frame's buffers.

    Args:
        buffers: dict with ``color``, ``depth``, ``position``, ``normal``, ``mask`` (module table;
            a ``Renderer.buffers`` dict works as is), numpy or Warp arrays.
        camera: the frame's :class:`~warpwater.render.camera.Camera`.
        fallback: what a miss shows: a :class:`~warpwater.render.probes.ReflectionProbe` (sky
            cubemap or captured probe, looked up along r at ``roughness``), an
            :class:`~warpwater.render.environment.EnvironmentMap` (baked to a 32^2 sky cubemap),
            or an ``(H, W)`` vec3 buffer (e.g. a planar reflection: the hybrid); None = black.
        settings: :class:`SSRSettings` (or pass its fields as keyword arguments).
        device: Warp device.
        out: the result of a previous call at the same size on the same device: its arrays are
            reused (no allocation and no host copy, so a frame's pass can be recorded in a CUDA
            graph); they are overwritten.

    Returns:
        dict of (H, W) device arrays: ``reflection`` (blended radiance), ``ssr`` (SSR colour at
        hits), ``confidence`` (0..1), ``status`` (int32 codes, module docstring), ``fallback``;
        plus ``hiz`` (the depth pyramid) and bookkeeping for ``out=``.
    """
    from .environment import EnvironmentMap

    device = resolve_device(device)
    if settings is not None and kwargs:
        raise WarpwaterError(f"pass settings or SSR keyword arguments, not both (got {sorted(kwargs)})")
    if settings is None:
        try:
            settings = SSRSettings(**kwargs)
        except TypeError as e:
            raise WarpwaterError(f"unknown SSR setting: {e}; allowed: max_steps, stride, thickness, refine_steps, "
                                 f"max_distance, edge_fade, method, max_iterations") from None
    opts = settings.struct()
    b = frame_buffers(buffers, camera, device)
    shape = (camera.height, camera.width)
    keep = _reusable(out, shape, device)
    ssr = _kept(keep, "ssr", shape, wp.vec3, device)
    conf = _kept(keep, "confidence", shape, float, device)
    status = _kept(keep, "status", shape, wp.int32, device)
    refl = _kept(keep, "reflection", shape, wp.vec3, device)
    if "water_depth" in buffers:
        wdepth = as_buffer("water_depth", buffers["water_depth"], "float", shape, device)
    else:
        wdepth = keep.get("no_water")
        if wdepth is None:
            wdepth = wp.full(shape, float("inf"), dtype=float, device=device)
    hiz = keep.get("hiz")
    if settings.method == "hiz":
        hiz = build_hiz(b["depth"], wdepth, device, hiz, camera, hiz_top_level(settings, shape))
        opts.hiz_levels = hiz.levels
        opts.hiz_pitch = hiz.pitch
        opts.hiz_cells = hiz.pitch * hiz.rows
    elif hiz is None:
        hiz = HiZ(wp.zeros(1, dtype=wp.vec3, device=device), 0, 0, 0, ())
    if isinstance(fallback, EnvironmentMap):
        fallback = ReflectionProbe.from_environment(fallback, resolution=64, levels=1)
    own = keep.get("own_fallback")  # a buffer this function allocated (never the caller's)
    probe = _no_probe(device) if not isinstance(fallback, ReflectionProbe) else None
    if isinstance(fallback, ReflectionProbe):
        if fallback.device != device:
            raise WarpwaterError(f"the probe lives on {fallback.device}, the pass on {device}")
        mode, probe = FALLBACK_PROBE, fallback.struct()
        fb = own = _kept(keep, "own_fallback", shape, wp.vec3, device)
    elif fallback is None:
        mode = FALLBACK_NONE
        fb = own = _kept(keep, "own_fallback", shape, wp.vec3, device)
    else:
        mode = FALLBACK_BUFFER
        fb = as_buffer("fallback", fallback, "vec3", shape, device)
    rough = float(check_range("roughness", roughness, 0.0, 1.0))
    tile_rows = check_choice("SSR_TILE_ROWS", SSR_TILE_ROWS, (1, 2, 4, 8))
    kernel = with_max_registers(ssr_kernel, SSR_MAX_REGISTERS, device, fast_math=SSR_FAST_MATH)
    bands.launch(kernel, tile_launch_size(*shape, tile_rows, 32 // tile_rows),
                 [camera, b["color"], b["depth"], b["position"], b["normal"], b["mask"], wdepth, opts,
                  hiz.data, int(mode), probe, rough, tile_rows],
                 [ssr, conf, status, fb, refl], device, SSR_BLOCK_DIM)
    result = {"reflection": refl, "ssr": ssr, "confidence": conf, "status": status, "fallback": fb, "hiz": hiz,
              "own_fallback": own, "shape": shape, "device": device}
    if "water_depth" not in buffers:
        result["no_water"] = wdepth
    return result


def _no_probe(device):
    """A 2^2-texel probe, the unused ProbeArgs of a pass without a probe fallback."""
    return _no_probe_on(str(device))


@functools.cache
def _no_probe_on(device: str):
    from .environment import EnvironmentMap

    sky = EnvironmentMap.constant((0.0, 0.0, 0.0), device=device)
    return ReflectionProbe.from_environment(sky, resolution=2, levels=1).struct()


def _kept(keep: dict, key: str, shape, dtype, device) -> wp.array:
    a = keep.get(key)
    return a if a is not None and a.dtype == dtype else _zeros(shape, dtype, device)


def _reusable(out, shape, device) -> dict:
    """The arrays of a previous result ``out`` when it has this frame's size and device, else {}."""
    if not out:
        return {}
    if out.get("shape") != shape or str(out.get("device")) != str(device):
        return {}
    return out
