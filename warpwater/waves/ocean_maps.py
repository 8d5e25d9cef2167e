"""Sampling the spectral ocean's maps at rest points: bilinear taps, or direct texel reads.

A cascade of patch side L on N x N texels stores its maps at x = (m, l) L / N. The general
sampler (:func:`ocean_sample`) reads each map at texel coordinate u = x N / L bilinearly and
periodically, summed over cascades; foam (:func:`ocean_foam`) is the largest cascade value.

Texel-aligned fast path: a regular grid of vertices x_ij = o + (i dx, j dz) (+ a translation T
of its prim) coincides with cascade c's texels when (o + T) N / L_c and (dx, dz) N / L_c are
whole numbers (strides >= 1). Vertex (i, j) then sits on texel (m0 + i s_x, l0 + j s_z) mod N,
where bilinear weights are 0 and a tap returns a00 (1 - 0) + a10 0 = a00: :func:`ocean_sample_grid`
reads that texel directly (1 read per map instead of 4) and falls back to the bilinear taps for
cascades that do not align. Where the float32 texel coordinate u is a whole number the two
paths give identical values (up to the sign of a zero); where u is off by its float32
round-off delta (u ~ 1e3: delta ~ 6e-5), bilinear differs by delta |a10 - a00|.
"""


import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS
from .base import WaveSample, wave_sample_zero

wp.set_module_options(KERNEL_OPTIONS)

ALIGN_TOLERANCE = 1e-9
"""Relative distance of (o + T) N / L and d N / L from whole numbers (float64) within which a
cascade counts as texel-aligned."""


@wp.struct
class OceanParams:
    displacement: wp.array3d(dtype=wp.vec3)  # (C, N, N): (lambda Dx, h, lambda Dz) [m]
    ddx: wp.array3d(dtype=wp.vec3)  # d displacement / dx
    ddz: wp.array3d(dtype=wp.vec3)  # d displacement / dz
    velocity: wp.array3d(dtype=wp.vec3)  # d displacement / dt [m/s]
    foam: wp.array3d(dtype=float)  # (C, N, N) in [0, 1]
    inv_patch: wp.array(dtype=float)  # 1 / L_c [1/m]
    cascades: int
    n: int


@wp.struct
class TexelGrid:
    """Where a regular vertex grid (index v = j nx + i) falls on each cascade's texels."""

    nx: int
    offset: wp.array(dtype=wp.vec2i)  # texel (m, l) of vertex (0, 0), per cascade
    stride: wp.array(dtype=wp.vec2i)  # texels per vertex step along x and z
    aligned: wp.array(dtype=int)  # 1: read the texel; 0: bilinear taps


@wp.func
def periodic_lerp_coords(x: float, n: int):
    """Texel pair (i0, i1) and weight for periodic bilinear lookup at texel coordinate x."""
    fx = wp.floor(x)
    w = x - fx
    i0 = int(fx) % n
    if i0 < 0:
        i0 += n
    i1 = (i0 + 1) % n
    return i0, i1, w


@wp.func
def bilinear3(a: wp.array3d(dtype=wp.vec3), c: int, i0: int, i1: int, j0: int, j1: int, wi: float,
              wj: float) -> wp.vec3:
    return (a[c, i0, j0] * (1.0 - wi) + a[c, i1, j0] * wi) * (1.0 - wj) + (a[c, i0, j1] * (1.0 - wi) + a[c, i1, j1] * wi) * wj


@wp.func
def bilinear1(a: wp.array3d(dtype=float), c: int, i0: int, i1: int, j0: int, j1: int, wi: float, wj: float) -> float:
    return (a[c, i0, j0] * (1.0 - wi) + a[c, i1, j0] * wi) * (1.0 - wj) + (a[c, i0, j1] * (1.0 - wi) + a[c, i1, j1] * wi) * wj


@wp.func
def ocean_sample(p: OceanParams, xz: wp.vec2, t: float) -> WaveSample:
    """Sum over cascades of the bilinear, periodic lookup of the current maps at rest point xz."""
    s = wave_sample_zero()
    for c in range(p.cascades):
        scale = float(p.n) * p.inv_patch[c]
        i0, i1, wi = periodic_lerp_coords(xz[0] * scale, p.n)
        j0, j1, wj = periodic_lerp_coords(xz[1] * scale, p.n)
        s.displacement += bilinear3(p.displacement, c, i0, i1, j0, j1, wi, wj)
        s.ddx += bilinear3(p.ddx, c, i0, i1, j0, j1, wi, wj)
        s.ddz += bilinear3(p.ddz, c, i0, i1, j0, j1, wi, wj)
        s.velocity += bilinear3(p.velocity, c, i0, i1, j0, j1, wi, wj)
    return s


@wp.func
def ocean_foam(p: OceanParams, xz: wp.vec2) -> float:
    """Foam coverage in [0, 1] at rest point xz: the largest cascade value (bilinear)."""
    f = float(0.0)
    for c in range(p.cascades):
        scale = float(p.n) * p.inv_patch[c]
        i0, i1, wi = periodic_lerp_coords(xz[0] * scale, p.n)
        j0, j1, wj = periodic_lerp_coords(xz[1] * scale, p.n)
        f = wp.max(f, bilinear1(p.foam, c, i0, i1, j0, j1, wi, wj))
    return f


@wp.func
def grid_texel(g: TexelGrid, c: int, v: int, n: int) -> wp.vec2i:
    """Texel (m, l) under vertex v of the grid for aligned cascade c (periodic)."""
    o = g.offset[c]
    s = g.stride[c]
    m = (o[0] + (v % g.nx) * s[0]) % n
    l = (o[1] + (v // g.nx) * s[1]) % n
    if m < 0:
        m += n
    if l < 0:
        l += n
    return wp.vec2i(m, l)


@wp.func
def ocean_sample_grid(p: OceanParams, g: TexelGrid, xz: wp.vec2, v: int, t: float) -> WaveSample:
    """:func:`ocean_sample` at grid vertex v (rest point xz): aligned cascades read their texel
    (t unused, as by ``ocean_sample``)."""
    s = wave_sample_zero()
    for c in range(p.cascades):
        if g.aligned[c] != 0:
            ml = grid_texel(g, c, v, p.n)
            s.displacement += p.displacement[c, ml[0], ml[1]]
            s.ddx += p.ddx[c, ml[0], ml[1]]
            s.ddz += p.ddz[c, ml[0], ml[1]]
            s.velocity += p.velocity[c, ml[0], ml[1]]
        else:
            scale = float(p.n) * p.inv_patch[c]
            i0, i1, wi = periodic_lerp_coords(xz[0] * scale, p.n)
            j0, j1, wj = periodic_lerp_coords(xz[1] * scale, p.n)
            s.displacement += bilinear3(p.displacement, c, i0, i1, j0, j1, wi, wj)
            s.ddx += bilinear3(p.ddx, c, i0, i1, j0, j1, wi, wj)
            s.ddz += bilinear3(p.ddz, c, i0, i1, j0, j1, wi, wj)
            s.velocity += bilinear3(p.velocity, c, i0, i1, j0, j1, wi, wj)
    return s


@wp.kernel
def sample_foam_points(p: OceanParams, rest_xz: wp.array(dtype=wp.vec2), out: wp.array(dtype=float),
                       band_start: int):
    i = wp.tid() + band_start
    out[i] = ocean_foam(p, rest_xz[i])


@wp.kernel
def sample_foam_grid(p: OceanParams, g: TexelGrid, rest_xz: wp.array(dtype=wp.vec2), out: wp.array(dtype=float),
                     band_start: int):
    """:func:`ocean_foam` at grid vertex v, aligned cascades read directly."""
    v = wp.tid() + band_start
    f = float(0.0)
    for c in range(p.cascades):
        if g.aligned[c] != 0:
            ml = grid_texel(g, c, v, p.n)
            f = wp.max(f, p.foam[c, ml[0], ml[1]])
        else:
            xz = rest_xz[v]
            scale = float(p.n) * p.inv_patch[c]
            i0, i1, wi = periodic_lerp_coords(xz[0] * scale, p.n)
            j0, j1, wj = periodic_lerp_coords(xz[1] * scale, p.n)
            f = wp.max(f, bilinear1(p.foam, c, i0, i1, j0, j1, wi, wj))
    out[v] = f


def _whole(x: float) -> int | None:
    """round(x) if x is a whole number within ALIGN_TOLERANCE (relative, floor 1), else None."""
    r = round(x)
    return int(r) if abs(x - r) <= ALIGN_TOLERANCE * max(1.0, abs(x)) else None


def texel_alignment(patch_sizes, n: int, origin, spacing) -> list[tuple[tuple[int, int], tuple[int, int]] | None]:
    """Per cascade, ((m0, l0), (s_x, s_z)) where the grid x = origin + (i, j) spacing (world x, z,
    float64) sits on its texels (module docstring), or None where it does not."""
    out = []
    for size in patch_sizes:
        scale = n / float(size)
        off = [_whole(float(o) * scale) for o in origin]
        stride = [_whole(float(d) * scale) for d in spacing]
        ok = None not in off and None not in stride and min(stride) >= 1
        if ok and max(abs(v) for v in off + stride) >= 2**30:
            ok = False  # int32 texel arithmetic
        out.append(((off[0], off[1]), (stride[0], stride[1])) if ok else None)
    return out


def texel_grid(patch_sizes, n: int, origin, spacing, nx: int, device, always: bool = False) -> "TexelGrid | None":
    """The :class:`TexelGrid` of a grid (see :func:`texel_alignment`), or None if no cascade
    aligns (``always``: a grid with every cascade bilinear then)."""
    align = texel_alignment(patch_sizes, n, origin, spacing)
    if all(a is None for a in align) and not always:
        return None
    g = TexelGrid()
    g.nx = int(nx)
    g.offset = wp.array(np.array([a[0] if a else (0, 0) for a in align], dtype=np.int32), dtype=wp.vec2i, device=device)
    g.stride = wp.array(np.array([a[1] if a else (0, 0) for a in align], dtype=np.int32), dtype=wp.vec2i, device=device)
    g.aligned = wp.array(np.array([a is not None for a in align], dtype=np.int32), dtype=int, device=device)
    return g


