"""float64 numpy references for the analytic wave models (no Warp here).

Used by the tests and as the baseline and error reference of `warpwater bench waves`. Each
function evaluates the survey's equations directly at rest points ``xz`` (N, 2) and time t.
Derivative checks use central differences of these references, so they test the Warp models'
analytic derivatives against an independent computation.
"""

import numpy as np


def sines_height(ws, xz, t, sharpness=0.0, warp=0.0):
    """Eq. (4)-(5) with f_s sharpening and eq. (10) domain warping, chained q_{i+1} = q_i + w grad W_i(q_i)."""
    xz = np.asarray(xz, dtype=np.float64)
    q = xz.copy()
    h = np.zeros(xz.shape[0])
    mean = 0.0 if sharpness == 0.0 else np.exp(-sharpness) * np.i0(sharpness)
    for k, om, a, ph, d in zip(ws.wavenumber, ws.angular_frequency, ws.amplitude, ws.phase, ws.direction):
        theta = k * (q @ d) - om * t + ph
        if sharpness == 0.0:
            f, df = np.sin(theta), np.cos(theta)
        else:
            f = np.exp(sharpness * (np.sin(theta) - 1.0))
            df = sharpness * np.cos(theta) * f
        h += a * (f - mean)
        q = q + warp * (a * df * k)[:, None] * d[None, :]
    return h


def gerstner_points(ws, xz, t):
    """Eq. (12): displaced points P (N, 3) for rest points (x, z)."""
    xz = np.asarray(xz, dtype=np.float64)
    p = np.zeros((xz.shape[0], 3))
    p[:, 0], p[:, 2] = xz[:, 0], xz[:, 1]
    for k, om, a, ph, q, d in zip(ws.wavenumber, ws.angular_frequency, ws.amplitude, ws.phase, ws.steepness,
                                  ws.direction):
        theta = k * (xz @ d) - om * t + ph
        p[:, 0] += q * a * d[0] * np.cos(theta)
        p[:, 1] += a * np.sin(theta)
        p[:, 2] += q * a * d[1] * np.cos(theta)
    return p


def tangents_fd(points_fn, xz, h=1e-4):
    """Central-difference tangents dP/dx, dP/dz of a point map (N, 2) -> (N, 3)."""
    ex, ez = np.array([h, 0.0]), np.array([0.0, h])
    tx = (points_fn(xz + ex) - points_fn(xz - ex)) / (2 * h)
    tz = (points_fn(xz + ez) - points_fn(xz - ez)) / (2 * h)
    return tx, tz


def normals_from_tangents(tx, tz):
    n = np.cross(tz, tx)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def jacobian_from_tangents(tx, tz):
    return tx[:, 0] * tz[:, 2] - tz[:, 0] * tx[:, 2]


def ocean_direct_sum(h0, omega, patch, xz, t, choppiness=1.0):
    """Direct float64 sum over every mode of one cascade (Tessendorf; sign conventions of ocean.py).

    h0: (N, N) complex (numpy frequency order), omega: (N, N), patch: L [m], xz: (P, 2) world
    points. Returns a dict of (P,) arrays: height, dx, dz (choppy displacement), hx, hz (slopes),
    dxx, dzz, dxz (displacement derivatives), ht (dh/dt).
    """
    n = h0.shape[0]
    idx = np.fft.fftfreq(n, 1.0 / n)
    i, j = np.meshgrid(idx, idx, indexing="ij")
    kx, kz = 2 * np.pi * i / patch, 2 * np.pi * j / patch
    k = np.hypot(kx, kz)
    inv_k = np.divide(1.0, k, out=np.zeros_like(k), where=k > 0)
    minus = (-np.arange(n)) % n
    a = h0
    b = np.conj(h0[minus][:, minus])
    e = np.exp(-1j * omega * t)
    h = a * e + b * np.conj(e)
    ht = 1j * omega * (b * np.conj(e) - a * e)
    phase = np.exp(1j * (np.multiply.outer(xz[:, 0], kx) + np.multiply.outer(xz[:, 1], kz)))  # (P, N, N)

    def field(spec):
        return np.real(np.einsum("pij,ij->p", phase, spec))

    lam = choppiness
    return {
        "height": field(h), "hx": field(1j * kx * h), "hz": field(1j * kz * h),
        "dx": lam * field(1j * kx * inv_k * h), "dz": lam * field(1j * kz * inv_k * h),
        "dxx": lam * field(-kx * kx * inv_k * h), "dzz": lam * field(-kz * kz * inv_k * h),
        "dxz": lam * field(-kx * kz * inv_k * h), "ht": field(ht),
    }
