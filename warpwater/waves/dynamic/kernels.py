"""Device side of the dynamic wave layer: the sampler and the per-step kernels.

State: one complex field c(x) = h(x) + i phi(x) (surface height h [m], surface velocity potential
phi [m^2/s]) on N x N samples x_ij = origin + (i, j) dx, dx = L / N; i runs along x, j along z.
With C(k) = FFT(c), the two real fields' spectra are

    H(k) = (C(k) + conj C(-k)) / 2,    Phi(k) = (C(k) - conj C(-k)) / (2 i),

and linear water waves (dH/dt = K Phi, dPhi/dt = -g H, K = k tanh(k d), w^2 = g K) evolve by the
exact propagator over a step dt (w = 0: H' = H, Phi' = 0, see ``evolve_step``)

    H'   = e^(-r dt) (H cos(w dt) + (K / w) Phi sin(w dt)),
    Phi' = e^(-r dt) (Phi cos(w dt) - (g / w) H sin(w dt)),    r = gamma + 2 nu k^2.

The coefficients depend on |k| only, so H', Phi' stay Hermitian and IFFT(H' + i Phi') is again
h' + i phi'. The absorbing band multiplies c by exp(-sigma(x) dt) in real space.
"""

from typing import Any

import warp as wp

from ...core import KERNEL_OPTIONS
from ..base import WaveSample, wave_sample_zero

wp.set_module_options(KERNEL_OPTIONS)

DEEP_KD = 20.0
"""k d above which tanh(k d) = 1 in float32 (and deep water, d = None, everywhere)."""


@wp.struct
class DynamicParams:
    maps: wp.array2d(dtype=wp.vec4)  # (N, N): (h, dh/dx, dh/dz, dh/dt) at x_ij
    origin: wp.array(dtype=wp.vec2)  # [0]: world (x, z) of sample (0, 0) [m] (an array: recenter() moves it
    # in place, which a nested copy of this struct in a LayeredWaves struct also sees)
    inv_cell: float  # 1 / dx [1/m]
    n: int


@wp.func
def dynamic_sample(p: DynamicParams, xz: wp.vec2, t: float) -> WaveSample:
    """Bilinear lookup of (h, dh/dx, dh/dz, dh/dt) at rest point xz; zero outside the grid
    [origin, origin + L)^2 (NaN too). The cell between the last and the first sample wraps (the
    field is periodic; both lie in the absorbing band). ``t`` is unused: :meth:`update` brings the
    maps to the time."""
    s = wave_sample_zero()
    o = p.origin[0]
    u = (xz[0] - o[0]) * p.inv_cell
    v = (xz[1] - o[1]) * p.inv_cell
    fn = float(p.n)
    if u >= 0.0 and u < fn and v >= 0.0 and v < fn:
        fu = wp.floor(u)
        fv = wp.floor(v)
        wu = u - fu
        wv = v - fv
        i0 = wp.min(int(fu), p.n - 1)
        j0 = wp.min(int(fv), p.n - 1)
        i1 = (i0 + 1) % p.n
        j1 = (j0 + 1) % p.n
        a = p.maps[i0, j0] * (1.0 - wu) + p.maps[i1, j0] * wu
        b = p.maps[i0, j1] * (1.0 - wu) + p.maps[i1, j1] * wu
        m = a * (1.0 - wv) + b * wv
        s.displacement = wp.vec3(0.0, m[0], 0.0)
        s.ddx = wp.vec3(0.0, m[1], 0.0)
        s.ddz = wp.vec3(0.0, m[2], 0.0)
        s.velocity = wp.vec3(0.0, m[3], 0.0)
    return s


# --------------------------------------------------------------------------------------------
# helpers


@wp.func
def signed_mode(m: int, n: int) -> int:
    """numpy frequency order: index m -> integer wavenumber (m < n/2 ? m : m - n)."""
    if m < n / 2:
        return m
    return m - n


@wp.func
def times_i(a: wp.vec2) -> wp.vec2:
    return wp.vec2(-a[1], a[0])


@wp.func
def split_pair(spec: wp.array2d(dtype=wp.vec2), m: int, l: int, n: int):
    """(H, Phi) at mode (m, l) from the spectrum of h + i phi."""
    a = spec[m, l]
    b = spec[(n - m) % n, (n - l) % n]
    b = wp.vec2(b[0], -b[1])
    return (a + b) * 0.5, times_i(b - a) * 0.5  # (a - b) / (2 i) = -i (a - b) / 2


@wp.func
def depth_factor(k: wp.float64, depth: wp.float64) -> wp.float64:
    """K / k = tanh(k d) (1 for deep water: d <= 0 or k d > DEEP_KD)."""
    if depth <= wp.float64(0.0) or k * depth > wp.float64(DEEP_KD):
        return wp.float64(1.0)
    return wp.tanh(k * depth)


@wp.func
def border_profile(i: int, n: int, band: float) -> float:
    """sigma / sigma_max at sample i of an axis: ((band - e) / band)^2 within ``band`` samples of
    the nearest edge (e = distance to it in samples, 0 at the first and last sample), else 0."""
    e = float(wp.min(i, n - 1 - i))
    if band <= 0.0 or e >= band:
        return 0.0
    s = (band - e) / band
    return s * s


# --------------------------------------------------------------------------------------------
# kernels


@wp.kernel
def init_coefficients(n: int, dk: wp.float64, depth: wp.float64, g: wp.float64, dt: wp.float64, gamma: wp.float64,
                      nu: wp.float64, coef: wp.array2d(dtype=wp.vec4)):
    """Per mode, in float64 rounded once: (cos w dt, (K / w) sin w dt, -(g / w) sin w dt, e^(-r dt))."""
    m, l = wp.tid()
    kx = wp.float64(signed_mode(m, n)) * dk
    kz = wp.float64(signed_mode(l, n)) * dk
    k2 = kx * kx + kz * kz
    k = wp.sqrt(k2)
    decay = wp.exp(-(gamma + wp.float64(2.0) * nu * k2) * dt)
    c = float(1.0)
    a = float(0.0)
    b = float(0.0)
    if k2 > wp.float64(0.0):
        kk = k * depth_factor(k, depth)
        w = wp.sqrt(g * kk)
        sn = wp.sin(w * dt)
        c = float(wp.cos(w * dt))
        a = float(kk / w * sn)
        b = float(-g / w * sn)
    # the rounded 2 x 2 map has eigenvalues of modulus^2 det = c^2 - a b, 1 +- 6e-8: round the decay
    # down until decay^2 det <= e^(-2 r dt), so no mode grows by round-off
    det = wp.float64(c) * wp.float64(c) - wp.float64(a) * wp.float64(b)
    d = float(decay)
    for _ in range(4):
        if wp.float64(d) * wp.float64(d) * det <= decay * decay:
            break
        ulp = wp.pow(wp.float64(2.0), wp.floor(wp.log2(wp.float64(d))) - wp.float64(23.0))
        d = float(wp.float64(d) - ulp)
    coef[m, l] = wp.vec4(c, a, b, d)


@wp.kernel
def init_border(n: int, band: float, sigma_max: float, dt: float, sigma: wp.array(dtype=float),
                keep: wp.array(dtype=float)):
    """Per axis sample: sigma_i [1/s] and exp(-sigma_i dt) (the 2-D factor is keep_i keep_j)."""
    i = wp.tid()
    s = sigma_max * border_profile(i, n, band)
    sigma[i] = s
    keep[i] = wp.exp(-s * dt)


@wp.kernel
def absorb(field: wp.array2d(dtype=wp.vec2), keep: wp.array(dtype=float)):
    """c *= exp(-(sigma_i + sigma_j) dt) (the absorbing band, real space)."""
    i, j = wp.tid()
    field[i, j] = field[i, j] * (keep[i] * keep[j])


@wp.kernel
def evolve_step(spec: wp.array2d(dtype=wp.vec2), coef: wp.array2d(dtype=wp.vec4), n: int,
                out: wp.array2d(dtype=wp.vec2)):
    """One exact step of every mode (module docstring). The k = 0 mode of phi is a gauge (a uniform
    potential moves no water); it is held at 0, so a mean level does not make phi drift."""
    m, l = wp.tid()
    hh, pp = split_pair(spec, m, l, n)
    c = coef[m, l]
    h2 = (hh * c[0] + pp * c[1]) * c[3]
    p2 = (pp * c[0] + hh * c[2]) * c[3]
    if m == 0 and l == 0:
        p2 = wp.vec2(0.0)
    out[m, l] = h2 + times_i(p2)


@wp.kernel
def output_spectra(spec: wp.array2d(dtype=wp.vec2), n: int, dk: float, depth: float, g: float, gamma: float,
                   nu: float, tau: float, out: wp.array3d(dtype=wp.vec2)):
    """The state propagated exactly over tau (no absorption), as two packed spectra:
    out[0] = H + i dH/dt (dH/dt = K Phi - r H) and out[1] = i kx H + i (i kz H) (slopes; Nyquist
    rows of the derivative left out: their i k is not Hermitian)."""
    m, l = wp.tid()
    i = signed_mode(m, n)
    j = signed_mode(l, n)
    kx = float(i) * dk
    kz = float(j) * dk
    k2 = kx * kx + kz * kz
    k = wp.sqrt(k2)
    kk = k
    if depth > 0.0 and k * depth <= DEEP_KD:
        kk = k * wp.tanh(k * depth)
    rate = gamma + 2.0 * nu * k2
    hh, pp = split_pair(spec, m, l, n)
    if tau != 0.0:
        w = wp.sqrt(g * kk)
        h2 = hh
        p2 = wp.vec2(0.0)
        if w > 0.0:
            cs = wp.cos(w * tau)
            sn = wp.sin(w * tau)
            h2 = hh * cs + pp * (kk / w * sn)
            p2 = pp * cs - hh * (g / w * sn)
        decay = wp.exp(-rate * tau)
        hh = h2 * decay
        pp = p2 * decay
    ht = pp * kk - hh * rate
    out[0, m, l] = hh + times_i(ht)
    gx = kx
    gz = kz
    if i == -n / 2:
        gx = 0.0
    if j == -n / 2:
        gz = 0.0
    out[1, m, l] = times_i(hh) * gx - hh * gz


@wp.kernel
def write_maps(fields: wp.array3d(dtype=wp.vec2), sigma: wp.array(dtype=float), maps: wp.array2d(dtype=wp.vec4)):
    """(h, dh/dx, dh/dz, dh/dt) per sample; dh/dt includes the band's -sigma h."""
    i, j = wp.tid()
    a = fields[0, i, j]
    b = fields[1, i, j]
    maps[i, j] = wp.vec4(a[0], b[0], b[1], a[1] - (sigma[i] + sigma[j]) * a[0])


@wp.kernel
def mode_energy(spec: wp.array2d(dtype=wp.vec2), n: int, dk: wp.float64, depth: wp.float64, g: wp.float64,
                out: wp.array(dtype=wp.float64)):
    """out[m] = sum_l g |H|^2 + K |Phi|^2 in float64 (one thread per row: the same order on every device)."""
    m = wp.tid()
    acc = wp.float64(0.0)
    kx = wp.float64(signed_mode(m, n)) * dk
    for l in range(n):
        kz = wp.float64(signed_mode(l, n)) * dk
        k = wp.sqrt(kx * kx + kz * kz)
        hh, pp = split_pair(spec, m, l, n)
        h2 = wp.float64(hh[0]) * wp.float64(hh[0]) + wp.float64(hh[1]) * wp.float64(hh[1])
        p2 = wp.float64(pp[0]) * wp.float64(pp[0]) + wp.float64(pp[1]) * wp.float64(pp[1])
        acc += g * h2 + k * depth_factor(k, depth) * p2
    out[m] = acc


@wp.kernel
def shift_grid(src: wp.array2d(dtype=Any), di: int, dj: int, fill: Any, dst: wp.array2d(dtype=Any)):
    """dst[i, j] = src[i + di, j + dj], ``fill`` (still water: 0) where that falls off the grid; one
    kernel for the state (vec2), the sampler's maps (vec4) and the foam map (float)."""
    i, j = wp.tid()
    n = src.shape[0]
    a = i + di
    b = j + dj
    v = fill
    if a >= 0 and a < n and b >= 0 and b < n:
        v = src[a, b]
    dst[i, j] = v
