"""One step of the spectral ocean (:mod:`.ocean`): the channel layout, the evolution of the
spectrum h~(k, t) with its derivative spectra packed two real fields per complex channel, and
the packing of the inverse-transformed fields into maps and foam.

Output-driven: each kernel writes only the channels (``evolve_spectrum``) or maps
(``pack_maps``) whose bits it is given, each by the same code whatever else is written, so a
reduced step equals the full one bit for bit for what it computes. Both are banded along the
texel rows m for :mod:`warpwater.cpu_threads`.
"""

import warp as wp

from ..core import KERNEL_OPTIONS
from .phase64 import phase_mod_2pi

wp.set_module_options(KERNEL_OPTIONS)

CHANNELS = 6
"""Complex transforms per cascade, each two real fields (re, im): 0 (h, Dx), 1 (Dz, dDx/dx),
2 (dDz/dz, dDx/dz), 3 (dh/dx, dh/dz), 4 (dh/dt, dDx/dt), 5 (dDz/dt, 0). Channel ch of cascade
c is entry ch * C + c of the batch (channel-major), so the channels an output set needs lie in
at most two contiguous runs."""

CHANNELS_OF = {"displacement": (0, 1), "foam": (1, 2), "normal": (1, 2, 3), "velocity": (4, 5)}
"""The channels each wave output reads: the displacement (h, Dx, Dz); the Jacobian of the foam
(dDx/dx, dDz/dz, dDx/dz); the normal (the slopes and the same Jacobian entries, ``ddx``/``ddz``);
the velocity (dh/dt, dDx/dt, dDz/dt)."""

FOAM_FLOOR_VALUE = 1.0 / 1024.0
FOAM_FLOOR = wp.constant(FOAM_FLOOR_VALUE)
"""Foam coverage below this is zero (a quarter of an 8-bit step): what makes the decaying foam
forget its past in a bounded number of steps (``SpectralOcean.history_steps``)."""

OUT_DISPLACEMENT, OUT_NORMAL, OUT_VELOCITY, OUT_FOAM = 1, 2, 4, 8
"""Bits of the ``outputs`` mask of :func:`pack_maps`."""


def channel_mask(outputs) -> int:
    """Bit ch set for every channel the wave outputs ``outputs`` read (:data:`CHANNELS_OF`)."""
    mask = 0
    for o in outputs:
        for ch in CHANNELS_OF[o]:
            mask |= 1 << ch
    return mask


def channel_runs(mask: int) -> list[tuple[int, int]]:
    """(first channel, count) of each contiguous run of set bits of ``mask``."""
    runs, ch = [], 0
    while ch < CHANNELS:
        if mask >> ch & 1:
            start = ch
            while ch < CHANNELS and mask >> ch & 1:
                ch += 1
            runs.append((start, ch - start))
        else:
            ch += 1
    return runs


# --------------------------------------------------------------------------------------------
# device functions


@wp.func
def mode_index(m: int, n: int) -> int:
    """numpy frequency order: index m -> integer wavenumber (m < n/2 ? m : m - n)."""
    if m < n / 2:
        return m
    return m - n


@wp.func
def complex_mul(a: wp.vec2, b: wp.vec2) -> wp.vec2:
    return wp.vec2(a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0])


@wp.func
def conj(a: wp.vec2) -> wp.vec2:
    return wp.vec2(a[0], -a[1])


@wp.func
def times_i(a: wp.vec2) -> wp.vec2:
    return wp.vec2(-a[1], a[0])


@wp.func
def dispersion64(k: wp.float64, depth: wp.float64, g: wp.float64) -> wp.float64:
    """omega = sqrt(g k tanh(k h)) in float64 (deep water: h <= 0 or k h > 20)."""
    if depth <= wp.float64(0.0) or k * depth > wp.float64(20.0):
        return wp.sqrt(g * k)
    return wp.sqrt(g * k * wp.tanh(k * depth))


@wp.func
def pack_pair(a: wp.vec2, b: wp.vec2) -> wp.vec2:
    """Spectrum of the complex field a(x) + i b(x) from the spectra of two real fields."""
    return a + times_i(b)


# --------------------------------------------------------------------------------------------
# kernels


@wp.kernel
def evolve_spectrum(
    h0: wp.array3d(dtype=wp.vec2),
    omega: wp.array3d(dtype=wp.float64),
    patch: wp.array(dtype=float),
    n: int,
    t_hi: wp.float64,
    t_lo: wp.float64,
    channels: int,
    out: wp.array3d(dtype=wp.vec2),
    band_start: int,
):
    """h~(k, t) and its derivative spectra, packed two real fields per complex channel (CHANNELS,
    channel ch of cascade c at ch * C + c); only the channels whose bit is set in ``channels``
    are written. The phase omega t mod 2 pi (t = t_hi + t_lo, :func:`.phase64.split_head_tail`)
    is reduced exactly per mode. Banded along m (``band_start``, :mod:`warpwater.cpu_threads`)."""
    c, m, l = wp.tid()
    m += band_start
    i = mode_index(m, n)
    j = mode_index(l, n)
    dk = 2.0 * wp.pi / patch[c]
    kx = float(i) * dk
    kz = float(j) * dk
    k = wp.sqrt(kx * kx + kz * kz)
    a = h0[c, m, l]
    b = conj(h0[c, (n - m) % n, (n - l) % n])
    w64 = omega[c, m, l]
    w = wp.float32(w64)
    ph = phase_mod_2pi(w64, t_hi, t_lo)
    e_minus = wp.vec2(wp.cos(ph), -wp.sin(ph))
    h = complex_mul(a, e_minus) + complex_mul(b, conj(e_minus))
    ht = times_i(complex_mul(b, conj(e_minus)) - complex_mul(a, e_minus)) * w
    inv_k = float(0.0)
    if k > 0.0:
        inv_k = 1.0 / k
    hx = times_i(h) * kx
    hz = times_i(h) * kz
    dx = times_i(h) * (kx * inv_k)
    dz = times_i(h) * (kz * inv_k)
    dxx = h * (-kx * kx * inv_k)
    dzz = h * (-kz * kz * inv_k)
    dxz = h * (-kx * kz * inv_k)
    dxt = times_i(ht) * (kx * inv_k)
    dzt = times_i(ht) * (kz * inv_k)
    nc = h0.shape[0]
    if channels & 1:
        out[c, m, l] = pack_pair(h, dx)
    if channels & 2:
        out[nc + c, m, l] = pack_pair(dz, dxx)
    if channels & 4:
        out[2 * nc + c, m, l] = pack_pair(dzz, dxz)
    if channels & 8:
        out[3 * nc + c, m, l] = pack_pair(hx, hz)
    if channels & 16:
        out[4 * nc + c, m, l] = pack_pair(ht, dxt)
    if channels & 32:
        out[5 * nc + c, m, l] = pack_pair(dzt, wp.vec2(0.0))


@wp.func
def jacobian(f1: wp.vec2, f2: wp.vec2, lam: float) -> float:
    """J = (1 + lambda dDx/dx)(1 + lambda dDz/dz) - (lambda dDx/dz)^2 from channels 1 and 2."""
    return (1.0 + lam * f1[1]) * (1.0 + lam * f2[0]) - lam * lam * f2[1] * f2[1]


@wp.kernel
def pack_maps(
    fields: wp.array3d(dtype=wp.vec2),
    choppiness: float,
    foam_threshold: float,
    foam_gain: float,
    foam_keep: float,
    outputs: int,
    displacement: wp.array3d(dtype=wp.vec3),
    ddx: wp.array3d(dtype=wp.vec3),
    ddz: wp.array3d(dtype=wp.vec3),
    velocity: wp.array3d(dtype=wp.vec3),
    foam: wp.array3d(dtype=float),
    band_start: int,
):
    """Spatial fields -> the maps whose OUT_* bit is set in ``outputs`` (each from its own
    channels only); foam from the Jacobian: max(foam keep, clamp((threshold - J) gain, 0, 1)),
    zero below :data:`FOAM_FLOOR`.
    Banded along m."""
    c, m, l = wp.tid()
    m += band_start
    nc = displacement.shape[0]
    lam = choppiness
    if outputs & 1:
        f0 = fields[c, m, l]
        f1 = fields[nc + c, m, l]
        displacement[c, m, l] = wp.vec3(lam * f0[1], f0[0], lam * f1[0])
    if outputs & 2:
        f1 = fields[nc + c, m, l]
        f2 = fields[2 * nc + c, m, l]
        f3 = fields[3 * nc + c, m, l]
        ddx[c, m, l] = wp.vec3(lam * f1[1], f3[0], lam * f2[1])
        ddz[c, m, l] = wp.vec3(lam * f2[1], f3[1], lam * f2[0])
    if outputs & 4:
        f4 = fields[4 * nc + c, m, l]
        f5 = fields[5 * nc + c, m, l]
        velocity[c, m, l] = wp.vec3(lam * f4[1], f4[0], lam * f5[0])
    if outputs & 8:
        jac = jacobian(fields[nc + c, m, l], fields[2 * nc + c, m, l], lam)
        inject = wp.clamp((foam_threshold - jac) * foam_gain, 0.0, 1.0)
        f = wp.max(foam[c, m, l] * foam_keep, inject)
        if f < FOAM_FLOOR:
            f = 0.0
        foam[c, m, l] = f


@wp.kernel
def count_folded(fields: wp.array3d(dtype=wp.vec2), choppiness: float, out: wp.array2d(dtype=int)):
    """out[c, m] = texels of row m of cascade c where J <= 0 (one thread per row)."""
    c, m = wp.tid()
    nc = out.shape[0]
    count = int(0)
    for l in range(fields.shape[2]):
        if jacobian(fields[nc + c, m, l], fields[2 * nc + c, m, l], choppiness) <= 0.0:
            count += 1
    out[c, m] = count
