"""Exact part of a rotated cuboid cell below a plane: volume fraction and centroid.

A sampling cell with centre c, local size (c_1, c_2, c_3) and rotation R holds the points
c + R diag(c) u, u uniform in [-1/2, 1/2]^3. Against a plane with unit normal N, the signed
height of a point above the cell centre is S = sum_k w_k u_k with w_k = (N . R e_k) c_k, so
the submerged part is {S <= s}, s = -N . (c - P_surface). With a_k = |w_k| and
t_k = u_k + 1/2 in [0, 1], s' = s + sum_k a_k / 2, inclusion-exclusion over the corners
v in {0, 1}^m of the unit cube gives (m = number of non-zero a_k, sigma_v = s' - a . v)

    F   = P(S <= s)            = sum_v (-1)^|v| (sigma_v)_+^m / (m! prod a)                  (1)
    M_k = E[t_k ; S <= s]      = sum_v (-1)^|v| [ (sigma_v)_+^(m+1) / ((m+1)! a_k prod a)
                                                  + v_k (sigma_v)_+^m / (m! prod a) ]        (2)

(the volume and first moment of the simplex {t >= 0, a . t <= sigma} are sigma^m / (m! prod a)
and sigma^(m+1) / ((m+1)! a_k prod a)). The centroid of the submerged part, in unit cell
coordinates, is E[u_k | S <= s] = M_k / F - 1/2 (sign flipped where w_k < 0).

Weights a_k < 1e-3 max(a) (an axis almost parallel to the plane) are left out of (1)-(2),
avoiding the 1/a_k blow-up; to first order in a_k such an axis only moves the centroid, by
E[u_k | S <= s] = -a_k f(s) / (12 F) with f = dF/ds the density of the other axes' sum
(f = sum_v (-1)^|v| (sigma_v)_+^(m-1) / ((m-1)! prod a)), which is added. F itself is then
off by at most ~a_k / (8 max a) < 1.3e-4, and only within a_k of a cell face. The sums are
evaluated in float64 because the corner terms cancel (relative loss up to (max a / min a)^3).
"""

import warp as wp

from ..core import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)

CUT_RELATIVE_EPS = wp.constant(wp.float64(1.0e-3))


@wp.func
def cell_edge_heights(n: wp.vec3, rot: wp.mat33, cell: wp.vec3) -> wp.vec3:
    """w_k = n . (R e_k) c_k: the signed heights along the plane normal n of a cuboid cell's edge
    vectors (body axes e_k rotated by R, lengths c_k), the ``w`` of :func:`cuboid_cut`."""
    return wp.vec3(wp.dot(n, wp.vec3(rot[0, 0], rot[1, 0], rot[2, 0])) * cell[0],
                   wp.dot(n, wp.vec3(rot[0, 1], rot[1, 1], rot[2, 1])) * cell[1],
                   wp.dot(n, wp.vec3(rot[0, 2], rot[1, 2], rot[2, 2])) * cell[2])


@wp.func
def cuboid_cut(w: wp.vec3, s: float) -> wp.vec4:
    """Part of the cell {S = w . u <= s}, u in [-1/2, 1/2]^3 (eqs. 1-2 of this module).

    Args:
        w: signed heights w_k [m] of the cell's edge vectors along the plane normal.
        s: height [m] of the plane above the cell centre, along the normal.

    Returns:
        (E[u_1 | S <= s], E[u_2 | S <= s], E[u_3 | S <= s], F): the centroid of the submerged
        part in unit cell coordinates and the submerged volume fraction F.
    """
    a0 = wp.float64(wp.abs(w[0]))
    a1 = wp.float64(wp.abs(w[1]))
    a2 = wp.float64(wp.abs(w[2]))
    eps = CUT_RELATIVE_EPS * wp.max(a0, wp.max(a1, a2))
    on0 = a0 > eps
    on1 = a1 > eps
    on2 = a2 > eps
    total = wp.float64(0.0)
    prod = wp.float64(1.0)
    m = int(0)
    if on0:
        total += a0
        prod *= a0
        m += 1
    if on1:
        total += a1
        prod *= a1
        m += 1
    if on2:
        total += a2
        prod *= a2
        m += 1
    sp = wp.float64(s) + wp.float64(0.5) * total
    if sp <= wp.float64(0.0):
        return wp.vec4(0.0, 0.0, 0.0, 0.0)
    if sp >= total:
        return wp.vec4(0.0, 0.0, 0.0, 1.0)

    fact = wp.float64(1.0)
    if m == 2:
        fact = wp.float64(2.0)
    if m == 3:
        fact = wp.float64(6.0)
    mp1 = wp.float64(m + 1)

    f_acc = wp.float64(0.0)
    d_acc = wp.float64(0.0)
    m0 = wp.float64(0.0)
    m1 = wp.float64(0.0)
    m2 = wp.float64(0.0)
    for v in range(8):
        b0 = v & 1
        b1 = (v >> 1) & 1
        b2 = (v >> 2) & 1
        if (b0 == 1 and not on0) or (b1 == 1 and not on1) or (b2 == 1 and not on2):
            continue
        sigma = sp - wp.float64(b0) * a0 - wp.float64(b1) * a1 - wp.float64(b2) * a2
        if sigma <= wp.float64(0.0):
            continue
        sign = wp.float64(1.0)
        if (b0 + b1 + b2) % 2 == 1:
            sign = wp.float64(-1.0)
        pd = wp.float64(1.0)  # sigma^(m-1)
        if m >= 2:
            pd = sigma
        if m == 3:
            pd = pd * sigma
        pm = pd * sigma
        pm1 = pm * sigma
        f_acc += sign * pm
        d_acc += sign * pd
        if on0:
            m0 += sign * (pm1 / (mp1 * a0) + wp.float64(b0) * pm)
        if on1:
            m1 += sign * (pm1 / (mp1 * a1) + wp.float64(b1) * pm)
        if on2:
            m2 += sign * (pm1 / (mp1 * a2) + wp.float64(b2) * pm)

    if f_acc <= wp.float64(0.0):
        return wp.vec4(0.0, 0.0, 0.0, 0.0)
    frac = f_acc / (fact * prod)
    # E[t_k | S <= s] = M_k / F = m_k / f_acc (the 1/(m! prod a) factors cancel)
    half = wp.float64(0.5)
    # axes left out: first-order shift -a_k f / (12 F) = -a_k m d_acc / (12 f_acc)
    drop = -wp.float64(m) * d_acc / (wp.float64(12.0) * f_acc)
    u0 = a0 * drop
    u1 = a1 * drop
    u2 = a2 * drop
    if on0:
        u0 = m0 / f_acc - half
    if on1:
        u1 = m1 / f_acc - half
    if on2:
        u2 = m2 / f_acc - half
    if w[0] < 0.0:
        u0 = -u0
    if w[1] < 0.0:
        u1 = -u1
    if w[2] < 0.0:
        u2 = -u2
    frac = wp.min(frac, wp.float64(1.0))
    return wp.vec4(float(u0), float(u1), float(u2), float(frac))


@wp.kernel
def eval_cuboid_cut(w: wp.array(dtype=wp.vec3), s: wp.array(dtype=float), out: wp.array(dtype=wp.vec4)):
    """Test helper: :func:`cuboid_cut` per element."""
    i = wp.tid()
    out[i] = cuboid_cut(w[i], s[i])
