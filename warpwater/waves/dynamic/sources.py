"""Sources of the dynamic wave layer: line impulses and moving volume sources (issue 17, step 2).

Line impulse (``add_line_impulse``): the Gaussian tube g(x) = strength exp(-d(x)^2 / r^2), d the
distance from x to the segment [a, b], added to h (height, [m]) or to phi (potential, [m^2/s]).
Its volume (height kind) is strength (pi r^2 + sqrt(pi) r |b - a|) on an unbounded plane.

Volume sources (``move_volume_sources``): each source s is a volume V_s [m^3] at a point p_s,
spread over the grid by the truncated Gaussian w_s(x_ij) = exp(-|x_ij - p_s|^2 / a_s^2) for
|x_ij - p_s| < 3 a_s (else 0), normalised on the grid so that sum_ij dh_ij dx^2 = V_s exactly
(in float32 rounding):

    dh_ij = V_s w_s(x_ij) / (dx^2 sum_kl w_s(x_kl)).

A source that moves from (p_old, V_old) to (p_new, V_new) adds the difference of its two spreads,
computed per cell before one atomic add; a source that did not change is skipped (adds exactly
0). On CUDA one block of SPREAD_THREADS threads serves a source (its window's cells shared, the
normalisations block sums): with one thread a source, walking 2 x 225 cells alone, the sources
took 0.064 of a 512^2 step's 0.136 ms on an H100, 0.007 of 0.080 ms now (docs/dynamic_waves.md). Cells outside the grid are left out of both the spread and its normalisation (a source
partly outside the grid puts its whole volume inside; one wholly outside adds nothing).
"""

import math

import numpy as np
import warp as wp

from ...core import KERNEL_OPTIONS, WarpwaterError, check_finite, check_positive

wp.set_module_options(KERNEL_OPTIONS)

SPREAD_CUTOFF = 3.0
"""The volume-source Gaussian is cut at SPREAD_CUTOFF radii (exp(-9) = 1.2e-4 of its peak)."""

MAX_WINDOW = 64
"""Largest half-width [cells] of one source's window (radius <= MAX_WINDOW dx / SPREAD_CUTOFF)."""


@wp.func
def segment_distance2(p: wp.vec2, a: wp.vec2, b: wp.vec2) -> float:
    """|p - q|^2, q the point of segment [a, b] nearest p (a point when a == b)."""
    ab = b - a
    len2 = wp.dot(ab, ab)
    s = float(0.0)
    if len2 > 0.0:
        s = wp.clamp(wp.dot(p - a, ab) / len2, 0.0, 1.0)
    d = p - (a + ab * s)
    return wp.dot(d, d)


@wp.kernel
def add_line_gaussian(field: wp.array2d(dtype=wp.vec2), origin: wp.vec2, cell: float, a: wp.vec2, b: wp.vec2,
                      inv_r2: float, strength: float, component: int):
    """field[i, j][component] += strength exp(-d^2 / r^2), d the distance of x_ij to [a, b]."""
    i, j = wp.tid()
    p = origin + wp.vec2(float(i), float(j)) * cell
    g = strength * wp.exp(-segment_distance2(p, a, b) * inv_r2)
    v = field[i, j]
    if component == 0:
        v = wp.vec2(v[0] + g, v[1])
    else:
        v = wp.vec2(v[0], v[1] + g)
    field[i, j] = v


@wp.func
def spread_weight(p: wp.vec2, center: wp.vec2, inv_a2: float) -> float:
    """Truncated Gaussian exp(-r^2 / a^2) for r < SPREAD_CUTOFF a, else 0."""
    d = p - center
    q = wp.dot(d, d) * inv_a2
    if q >= SPREAD_CUTOFF * SPREAD_CUTOFF:
        return 0.0
    return wp.exp(-q)


SPREAD_THREADS = 256
"""Threads per source (one block) of ``spread_volume_change`` on CUDA; on the CPU a block is one
thread, which walks the window alone."""


@wp.func
def next_cell(i: int, j: int, step_i: int, step_j: int, j0: int, j1: int) -> wp.vec2i:
    """The cell ``threads`` cells after (i, j) in row-major order over columns j0..j1, given
    threads = step_i w + step_j (w = j1 - j0 + 1, step_j < w)."""
    i += step_i
    j += step_j
    if j > j1:
        j -= j1 - j0 + 1
        i += 1
    return wp.vec2i(i, j)


@wp.func
def window_part_sum(origin: wp.vec2, cell: float, n: int, center: wp.vec2, inv_a2: float, ci: int, cj: int,
                    half: int, lane: int, threads: int) -> float:
    """This thread's share of sum ``spread_weight`` over the window (ci +- half, cj +- half) clipped to
    the grid: cells k = lane, lane + threads, ... of the clipped window, row by row, found by stepping
    (i, j) by (threads / w, threads % w) (no division per cell); one thread (the CPU) walks them all
    in order."""
    i0 = wp.max(ci - half, 0)
    i1 = wp.min(ci + half, n - 1)
    j0 = wp.max(cj - half, 0)
    j1 = wp.min(cj + half, n - 1)
    s = float(0.0)
    if i1 < i0 or j1 < j0:
        return s
    if threads == 1:  # the CPU: plain row loops (the stepped walk below costs 30 % more there)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                s += spread_weight(origin + wp.vec2(float(i), float(j)) * cell, center, inv_a2)
        return s
    w = j1 - j0 + 1
    step_i = threads / w
    step_j = threads % w
    i = i0 + lane / w
    j = j0 + lane % w
    for _k in range(lane, (i1 - i0 + 1) * w, threads):
        s += spread_weight(origin + wp.vec2(float(i), float(j)) * cell, center, inv_a2)
        c = next_cell(i, j, step_i, step_j, j0, j1)
        i = c[0]
        j = c[1]
    return s


@wp.func
def add_spread_difference(field: wp.array2d(dtype=wp.vec2), p: wp.vec2, i: int, j: int, cn: float, pn: wp.vec2,
                          co: float, po: wp.vec2, inv_a2: float):
    """h[i, j] += cn w(p - pn) - co w(p - po) (one atomic add; none when 0)."""
    dh = cn * spread_weight(p, pn, inv_a2) - co * spread_weight(p, po, inv_a2)
    if dh != 0.0:
        wp.atomic_add(field, i, j, wp.vec2(dh, 0.0))


@wp.kernel(module="unique", module_options=KERNEL_OPTIONS)
def spread_volume_change(field: wp.array2d(dtype=wp.vec2), origin: wp.array(dtype=wp.vec2), cell: float,
                         old_xz: wp.array(dtype=wp.vec2), old_volume: wp.array(dtype=float),
                         new_xz: wp.array(dtype=wp.vec2), new_volume: wp.array(dtype=float),
                         radius: wp.array(dtype=float), use_old: int):
    """h += (new spread - old spread) / dx^2 for one source per block (module docstring): the block's
    threads share the window's cells, the two normalisations are block sums (``wp.tile_sum``), each
    cell's difference is one atomic add. On the CPU (one thread a block) the cells are walked in order."""
    s, lane = wp.tid()
    if use_old != 0:
        if old_xz[s] == new_xz[s] and old_volume[s] == new_volume[s]:
            return  # unchanged: exactly 0 (cn w - co w may be contracted to an FMA, which is not)
    threads = wp.block_dim()
    n = field.shape[0]
    o = origin[0]
    a = radius[s]
    inv_a2 = 1.0 / (a * a)
    inv_cell = 1.0 / cell
    half = wp.min(int(wp.ceil(SPREAD_CUTOFF * a * inv_cell)) + 1, MAX_WINDOW)
    pn = new_xz[s]
    ni = int(wp.round((pn[0] - o[0]) * inv_cell))
    nj = int(wp.round((pn[1] - o[1]) * inv_cell))
    po = pn
    oi = ni
    oj = nj
    if use_old != 0:
        po = old_xz[s]
        oi = int(wp.round((po[0] - o[0]) * inv_cell))
        oj = int(wp.round((po[1] - o[1]) * inv_cell))
    part_n = window_part_sum(o, cell, n, pn, inv_a2, ni, nj, half, lane, threads)
    part_o = float(0.0)
    if use_old != 0:
        part_o = window_part_sum(o, cell, n, po, inv_a2, oi, oj, half, lane, threads)
    sn = wp.tile_extract(wp.tile_sum(wp.tile(part_n)), 0)
    so = wp.tile_extract(wp.tile_sum(wp.tile(part_o)), 0)
    cn = float(0.0)
    if sn > 0.0:
        cn = new_volume[s] / (sn * cell * cell)
    co = float(0.0)
    if use_old != 0 and so > 0.0:
        co = old_volume[s] / (so * cell * cell)
    if cn == 0.0 and co == 0.0:
        return
    # one window covering both spreads
    i0 = wp.max(wp.min(ni, oi) - half, 0)
    i1 = wp.min(wp.max(ni, oi) + half, n - 1)
    j0 = wp.max(wp.min(nj, oj) - half, 0)
    j1 = wp.min(wp.max(nj, oj) + half, n - 1)
    if threads == 1:
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                add_spread_difference(field, o + wp.vec2(float(i), float(j)) * cell, i, j, cn, pn, co, po, inv_a2)
        return
    wj = j1 - j0 + 1
    step_i = threads / wj
    step_j = threads % wj
    i = i0 + lane / wj
    j = j0 + lane % wj
    for _k in range(lane, (i1 - i0 + 1) * wj, threads):
        add_spread_difference(field, o + wp.vec2(float(i), float(j)) * cell, i, j, cn, pn, co, po, inv_a2)
        c = next_cell(i, j, step_i, step_j, j0, j1)
        i = c[0]
        j = c[1]


def line_impulse(layer, x0, z0, x1, z1, radius, strength, kind: str, kinds) -> None:
    """Validate and add a line impulse to ``layer`` (see ``DynamicWaves.add_line_impulse``)."""
    pts = [float(check_finite(name, v)) for name, v in (("x0", x0), ("z0", z0), ("x1", x1), ("z1", z1))]
    radius = float(check_positive("radius", radius))
    strength = float(check_finite("strength", strength))
    if kind not in kinds:
        raise WarpwaterError(f"kind must be one of {', '.join(map(repr, kinds))}; got {kind!r}")
    n = layer.resolution
    wp.launch(add_line_gaussian, (n, n), device=layer.device,
              inputs=[layer._field, wp.vec2(*layer.origin), layer.cell, wp.vec2(pts[0], pts[1]), wp.vec2(pts[2], pts[3]),
                      1.0 / (radius * radius), strength, kinds.index(kind)])


def max_source_radius(layer) -> float:
    """Largest volume-source radius [m] the window holds (MAX_WINDOW - 1 cells / SPREAD_CUTOFF)."""
    return (MAX_WINDOW - 1) * layer.cell / SPREAD_CUTOFF


def _device_array(name: str, value, dtype, count: int | None, device):
    """``value`` as a device array of ``dtype``: a wp.array is used as is (no checks: device data
    stays on the device), host data is checked finite and shaped."""
    if isinstance(value, wp.array):
        if value.dtype != (wp.float32 if dtype is float else dtype):
            raise WarpwaterError(f"{name} must be a wp.array of {dtype.__name__}, got {value.dtype.__name__}")
        return value
    width = 2 if dtype is wp.vec2 else 1
    arr = check_finite(name, value)
    if width == 2 and (arr.ndim != 2 or arr.shape[1] != 2):
        raise WarpwaterError(f"{name} must have shape (N, 2) [m], got {arr.shape}")
    if width == 1:
        arr = arr.reshape(-1) if arr.ndim else np.full(count or 1, float(arr))
    if count is not None and arr.shape[0] != count:
        raise WarpwaterError(f"{name} must have {count} entries (one per source), got {arr.shape[0]}")
    return wp.array(arr.astype(np.float32), dtype=dtype, device=device)


def move_volume_sources(layer, new_xz, new_volume, radius, old_xz=None, old_volume=None) -> None:
    """Validate and add (new spread - old spread) to ``layer`` (``DynamicWaves.move_volume_sources``)."""
    d = layer.device
    new_xz = _device_array("new_xz", new_xz, wp.vec2, None, d)
    count = new_xz.shape[0]
    new_volume = _device_array("new_volume", new_volume, float, count, d)
    if not isinstance(radius, wp.array):
        r = check_positive("radius", radius)
        hi = max_source_radius(layer)
        if np.any(r > hi):
            raise WarpwaterError(
                f"radius must be in (0, {hi:.4g}] m on this grid ({MAX_WINDOW - 1} cells of {layer.cell:.4g} m / "
                f"{SPREAD_CUTOFF:g}), got {float(np.max(r)):g}")
    radius = _device_array("radius", radius, float, count, d)
    if (old_xz is None) != (old_volume is None):
        raise WarpwaterError("old_xz and old_volume must be given together (or neither)")
    use_old = old_xz is not None
    if use_old:
        old_xz = _device_array("old_xz", old_xz, wp.vec2, count, d)
        old_volume = _device_array("old_volume", old_volume, float, count, d)
    else:
        old_xz, old_volume = new_xz, new_volume
    for name, a in (("new_volume", new_volume), ("radius", radius), ("old_xz", old_xz), ("old_volume", old_volume)):
        if a.shape[0] != count:
            raise WarpwaterError(f"{name} must have {count} entries (one per source), got {a.shape[0]}")
    if count == 0:
        return
    wp.launch_tiled(spread_volume_change, dim=[count], block_dim=SPREAD_THREADS if wp.get_device(d).is_cuda else 1, device=d,
                    inputs=[layer._field, layer._params.origin, layer.cell, old_xz, old_volume, new_xz, new_volume,
                            radius, int(use_old)])


def line_volume(length: float, radius: float, strength: float) -> float:
    """Volume [m^3] of a height line impulse on an unbounded plane: strength (pi r^2 + sqrt(pi) r L)."""
    return strength * (math.pi * radius * radius + math.sqrt(math.pi) * radius * length)
