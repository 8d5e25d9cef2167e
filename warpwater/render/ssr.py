"""Screen-space reflections (survey II.A, Algorithm 1) and the shared reflection-pass plumbing.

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

**March** (per reflective pixel): v = normalize(p - c), r = v - 2 (v . n) n. A ray with
r . forward <= 0 turns toward the camera: fallback. Otherwise the world segment
p .. p + r D (D = ``max_distance``) is projected to pixels q0 .. q1 and walked in screen space
``stride`` pixels per step for at most ``max_steps`` steps; at screen parameter s the ray point
is perspective-correct, X(s) = lerp(p / z0, (p + r D) / z1, s) / lerp(1 / z0, 1 / z1, s) (z the
view depth), and its distance |X(s) - c| is compared with the depth buffer at that pixel. A
**hit** is depth <= |X - c| <= depth + ``thickness`` + (the distance the ray's |X - c| grew in
that step, so a coarse stride cannot step over a surface); then ``refine_steps`` bisections between
the last two samples (above / below the depth buffer) locate it, and the colour buffer is read
there (nearest pixel). Leaving the screen or reaching s = 1 / ``max_steps`` without a hit is a
miss. That is ``method="linear"``; the default ``method="hiz"`` walks the same reach
(``max_steps`` x ``stride`` pixels) through a pyramid of the depth buffer's (and the water
distance's) minimum over 2^L x 2^L blocks: a block the ray crosses entirely in front of its
minimum depth (the ray's distance is convex along it, so its largest value over the block is
at an end) holds no hit and is skipped, the level going up; otherwise the level goes down, and
at level 0 each pixel the ray crosses is tested with the ray's distance over the whole pixel
(entry to exit), so a surface crossed mid-pixel is found too (Uludag, "Hi-Z Screen-Space Cone-
Traced Reflections", GPU Pro 5, for the min-pyramid traversal). **Confidence** w = smoothstep(0, 1, e / (``edge_fade`` min(W, H))) with e the hit's
distance to the nearest screen edge [pixels] (w = 1 with ``edge_fade`` = 0), 0 on a miss; the
reflection is w L_ssr + (1 - w) L_fallback, the fallback being a probe / sky cubemap lookup along
r (:mod:`warpwater.render.probes`) or any ``(H, W)`` fallback buffer (planar reflection:
the hybrid).

``status`` per pixel: 0 not reflective, 1 SSR hit, 2 miss, 3 left the screen, 4 toward camera,
5 the Hi-Z march spent its ``max_iterations`` cell visits before its reach (a miss).

Compositing: :func:`composite_reflection` replaces the primary mirror reflection of a frame,
out = color + mask F (L_new - L_old); with ``L_old`` from :func:`traced_reflection` (the
ray-traced single-bounce reflection) this swaps the ray-traced reflection for the pass's, the
rest of the frame (refraction, sun lobe, absorption) unchanged, so the error against the
ray-traced frame is the technique's alone. Pixels whose mirror ray meets the water again
(grazing ripples: the ray tracer followed an inter-reflection no screen-space technique
models) keep the ray tracer's value (``single`` mask of :func:`traced_reflection`).
"""

import functools
from dataclasses import dataclass
from typing import NamedTuple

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
from .camera import Camera, camera_project, camera_ray, tile_launch_size, tile_pixel
from .environment import Environment
from .optics import reflect
from .probes import ProbeArgs, ReflectionProbe, probe_lookup
from .raytrace import RenderOptions, SceneArgs, hit_radiance, offset_origin, trace_scene, trace_water

wp.set_module_options(KERNEL_OPTIONS)

STATUS_NONE = 0
STATUS_HIT = 1
STATUS_MISS = 2
STATUS_OFFSCREEN = 3
STATUS_TOWARD_CAMERA = 4
STATUS_OUT_OF_STEPS = 5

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


@wp.struct
class SSROptions:
    max_steps: int
    stride: float
    thickness: float
    refine_steps: int
    max_distance: float
    edge_fade: float
    hiz_levels: int
    """Levels of the min-depth pyramid the march may skip through (0: the linear march)."""
    max_iterations: int
    """Most pyramid cells a Hi-Z march visits."""
    hiz_pitch: int
    """Padded pixel columns of the pyramid (:class:`HiZ`)."""
    hiz_cells: int
    """Padded pixels of the pyramid, pitch x rows."""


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


# --------------------------------------------------------------------------------------------
# buffer input


_KINDS = {"vec3": (wp.vec3, np.float32, 3), "float": (wp.float32, np.float32, 0), "int": (wp.int32, np.int32, 0)}


def as_buffer(name: str, value, kind: str, shape: tuple[int, int], device) -> wp.array:
    """``value`` (numpy or wp.array) as an ``(H, W)`` Warp array of ``kind`` on ``device``; clear
    errors for wrong shapes, dtypes or devices (no silent conversion of Warp arrays)."""
    dtype, np_dtype, comps = _KINDS[kind]
    want = f"({shape[0]}, {shape[1]}{', 3' if comps else ''})"
    if isinstance(value, wp.array):
        if value.dtype != dtype or value.ndim != 2:
            raise WarpwaterError(f"buffer {name} must be a 2-D wp.array of {dtype.__name__}, got ndim={value.ndim}, "
                                 f"dtype={getattr(value.dtype, '__name__', value.dtype)}")
        if tuple(value.shape) != tuple(shape):
            raise WarpwaterError(f"buffer {name} has shape {tuple(value.shape)}, expected {tuple(shape)}")
        if value.device != device:
            raise WarpwaterError(f"buffer {name} lives on {value.device}, the pass on {device}")
        return value
    arr = np.asarray(value)
    if arr.dtype.kind not in ("f", "i", "u", "b"):
        raise WarpwaterError(f"buffer {name} must be numeric, got dtype {arr.dtype}")
    if kind == "int" and arr.dtype.kind == "f":
        raise WarpwaterError(f"buffer {name} must be an integer (0/1) array, got dtype {arr.dtype}")
    expect = shape + ((3,) if comps else ())
    if arr.shape != expect:
        raise WarpwaterError(f"buffer {name} has shape {arr.shape}, expected {want}")
    if kind != "int":
        bad = np.isnan(arr) if kind == "float" else ~np.isfinite(arr)
        if np.any(bad):
            raise WarpwaterError(f"buffer {name} contains {'NaN' if kind == 'float' else 'non-finite'} values")
    return wp.array(np.ascontiguousarray(arr, np_dtype), dtype=dtype, device=device)


def frame_buffers(buffers: dict, camera: Camera, device, names=("color", "depth", "position", "normal", "mask")):
    """Validate an external buffer dict (keys above, or a ``Renderer.buffers`` dict) for ``camera``."""
    aliases = {"color": "scene_color", "position": "water_position", "normal": "water_normal", "mask": "water_mask"}
    kinds = {"color": "vec3", "depth": "float", "position": "vec3", "normal": "vec3", "mask": "int",
             "fresnel": "float"}
    shape = (camera.height, camera.width)
    out = {}
    for n in names:
        # a Renderer.buffers dict: its "color" is the final frame, reflect "scene_color"
        key = aliases[n] if n in aliases and aliases[n] in buffers else n
        if n == "fresnel" and key not in buffers:
            key = "water_fresnel"
        if key not in buffers:
            raise WarpwaterError(f"buffers must contain {n!r} (or {aliases.get(n, 'water_' + n)!r}); got {sorted(buffers)}")
        out[n] = as_buffer(n, buffers[key], kinds[n], shape, device)
    return out


# --------------------------------------------------------------------------------------------
# device functions / kernels


@wp.func
def view_reflection(cam: Camera, p: wp.vec3, n: wp.vec3) -> wp.vec3:
    """Mirror direction r = v - 2 (v . n) n of the view ray v = normalize(p - c) (n faced to v)."""
    v = wp.normalize(p - cam.position)
    nn = n
    if wp.dot(nn, v) > 0.0:
        nn = -nn
    return reflect(v, nn)


@wp.func
def march_distance_height(a: wp.vec3, e: wp.vec3, iz0: float, diz: float, cy: float, s: float):
    """(|X(s) - c|, X(s)_y) of the perspective-correct ray point at screen parameter s,
    X(s) = ((1 - s) p0 / z0 + s p1 / z1) / ((1 - s) / z0 + s / z1), with one division:
    X(s) - c = (a + s e) / (iz0 + s diz), a = (p0 - c) / z0, e = (p1 - c) / z1 - a,
    diz = 1 / z1 - 1 / z0."""
    u = a + s * e
    inv = 1.0 / (iz0 + s * diz)
    return wp.length(u) * inv, cy + u[1] * inv


@wp.func
def above_water(cam: Camera, y: float, rd: float, water_top: float, pixel_angle: float) -> bool:
    """True if no pixel can see water in front of X (height ``y``, camera distance ``rd``): the
    camera and X are above the highest water point seen (``water_top``), X by a margin of
    2 |X - c| x the pixel angle (pixel-centre vs exact view ray). Along a view ray from a camera
    above all visible water the height falls, so a point higher than the water seen at its
    pixel lies in front of it."""
    if cam.position[1] <= water_top:
        return False
    return y > water_top + 2.0 * pixel_angle * rd


@wp.func
def edge_weight(row: float, col: float, h: int, w: int, fade: float) -> float:
    if fade <= 0.0:
        return 1.0
    e = wp.min(wp.min(row, float(h) - row), wp.min(col, float(w) - col))
    x = wp.clamp(e / (fade * float(wp.min(h, w))), 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


@wp.struct
class MarchResult:
    """Outcome of a march: ``s_hit`` >= 0 on a hit (else ``status`` says why not), the last
    sample in front of the depth buffer ``s_prev`` and the hit's thickness slack."""

    status: int
    s_hit: float
    s_prev: float
    slack: float


@wp.func
def _march_miss(status: int) -> MarchResult:
    m = MarchResult()
    m.status = status
    m.s_hit = -1.0
    m.s_prev = 0.0
    m.slack = 0.0
    return m


@wp.func
def linear_march(cam: Camera, depth: wp.array2d(dtype=float), water_depth: wp.array2d(dtype=float),
                 opts: SSROptions, a: wp.vec3, e: wp.vec3, iz0: float, diz: float, q0: wp.vec3,
                 dr: float, dc: float, ds: float) -> MarchResult:
    """Samples every ``stride`` pixels, at most ``max_steps`` (module docstring)."""
    h = cam.height
    w = cam.width
    st = STATUS_MISS
    s_prev = float(0.0)
    s_hit = float(-1.0)
    done = int(0)
    rd_prev = wp.length(a) / iz0
    slack = float(0.0)
    for k in range(opts.max_steps):
        if done != 0:
            break
        s = wp.min(float(k + 1) * ds, 1.0)
        row = q0[0] + s * dr
        col = q0[1] + s * dc
        if row < 0.0 or col < 0.0 or row >= float(h) or col >= float(w):
            st = STATUS_OFFSCREEN
            done = 1
        else:
            sd = depth[int(row), int(col)]
            rd, _y = march_distance_height(a, e, iz0, diz, cam.position[1], s)
            if rd > water_depth[int(row), int(col)] and s > 0.0:
                done = 1  # the ray went under the water surface seen there: a miss
            # thickness test, widened by the depth the ray advanced in this step
            slack = opts.thickness + (rd - rd_prev)
            if done != 0:
                s_hit = -1.0
            elif rd >= sd and rd <= sd + slack:
                s_hit = s
                done = 1
            elif s >= 1.0:
                done = 1
            else:
                s_prev = s
                rd_prev = rd
    m = _march_miss(st)
    if s_hit >= 0.0:
        m.s_hit = s_hit
        m.s_prev = s_prev
        m.slack = slack
    return m


@wp.func
def hiz_offset(cells: int, level: int) -> int:
    """Start of level L >= 1 in the packed pyramid of N = ``cells`` padded pixels (each level a
    quarter of the one below): O_L = sum_{k=1}^{L-1} N / 4^k = (N - N / 4^(L-1)) / 3."""
    return (cells - (cells >> (2 * level - 2))) // 3


@wp.func
def hiz_cell(hiz: wp.array(dtype=wp.vec3), opts: SSROptions, level: int, r: int, c: int) -> wp.vec3:
    """Cell (r, c) of pyramid level L >= 1 (rows of ``hiz_pitch`` / 2^L cells)."""
    return hiz[hiz_offset(opts.hiz_cells, level) + r * (opts.hiz_pitch >> level) + c]


CLIMB_STREAK = wp.constant(3)
"""After this many cells skipped in a row the Hi-Z march climbs two levels a step, not one (a
climb too far costs one step back down; 1080p bench frame: 9.1 -> 7.6 steps a missing ray)."""


@wp.func
def hiz_march(cam: Camera, depth: wp.array2d(dtype=float), water_depth: wp.array2d(dtype=float),
              hiz: wp.array(dtype=wp.vec3), opts: SSROptions, a: wp.vec3, e: wp.vec3, iz0: float, diz: float, q0: wp.vec3,
              dr: float, dc: float, ds: float) -> MarchResult:
    """Hierarchical march (the ray as in :func:`march_distance_height`): at level L the ray's screen cell of 2^L x 2^L pixels is skipped when
    the ray's distance over it (largest at an end: |X - c| is convex along the ray) stays below
    the cell's minimum depth, and below its minimum water distance unless the ray is
    :func:`above_water` of the cell's highest water point at both ends of the cell (its height
    is linear and the margin convex along the ray, so then it is above over the whole cell): no
    pixel of the cell can then pass the hit test or the under-water test; the level then goes
    up one, else down one; at level 0 the pixel gets the linear march's tests (its under-water
    test waived where the ray is above the water of the pixel's level-1 cell). No climb back
    into a cell that failed while the ray is still in it (a cell holding it fails too: a ray
    running beside a silhouette would otherwise go up and down every cell). Reach:
    s <= max_steps x ds, in at most ``max_iterations`` cells (else status 5)."""
    h = cam.height
    w = cam.width
    s_end = wp.min(float(opts.max_steps) * ds, 1.0)
    px = ds / opts.stride  # one pixel in s
    eps = 1.0e-3 * px
    s = ds
    s_prev = float(0.0)
    rd_prev = wp.length(a) / iz0
    level = int(0)
    top = opts.hiz_levels - 1
    cap = opts.max_iterations
    count = int(0)
    pixel_angle = 2.0 * cam.tan_half_fov_y / float(h)
    cy = cam.position[1]
    inv_dr = float(0.0)
    inv_dc = float(0.0)
    if dr != 0.0:
        inv_dr = 1.0 / dr
    if dc != 0.0:
        inv_dc = 1.0 / dc
    # where the ray leaves the screen: no cell is left past it (the next step then reports it)
    s_screen = float(wp.inf)
    if dr > 0.0:
        s_screen = (float(h) - q0[0]) * inv_dr
    elif dr < 0.0:
        s_screen = -q0[0] * inv_dr
    if dc > 0.0:
        s_screen = wp.min(s_screen, (float(w) - q0[1]) * inv_dc)
    elif dc < 0.0:
        s_screen = wp.min(s_screen, -q0[1] * inv_dc)
    # the ray where it enters the current cell (s); the cell is the one holding s + eps
    rd_a, y_a = march_distance_height(a, e, iz0, diz, cy, s)
    streak = int(0)  # cells skipped in a row: from CLIMB_STREAK on the level climbs two at a time
    fail_level = int(-1)  # the last cell that failed its test: no climb back into it
    fail_r = int(0)
    fail_c = int(0)
    while s < s_end and count < cap:
        count += 1
        row = q0[0] + (s + eps) * dr
        col = q0[1] + (s + eps) * dc
        if row < 0.0 or col < 0.0 or row >= float(h) or col >= float(w):
            return _march_miss(STATUS_OFFSCREEN)
        ri = int(row)
        ci = int(col)
        cr = ri >> level
        cc = ci >> level
        size = 1 << level
        s_exit = wp.min(s_end, s_screen)
        if dr > 0.0:
            s_exit = wp.min(s_exit, (float((cr + 1) * size) - q0[0]) * inv_dr)
        elif dr < 0.0:
            s_exit = wp.min(s_exit, (float(cr * size) - q0[0]) * inv_dr)
        if dc > 0.0:
            s_exit = wp.min(s_exit, (float((cc + 1) * size) - q0[1]) * inv_dc)
        elif dc < 0.0:
            s_exit = wp.min(s_exit, (float(cc * size) - q0[1]) * inv_dc)
        s_exit = wp.max(s_exit, s + eps)
        # the ray's camera distance where it leaves this cell (rd_b; rd_a: where it enters)
        rd_b, y_b = march_distance_height(a, e, iz0, diz, cy, s_exit)
        advance = bool(False)
        if level == 0:
            # a hit when [rd_a, rd_b] meets [depth, depth + thickness], also when it crosses mid-pixel
            if rd_a > water_depth[ri, ci]:
                wtop = float(wp.inf)
                if top > 0:
                    wtop = hiz_cell(hiz, opts, 1, ri >> 1, ci >> 1)[2]
                if not above_water(cam, y_a, rd_a, wtop, pixel_angle):
                    return _march_miss(STATUS_MISS)  # under the water seen there
            sd = depth[ri, ci]
            lo_rd = wp.min(rd_a, rd_b)
            hi_rd = wp.max(rd_a, rd_b)
            if hi_rd >= sd and lo_rd <= sd + opts.thickness + wp.max(rd_a - rd_prev, 0.0):
                m = _march_miss(STATUS_HIT)
                m.slack = opts.thickness + (hi_rd - lo_rd) + wp.max(rd_a - rd_prev, 0.0)
                if rd_a >= sd:
                    m.s_hit = s + eps  # inside this pixel (s itself lies on its edge)
                    m.s_prev = s_prev
                else:
                    m.s_hit = s_exit
                    m.s_prev = s + eps
                return m
            s_prev = s + eps
            rd_prev = rd_a
            advance = True
        else:
            v = hiz_cell(hiz, opts, level, cr, cc)
            rmax = wp.max(rd_a, rd_b)
            if rmax < v[0]:
                if rmax <= v[1]:
                    advance = True
                elif above_water(cam, y_a, rd_a, v[2], pixel_angle):
                    advance = above_water(cam, y_b, rd_b, v[2], pixel_angle)
            if advance:
                s_prev = s_exit
                rd_prev = rd_b
            else:
                fail_level = level
                fail_r = cr
                fail_c = cc
                level -= 1
                streak = 0
        if advance:
            s = s_exit
            y_a = y_b
            rd_a = rd_b
            streak += 1
            up = int(1)
            if streak >= CLIMB_STREAK:
                up = 2
            target = wp.min(level + up, top)
            if fail_level > level and fail_level <= target:
                # a cell holding the failed one fails too: climb only once the ray has left it
                if (int(q0[0] + (s + eps) * dr) >> fail_level) == fail_r and (
                        int(q0[1] + (s + eps) * dc) >> fail_level) == fail_c:
                    target = fail_level - 1
            level = target
    if s < s_end:
        return _march_miss(STATUS_OUT_OF_STEPS)
    return _march_miss(STATUS_MISS)


@wp.func
def pixel_water_height(cam: Camera, measure: int, wd: float, i: int, j: int) -> float:
    """Height c_y + t d_y of the water seen at pixel (i, j) at distance ``wd`` along its centre
    ray; -inf where none (``wd`` = +inf), +inf when ``measure`` is 0 (no camera: unknown)."""
    if measure == 0:
        return wp.inf
    if wd == wp.inf:
        return -wp.inf
    o, d = camera_ray(cam, i, j)
    return o[1] + wd * d[1]


@wp.func
def hiz_merge(a: wp.vec3, b: wp.vec3) -> wp.vec3:
    """Pyramid cells merged: (min depth, min water distance, max water height)."""
    return wp.vec3(wp.min(a[0], b[0]), wp.min(a[1], b[1]), wp.max(a[2], b[2]))


@wp.func
def hiz_empty() -> wp.vec3:
    """The merge's identity (no pixel): (+inf, +inf, -inf)."""
    return wp.vec3(wp.inf, wp.inf, -wp.inf)


@wp.kernel
def hiz_base_kernel(cam: Camera, measure: int, depth: wp.array2d(dtype=float), water_depth: wp.array2d(dtype=float),
                    data: wp.array(dtype=wp.vec3), l1_pitch: int, l1_w: int, l1_h: int, l2: int, l2_pitch: int):
    """Levels 1 and 2 of the pyramid straight from the buffers (level 0 is the buffers
    themselves), one thread per level-2 cell (4 x 4 pixels); ``l2`` < 0: level 1 only, one
    thread per level-1 cell. A cell holds (min depth, min water distance, max height of the
    water seen, :func:`pixel_water_height`)."""
    i, j = wp.tid()
    h = depth.shape[0]
    w = depth.shape[1]
    n = 2
    if l2 < 0:
        n = 1
    m2 = hiz_empty()
    for a in range(n):
        for b in range(n):
            ci = n * i + a
            cj = n * j + b
            if ci < l1_h and cj < l1_w:
                m1 = hiz_empty()
                for di in range(2):
                    for dj in range(2):
                        pi = 2 * ci + di
                        pj = 2 * cj + dj
                        if pi < h and pj < w:
                            wd = water_depth[pi, pj]
                            m1 = hiz_merge(m1, wp.vec3(depth[pi, pj], wd, pixel_water_height(cam, measure, wd, pi, pj)))
                data[ci * l1_pitch + cj] = m1
                m2 = hiz_merge(m2, m1)
    if l2 >= 0:
        data[l2 + i * l2_pitch + j] = m2


@wp.func
def hiz_block(data: wp.array(dtype=wp.vec3), src: int, src_pitch: int, src_w: int, src_h: int, i: int,
              j: int) -> wp.vec3:
    """The 2 x 2 block (2i.., 2j..) of the level at ``src`` merged (edges: what exists)."""
    m = hiz_empty()
    for di in range(2):
        for dj in range(2):
            si = 2 * i + di
            sj = 2 * j + dj
            if si < src_h and sj < src_w:
                m = hiz_merge(m, data[src + si * src_pitch + sj])
    return m


@wp.kernel
def hiz_reduce_kernel(data: wp.array(dtype=wp.vec3), src: int, src_pitch: int, src_w: int, src_h: int, dst: int,
                      dst_pitch: int):
    """Level L + 1 from level L (:func:`hiz_block`)."""
    i, j = wp.tid()
    data[dst + i * dst_pitch + j] = hiz_block(data, src, src_pitch, src_w, src_h, i, j)


@wp.kernel
def hiz_reduce2_kernel(data: wp.array(dtype=wp.vec3), src: int, src_pitch: int, src_w: int, src_h: int, mid: int,
                       mid_pitch: int, mid_w: int, mid_h: int, dst: int, dst_pitch: int):
    """Levels L + 1 and L + 2 from level L in one launch: each thread writes its 2 x 2 cells of
    L + 1 and their merge to L + 2."""
    i, j = wp.tid()
    m = hiz_empty()
    for di in range(2):
        for dj in range(2):
            mi = 2 * i + di
            mj = 2 * j + dj
            if mi < mid_h and mj < mid_w:
                v = hiz_block(data, src, src_pitch, src_w, src_h, mi, mj)
                data[mid + mi * mid_pitch + mj] = v
                m = hiz_merge(m, v)
    data[dst + i * dst_pitch + j] = m


class HiZ(NamedTuple):
    """Min-depth pyramid of a frame (:func:`build_hiz`): ``data`` holds levels 1 .. levels - 1
    (level 0 is the depth and water buffers themselves), each cell (min depth, min water
    distance, max water height). The image is padded to ``pitch`` x ``rows`` pixels, multiples
    of 2^(levels - 1), so level L has rows of pitch / 2^L cells and starts at
    :func:`hiz_offset` (no offset table to load); ``dims[L]`` is its (rows, columns) that hold
    pixels, the rest is never read."""

    data: wp.array
    levels: int
    pitch: int
    rows: int
    dims: tuple

    def offset(self, lv: int) -> int:
        """Start of level ``lv`` in ``data`` (:func:`hiz_offset`)."""
        n = self.pitch * self.rows
        return (n - (n >> (2 * lv - 2))) // 3

    def level(self, lv: int) -> np.ndarray:
        """Level ``lv`` >= 1 as an (h, w, 3) numpy array (readback)."""
        if not 1 <= lv < self.levels:
            raise WarpwaterError(f"level must be in [1, {self.levels - 1}], got {lv}")
        ph, pw = self.rows >> lv, self.pitch >> lv
        h, w = self.dims[lv]
        o = self.offset(lv)
        return self.data.numpy()[o:o + ph * pw].reshape(ph, pw, 3)[:h, :w]

    def water_top(self) -> float:
        """Height of the highest water point the frame's camera sees (max over the top level's
        cells; readback)."""
        if self.levels < 2:
            return float("inf")
        return float(self.level(self.levels - 1)[..., 2].max())


def hiz_top_level(settings: "SSRSettings", shape: tuple[int, int]) -> int:
    """Top pyramid level a march of ``settings`` uses: the first whose cells span the reach R =
    max_steps x stride pixels (2^L >= R; a wider cell only adds pixels the ray cannot get to,
    so it passes its test more rarely), and none past the 1 x 1 level; at least level 1."""
    reach = max(float(settings.max_steps) * float(settings.stride), 1.0)
    full = int(np.ceil(np.log2(max(shape)))) if max(shape) > 1 else 0
    return max(1, min(full, int(np.ceil(np.log2(reach)))))


def build_hiz(depth: wp.array, water_depth: wp.array, device, reuse: HiZ | None = None, camera=None,
              top_level: int | None = None) -> HiZ:
    """The :class:`HiZ` pyramid of min (depth, water distance) and max water height over 2^L
    blocks, levels 1 .. ``top_level`` (None: up to 1 x 1); the heights need the frame's
    ``camera`` (without one they are +inf and the march never drops its water test); ``reuse``:
    a previous result for the same size, refilled in place (kernel launches only, no atomics)."""
    h, w = depth.shape
    dims = [(h, w)]
    while dims[-1] != (1, 1) and (top_level is None or len(dims) <= top_level):
        ph, pw = dims[-1]
        dims.append(((ph + 1) // 2, (pw + 1) // 2))
    top = len(dims) - 1
    k = 1 << top
    pitch, rows = -(-w // k) * k, -(-h // k) * k
    n = pitch * rows
    offsets = [0, 0] + [(n - (n >> (2 * lv - 2))) // 3 for lv in range(2, top + 2)]
    pitches = [pitch >> lv for lv in range(top + 1)]
    size = max(offsets[top + 1], 1)
    if reuse is not None and reuse.levels == len(dims) and reuse.data.shape[0] == size and reuse.pitch == pitch \
            and reuse.rows == rows:
        data = reuse.data
    else:
        data = wp.empty(size, dtype=wp.vec3, device=device)

    measure = 0 if camera is None else 1
    cam = Camera() if camera is None else camera
    if len(dims) > 1:
        (h1, w1) = dims[1]
        if len(dims) > 2:
            (h2, w2) = dims[2]
            wp.launch(hiz_base_kernel, dim=(h2, w2), device=device,
                      inputs=[cam, measure, depth, water_depth, data, pitches[1], w1, h1, offsets[2], pitches[2]])
            lv = 3
        else:
            wp.launch(hiz_base_kernel, dim=(h1, w1), device=device,
                      inputs=[cam, measure, depth, water_depth, data, pitches[1], w1, h1, -1, 0])
            lv = 2
        while lv < len(dims):  # two levels a launch where two are left
            (sh, sw), (mh, mw) = dims[lv - 1], dims[lv]
            src = [data, offsets[lv - 1], pitches[lv - 1], sw, sh]
            if lv + 1 < len(dims):
                dh, dw = dims[lv + 1]
                wp.launch(hiz_reduce2_kernel, dim=(dh, dw), device=device,
                          inputs=src + [offsets[lv], pitches[lv], mw, mh, offsets[lv + 1], pitches[lv + 1]])
                lv += 2
            else:
                wp.launch(hiz_reduce_kernel, dim=(mh, mw), device=device, inputs=src + [offsets[lv], pitches[lv]])
                lv += 1
    return HiZ(data, len(dims), pitch, rows, tuple(dims))


FALLBACK_NONE = wp.constant(0)
FALLBACK_PROBE = wp.constant(1)
FALLBACK_BUFFER = wp.constant(2)


@wp.func
def ssr_pixel(cam: Camera, color: wp.array2d(dtype=wp.vec3), depth: wp.array2d(dtype=float),
              p0: wp.vec3, r: wp.vec3, water_depth: wp.array2d(dtype=float), opts: SSROptions,
              hiz: wp.array(dtype=wp.vec3)):
    """Algorithm 1 for one reflective pixel at ``p0`` with mirror direction ``r`` (module
    docstring): (SSR colour, confidence, status)."""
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
               reflection: wp.array2d(dtype=wp.vec3)):
    """One pass per pixel (a 1-D launch, :func:`~warpwater.render.camera.tile_pixel`): :func:`ssr_pixel`, the fallback
    where its confidence w < 1 (probe lookup along r, a given buffer, or black) and the blend
    w L_ssr + (1 - w) L_fallback. ``fallback`` is written unless it is the caller's buffer
    (FALLBACK_BUFFER)."""
    i, j = tile_pixel(wp.tid(), cam.width, tile_rows, 32 // tile_rows)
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


@wp.kernel
def probe_reflection_kernel(cam: Camera, position: wp.array2d(dtype=wp.vec3), normal: wp.array2d(dtype=wp.vec3),
                            mask: wp.array2d(dtype=wp.int32), probe: ProbeArgs, roughness: float,
                            out: wp.array2d(dtype=wp.vec3)):
    """Cubemap / probe reflection: probe_lookup(p, r, roughness) at each reflective pixel."""
    i, j = wp.tid()
    if mask[i, j] == 0:
        out[i, j] = wp.vec3(0.0)
        return
    p = position[i, j]
    out[i, j] = probe_lookup(probe, p, view_reflection(cam, p, normal[i, j]), roughness)


@wp.kernel
def traced_reflection_kernel(cam: Camera, scene: SceneArgs, env_reflected: Environment, opts: RenderOptions,
                             position: wp.array2d(dtype=wp.vec3), normal: wp.array2d(dtype=wp.vec3),
                             mask: wp.array2d(dtype=wp.int32), out: wp.array2d(dtype=wp.vec3),
                             single: wp.array2d(dtype=wp.int32)):
    """Ray-traced single-bounce mirror reflection: shade the first opaque hit along r, else the sky;
    ``single`` = 1 unless the mirror ray meets the water again first (grazing ripples)."""
    i, j = wp.tid()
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
                     old_refl: wp.array2d(dtype=wp.vec3), out: wp.array2d(dtype=wp.vec3)):
    """out = color + mask F (L_new - L_old)."""
    i, j = wp.tid()
    c = color[i, j]
    if mask[i, j] != 0:
        c = c + fresnel[i, j] * (new_refl[i, j] - old_refl[i, j])
    out[i, j] = c


# --------------------------------------------------------------------------------------------
# host API


def _zeros(shape, dtype, device):
    return wp.zeros(shape, dtype=dtype, device=device)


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
    wp.launch(kernel, dim=tile_launch_size(*shape, tile_rows, 32 // tile_rows), device=device, block_dim=SSR_BLOCK_DIM,
              inputs=[camera, b["color"], b["depth"], b["position"], b["normal"], b["mask"], wdepth, opts,
                      hiz.data, int(mode), probe, rough, tile_rows],
              outputs=[ssr, conf, status, fb, refl])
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
    wp.launch(probe_reflection_kernel, dim=shape, device=device,
              inputs=[camera, b["position"], b["normal"], b["mask"], probe.struct(), rough], outputs=[out])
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
    wp.launch(traced_reflection_kernel, dim=shape, device=dev,
              inputs=[camera, scene.device_args(dev), scene.environment.struct(False), renderer.options,
                      b["position"], b["normal"], b["mask"]], outputs=[out, single])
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
    wp.launch(composite_kernel, dim=shape, inputs=[c, m, f, r, o], outputs=[out], device=device)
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
