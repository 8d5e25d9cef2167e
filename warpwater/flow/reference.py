"""Float64 numpy references of the flow maths (tests and benchmark baselines only)."""

import numpy as np

_C = np.array([1.0, 0.6, 0.4, 0.25]) / 2.25
_R = np.array([1.0, 1.37, 1.83, 2.41])
_ANG = np.array([0.3, 1.9, 3.6, 5.1])
_PH = np.array([0.0, 1.3, 2.9, 4.4])


def bilinear(values, origin, spacing, xz):
    """Edge-clamped bilinear sample of a (nz, nx, C) grid at (N, 2) points."""
    v = np.asarray(values, dtype=np.float64)
    nz, nx = v.shape[:2]
    gx = np.clip((xz[:, 0] - origin[0]) / spacing[0], 0, nx - 1)
    gz = np.clip((xz[:, 1] - origin[1]) / spacing[1], 0, nz - 1)
    i = np.minimum(np.floor(gx).astype(int), nx - 2)
    j = np.minimum(np.floor(gz).astype(int), nz - 2)
    fx, fz = (gx - i)[:, None], (gz - j)[:, None]
    return ((1 - fz) * ((1 - fx) * v[j, i] + fx * v[j, i + 1]) + fz * ((1 - fx) * v[j + 1, i] + fx * v[j + 1, i + 1]))


def detail_height(q, amplitude, wavenumber):
    """D(q) of :func:`warpwater.flow.advection.detail_height` at (N, 2) points."""
    kd = (_R * wavenumber)[:, None] * np.stack([np.cos(_ANG), np.sin(_ANG)], axis=1)  # (4, 2)
    return (amplitude * _C * np.sin(q @ kd.T + _PH)).sum(axis=1)


def two_phase(t, cycle, offset=0.0):
    p0 = np.mod(t / cycle + offset, 1.0)
    p1 = np.mod(p0 + 0.5, 1.0)
    w0 = 1.0 - np.abs(2.0 * p0 - 1.0)
    return p0, p1, w0, 1.0 - w0


def advected_height(values, origin, spacing, xz, t, cycle, strength, amplitude, wavenumber):
    """Two-phase advected detail h(p, t) (no phase noise) at (N, 2) points."""
    v = bilinear(values, origin, spacing, xz)
    p0, p1, w0, w1 = two_phase(t, cycle)
    h0 = detail_height(xz - strength * v * (p0 * cycle), amplitude, wavenumber)
    h1 = detail_height(xz - strength * v * (p1 * cycle), amplitude, wavenumber)
    return w0 * h0 + w1 * h1


def sor(psi, f, mask, spacing, omega, iterations):
    """Red-black SOR of laplacian psi = f on the free nodes (mask == 0), float64, same sweep order."""
    psi = np.array(psi, dtype=np.float64)
    f = np.asarray(f, dtype=np.float64)
    cx, cz = 1.0 / spacing[0] ** 2, 1.0 / spacing[1] ** 2
    jj, ii = np.indices(psi.shape)
    free = mask == 0
    colors = [free & ((ii + jj) % 2 == c) for c in (0, 1)]
    for _ in range(iterations):
        for sel in colors:
            nb = np.zeros_like(psi)
            nb[1:-1, 1:-1] = (cx * (psi[1:-1, 2:] + psi[1:-1, :-2]) + cz * (psi[2:, 1:-1] + psi[:-2, 1:-1])
                              - f[1:-1, 1:-1]) / (2 * (cx + cz))
            psi[sel] = (1 - omega) * psi[sel] + omega * nb[sel]
    return psi
