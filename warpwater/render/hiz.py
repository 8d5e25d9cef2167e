"""Hi-Z pyramid of a frame for the SSR march (:mod:`warpwater.render.ssr_march`): over 2^L x 2^L
pixel blocks, levels 1 and up (level 0 is the depth and water buffers themselves), each cell
holds (min depth, min water distance, max height of the water seen, c_y + t d_y along the pixel
rays). Levels are packed over the image padded to multiples of 2^top, so level L starts at
(N - N / 4^(L-1)) / 3 for N padded pixels (:func:`hiz_offset`: no offset table); built two levels
a launch, no atomics (Uludag, "Hi-Z Screen-Space Cone-Traced Reflections", GPU Pro 5, for the
min-pyramid traversal).
"""

from typing import NamedTuple

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError
from .camera import Camera, camera_ray

wp.set_module_options(KERNEL_OPTIONS)


@wp.func
def hiz_offset(cells: int, level: int) -> int:
    """Start of level L >= 1 in the packed pyramid of N = ``cells`` padded pixels (each level a
    quarter of the one below): O_L = sum_{k=1}^{L-1} N / 4^k = (N - N / 4^(L-1)) / 3."""
    return (cells - (cells >> (2 * level - 2))) // 3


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
