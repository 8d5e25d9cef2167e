"""float64 references for hull buoyancy (``bodies/hull.py``) and the measurement of its errors.

:func:`hull_moments_np` is eqs. 1-2 of ``bodies/hull.py`` (triangles clipped at depth 0, the
depth linear over each triangle) in float64 numpy. :func:`hull_errors` measures, against the
analytic sphere cap / capsule volumes, the equilibrium draft error and the small-amplitude heave
period error T = 2 pi sqrt(m / (rho g A_wp)) (no added mass, as docs/bodies.md defines it) of
each tessellation, and of the former voxel-cell buoyancy for comparison: the numbers behind
``hull.SPHERE_LEVELS`` / ``CAPSULE_SEGMENTS`` and the body rows of docs/bodies.md.
"""

import math

import numpy as np


def _piece(p, d):
    """(V, M) of triangles p (N, 3, 3) with depths d (N, 3) >= 0 (eqs. 1-2)."""
    sy = 0.5 * np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 1]
    ds = d.sum(axis=1)
    m = (np.einsum("ni,nij->nj", d, p) + ds[:, None] * p.sum(axis=1)) * (-sy / 12.0)[:, None]
    return -sy * ds / 3.0, m


def hull_moments_np(r, depth, faces):
    """Per face: submerged volume V (F,) and moment M (F, 3) of the part with depth > 0.

    Args:
        r: (V, 3) vertex offsets from the centre of mass [m]; depth: (V,) eta - y [m];
        faces: (F, 3) outward-wound vertex indices.
    """
    p = r[faces]
    d = depth[faces]
    sub = d > 0.0
    n = sub.sum(axis=1)
    vol = np.zeros(len(faces))
    mom = np.zeros((len(faces), 3))
    full = n == 3
    v, m = _piece(p[full], d[full])
    vol[full], mom[full] = v, m
    part = (n == 1) | (n == 2)
    # the odd vertex: the wet one when n == 1, the dry one when n == 2
    odd = np.where(n == 1, np.argmax(sub, axis=1), np.argmin(sub, axis=1))[part]
    idx = (odd[:, None] + np.arange(3)[None, :]) % 3  # keeps the winding
    pp = np.take_along_axis(p[part], idx[:, :, None], axis=1)
    dd = np.take_along_axis(d[part], idx, axis=1)
    a, b, c = pp[:, 0], pp[:, 1], pp[:, 2]
    da, db, dc = dd[:, 0], dd[:, 1], dd[:, 2]
    pab = a + (da / (da - db))[:, None] * (b - a)
    pac = a + (da / (da - dc))[:, None] * (c - a)
    z = np.zeros_like(da)
    one = n[part] == 1
    v1, m1 = _piece(np.stack([a, pab, pac], 1), np.stack([da, z, z], 1))
    v2, m2 = _piece(np.stack([pab, b, c], 1), np.stack([z, db, dc], 1))
    v3, m3 = _piece(np.stack([pab, c, pac], 1), np.stack([z, dc, z], 1))
    vol[part] = np.where(one, v1, v2 + v3)
    mom[part] = np.where(one[:, None], m1, m2 + m3)
    return vol, mom


def sphere_cap_volume(r, eta):
    """Volume of a sphere of radius r (centre at 0) below the plane y = eta: pi h^2 (3r - h) / 3, h = r + eta."""
    h = np.clip(r + eta, 0.0, 2.0 * r)
    return math.pi * h * h * (3.0 * r - h) / 3.0


def capsule_volume_below(r, hh, eta, horizontal):
    """Volume of a capsule (radius r, half cylinder length hh, centre 0) below y = eta, axis
    vertical (cap + cylinder + cap) or horizontal (circular segment x 2 hh + sphere cap)."""
    if horizontal:
        e = np.clip(eta, -r, r)
        seg = r * r * np.arccos(-e / r) + e * np.sqrt(r * r - e * e)
        return seg * 2.0 * hh + sphere_cap_volume(r, eta)
    low = sphere_cap_volume(r, np.minimum(eta + hh, 0.0))
    cyl = math.pi * r * r * np.clip(eta + hh, 0.0, 2.0 * hh)
    high = sphere_cap_volume(r, eta - hh) - sphere_cap_volume(r, 0.0) if eta > hh else 0.0
    return low + cyl + high


def _bisect(f, lo, hi, it=80):
    flo = f(lo)
    for _ in range(it):
        mid = 0.5 * (lo + hi)
        fm = f(mid)
        if (fm > 0.0) == (flo > 0.0):
            lo, flo = mid, fm
        else:
            hi = mid
    return 0.5 * (lo + hi)


def draft_and_period_errors(volume_below, exact_below, volume, extent, densities, amp=2e-3):
    """(draft error [m], relative heave-period error) per density: eta solving V_sub(eta) = rho_b V / rho_w
    for the discrete and the exact V_sub, and T proportional to A_wp^-1/2, A_wp = dV_sub/deta (central
    difference over +-amp, the small-amplitude secant)."""
    out = []
    for rho in densities:
        target = rho / 1000.0 * volume
        e = _bisect(lambda y: volume_below(y) - target, -extent, extent)
        et = _bisect(lambda y: exact_below(y) - target, -extent, extent)
        a = (volume_below(e + amp) - volume_below(e - amp)) / (2 * amp)
        at = (exact_below(et + amp) - exact_below(et - amp)) / (2 * amp)
        out.append((e - et, math.sqrt(at / a) - 1.0))
    return np.array(out)


def _rot(q):
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def hull_errors(orientations=8, seed=3):
    """Rows (shape, resolution, triangles, max |draft error| / r, max |period error|) of the
    tessellations, under flat water, densities 50..950 kg/m^3, random orientations (sphere) and
    axis vertical and horizontal (random spin about it) at half_height / r = 1 and 4 (capsule)."""
    from ..bodies import hull

    rng = np.random.default_rng(seed)
    dens = (50.0, 100.0, 300.0, 500.0, 700.0, 950.0)
    rows = []
    for level in (1, 2, 3):
        v, f = hull.sphere_hull(1.0, level)
        err = []
        for _ in range(orientations):
            rv = v @ _rot(rng.normal(size=4)).T
            err.append(draft_and_period_errors(lambda e: hull_moments_np(rv, e - rv[:, 1], f)[0].sum(),
                                               lambda e: sphere_cap_volume(1.0, e), 4.0 / 3.0 * math.pi, 1.2, dens))
        err = np.abs(np.concatenate(err))
        rows.append(("sphere", level, len(f), float(err[:, 0].max()), float(err[:, 1].max())))
    for n in (12, 16, 24, 32, 48, 64):
        err = []
        for hh in (1.0, 4.0):
            v, f = hull.capsule_hull(1.0, hh, n)
            vol = math.pi * (2 * hh + 4.0 / 3.0)
            for k in range(orientations):
                horizontal = k % 2 == 1
                a = 0.5 * rng.uniform(0.0, 2.0 * math.pi)
                spin = _rot(np.array([0.0, math.sin(a), 0.0, math.cos(a)]))  # about the axis
                tilt = _rot(np.array([math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4)])) if horizontal \
                    else np.eye(3)
                rv = v @ (tilt @ spin).T
                err.append(draft_and_period_errors(
                    lambda e: hull_moments_np(rv, e - rv[:, 1], f)[0].sum(),
                    lambda e: capsule_volume_below(1.0, hh, e, horizontal), vol, hh + 1.2, dens))
        err = np.abs(np.concatenate(err))
        rows.append(("capsule", n, len(f), float(err[:, 0].max()), float(err[:, 1].max())))
    return rows


__all__ = ["capsule_volume_below", "draft_and_period_errors", "hull_errors", "hull_moments_np", "sphere_cap_volume"]
