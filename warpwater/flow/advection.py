"""Two-phase flow-map advection (seed section IV; Vlachos 2010, graphicsrunner 2010).

A detail pattern D (normal/height detail, foam, any texture) fixed in "texture space" is drawn
at world point p as a blend of two layers whose lookups slide along the local flow v(p):

    phi_k(p, t) = frac(t / T + a n(p) + k / 2),         k = 0, 1  (half a cycle apart)
    tau_k       = phi_k T                               (time since layer k's last reset) [s]
    q_k         = p - s v(p) tau_k                      (advected lookup point) [m]
    w_k         = 1 - |2 phi_k - 1|                     (triangle weights, w_0 + w_1 = 1)
    D_flow(p,t) = w_0 D(q_0) + w_1 D(q_1)

T is the cycle length [s], s the flow strength (1 = the pattern moves at the flow speed),
n(p) in [0, 1) optional value noise scaled by a (per-pixel phase offset that breaks up the
common pulse). Each layer resets (q_k jumps back to p) exactly when its weight w_k is zero,
so D_flow is continuous in t. Between resets the lookup of layer k is stretched by
dq_k/dp = I - s tau_k dv/dp - s v (T a grad n)^T; the stretch at mid-cycle,
(s T / 2) ||dv/dp||, is what limits the cycle length (see docs/flow.md).
"""

import warp as wp

from ..core import KERNEL_OPTIONS
from .flowmap import FlowMapParams, flow_gradient, flow_sample

wp.set_module_options(KERNEL_OPTIONS)


@wp.func
def two_phase(t: float, cycle: float, offset: float) -> wp.vec4:
    """(phi_0, phi_1, w_0, w_1): the two layers' phases in [0, 1) and triangle weights.

    phi_0 = frac(t / T + offset), phi_1 = frac(phi_0 + 1/2), w_k = 1 - |2 phi_k - 1|; w_0 + w_1 = 1.
    """
    u = t / cycle + offset
    p0 = u - wp.floor(u)
    u1 = p0 + 0.5
    p1 = u1 - wp.floor(u1)
    w0 = 1.0 - wp.abs(2.0 * p0 - 1.0)
    return wp.vec4(p0, p1, w0, 1.0 - w0)


@wp.func
def _lattice(i: float, j: float) -> float:
    """Pseudo-random value in [0, 1) at integer lattice point (i, j) (sine hash)."""
    h = wp.sin(i * 127.1 + j * 311.7) * 43758.5453
    return h - wp.floor(h)


@wp.func
def phase_noise(xz: wp.vec2, scale: float) -> wp.vec3:
    """(n, dn/dx, dn/dz): smooth value noise n in [0, 1) with cell size ``scale`` [m]
    (bilinear lattice values with the C1 smoothstep f(u) = 3u^2 - 2u^3)."""
    gx = xz[0] / scale
    gz = xz[1] / scale
    i = wp.floor(gx)
    j = wp.floor(gz)
    ux = gx - i
    uz = gz - j
    sx = ux * ux * (3.0 - 2.0 * ux)
    sz = uz * uz * (3.0 - 2.0 * uz)
    dsx = 6.0 * ux * (1.0 - ux) / scale
    dsz = 6.0 * uz * (1.0 - uz) / scale
    a = _lattice(i, j)
    b = _lattice(i + 1.0, j)
    c = _lattice(i, j + 1.0)
    d = _lattice(i + 1.0, j + 1.0)
    n = a + (b - a) * sx + (c - a) * sz + (a - b - c + d) * sx * sz
    dnx = ((b - a) + (a - b - c + d) * sz) * dsx
    dnz = ((c - a) + (a - b - c + d) * sx) * dsz
    return wp.vec3(n, dnx, dnz)


@wp.func
def detail_height(q: wp.vec2, amplitude: float, wavenumber: float) -> wp.vec3:
    """(D, dD/dx, dD/dz) of the stationary detail height [m]: four sines
    D(q) = A sum_m c_m sin(r_m k d_m . q + phi_m) with c = (1, .6, .4, .25) / 2.25,
    r = (1, 1.37, 1.83, 2.41), directions at (0.3, 1.9, 3.6, 5.1) rad, phases (0, 1.3, 2.9, 4.4)."""
    h = float(0.0)
    g = wp.vec2(0.0)
    for m in range(4):
        c = 1.0
        r = 1.0
        ang = 0.3
        ph = 0.0
        if m == 1:
            c = 0.6
            r = 1.37
            ang = 1.9
            ph = 1.3
        elif m == 2:
            c = 0.4
            r = 1.83
            ang = 3.6
            ph = 2.9
        elif m == 3:
            c = 0.25
            r = 2.41
            ang = 5.1
            ph = 4.4
        kd = (r * wavenumber) * wp.vec2(wp.cos(ang), wp.sin(ang))
        theta = wp.dot(kd, q) + ph
        a = amplitude * c / 2.25
        h += a * wp.sin(theta)
        g += (a * wp.cos(theta)) * kd
    return wp.vec3(h, g[0], g[1])


@wp.struct
class AdvectionParams:
    cycle: float  # T [s]
    strength: float  # s (pattern speed / flow speed)
    noise_amplitude: float  # a (phase offset in cycles)
    noise_scale: float  # noise cell size [m]
    amplitude: float  # detail amplitude A [m]
    wavenumber: float  # detail k = 2 pi / L [rad/m]


@wp.func
def advected_detail(flow: FlowMapParams, a: AdvectionParams, xz: wp.vec2, t: float) -> wp.vec4:
    """(h, dh/dx, dh/dz, dh/dt) of the two-phase advected detail height (module docstring),
    with the exact derivatives of the blend: grad h = sum_k w_k (dq_k/dp)^T grad D(q_k) + D(q_k) grad w_k."""
    v = flow_sample(flow, xz)
    jv = flow_gradient(flow, xz)
    nz = wp.vec3(0.0)
    if a.noise_amplitude != 0.0:
        nz = phase_noise(xz, a.noise_scale)
    gn = wp.vec2(nz[1], nz[2]) * a.noise_amplitude  # grad of the phase offset [cycles/m]
    ph = two_phase(t, a.cycle, a.noise_amplitude * nz[0])
    sv = a.strength * v
    h = float(0.0)
    grad = wp.vec2(0.0)
    ht = float(0.0)
    for k in range(2):
        phi = ph[k]
        w = ph[2 + k]
        sgn = wp.sign(2.0 * phi - 1.0)
        tau = phi * a.cycle
        q = xz - sv * tau
        # dq/dp = I - s tau Jv - s v (T grad n)^T
        dq = wp.identity(n=2, dtype=float) - (a.strength * tau) * jv - wp.outer(sv, gn * a.cycle)
        d = detail_height(q, a.amplitude, a.wavenumber)
        gd = wp.vec2(d[1], d[2])
        h += w * d[0]
        grad += w * (wp.transpose(dq) @ gd) + d[0] * (-2.0 * sgn) * gn
        ht += w * wp.dot(gd, -sv) + d[0] * (-2.0 * sgn / a.cycle)
    return wp.vec4(h, grad[0], grad[1], ht)


@wp.func
def advected_uv(flow: FlowMapParams, a: AdvectionParams, xz: wp.vec2, t: float) -> wp.vec4:
    """The shader form: (u, v) lookup of layer 0 and layer 1 as (q_0, q_1) packed in a vec4 [m];
    weights from :func:`two_phase`."""
    v = flow_sample(flow, xz)
    off = float(0.0)
    if a.noise_amplitude != 0.0:
        off = a.noise_amplitude * phase_noise(xz, a.noise_scale)[0]
    ph = two_phase(t, a.cycle, off)
    q0 = xz - (a.strength * ph[0] * a.cycle) * v
    q1 = xz - (a.strength * ph[1] * a.cycle) * v
    return wp.vec4(q0[0], q0[1], q1[0], q1[1])


@wp.kernel
def advect_grid_kernel(flow: FlowMapParams, a: AdvectionParams, origin: wp.vec2, spacing: wp.vec2, nx: int,
                       t: float, out: wp.array(dtype=wp.vec4), band_start: int):
    """One frame of advected detail (h, dh/dx, dh/dz, dh/dt) at the nodes of a pixel grid (nodes
    from ``band_start``, :mod:`warpwater.cpu_threads`)."""
    i = wp.tid() + band_start
    xz = origin + wp.vec2(float(i % nx) * spacing[0], float(i // nx) * spacing[1])
    out[i] = advected_detail(flow, a, xz, t)


@wp.kernel
def weights_grid_kernel(a: AdvectionParams, origin: wp.vec2, spacing: wp.vec2, nx: int, t: float,
                        out: wp.array(dtype=wp.vec4)):
    """(phi_0, phi_1, w_0, w_1) with per-pixel phase noise at the nodes of a grid."""
    i = wp.tid()
    xz = origin + wp.vec2(float(i % nx) * spacing[0], float(i // nx) * spacing[1])
    off = float(0.0)
    if a.noise_amplitude != 0.0:
        off = a.noise_amplitude * phase_noise(xz, a.noise_scale)[0]
    out[i] = two_phase(t, a.cycle, off)


@wp.kernel
def stretch_kernel(flow: FlowMapParams, scale: float, origin: wp.vec2, spacing: wp.vec2, nx: int,
                   out: wp.array(dtype=float)):
    """Per node: the largest singular value of scale * dv/dp (scale = s T / 2 gives the mid-cycle
    stretch of the advected lookup, ||dq/dp - I||_2)."""
    i = wp.tid()
    xz = origin + wp.vec2(float(i % nx) * spacing[0], float(i // nx) * spacing[1])
    m = scale * flow_gradient(flow, xz)
    # sigma_max^2 = largest eigenvalue of M^T M
    ata = wp.transpose(m) @ m
    tr = ata[0, 0] + ata[1, 1]
    det = ata[0, 0] * ata[1, 1] - ata[0, 1] * ata[1, 0]
    out[i] = wp.sqrt(wp.max(0.5 * tr + wp.sqrt(wp.max(0.25 * tr * tr - det, 0.0)), 0.0))
