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
