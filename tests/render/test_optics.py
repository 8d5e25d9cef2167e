"""Fresnel, Snell, specular lobes and Beer-Lambert against float64 closed forms."""

import math

import numpy as np
import pytest
import warp as wp
from render_helpers import np_fresnel, np_refract

from warpwater.core import WATER_IOR
from warpwater.render.optics import (
    beer_lambert,
    blinn_phong,
    fresnel_dielectric,
    fresnel_schlick,
    ggx_distribution,
    ggx_specular,
    reflect,
    refract,
)


@wp.kernel
def eval_fresnel(cos_i: wp.array(dtype=float), n1: wp.array(dtype=float), n2: wp.array(dtype=float),
                 exact: wp.array(dtype=float), schlick: wp.array(dtype=float)):
    i = wp.tid()
    exact[i] = fresnel_dielectric(cos_i[i], n1[i], n2[i])
    schlick[i] = fresnel_schlick(cos_i[i], n1[i], n2[i])


@wp.kernel
def eval_refract(d: wp.array(dtype=wp.vec3), n: wp.array(dtype=wp.vec3), eta: wp.array(dtype=float),
                 t: wp.array(dtype=wp.vec3), ok: wp.array(dtype=int), r: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    ti, oki = refract(d[i], n[i], eta[i])
    t[i] = ti
    ok[i] = wp.where(oki, 1, 0)
    r[i] = reflect(d[i], n[i])


@wp.kernel
def eval_lobes(n: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3), l: wp.array(dtype=wp.vec3),
               rough: float, p: float, f0: float, ggx: wp.array(dtype=float), bp: wp.array(dtype=float)):
    i = wp.tid()
    h = wp.normalize(v[i] + l[i])
    ggx[i] = ggx_specular(n[i], v[i], l[i], rough, f0)
    bp[i] = blinn_phong(n[i], h, p)


@wp.kernel
def eval_ggx_d(cos_h: wp.array(dtype=float), alpha: float, out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = ggx_distribution(cos_h[i], alpha)


@wp.kernel
def eval_beer(sigma: wp.array(dtype=wp.vec3), dist: wp.array(dtype=float), out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    out[i] = beer_lambert(sigma[i], dist[i])


def _fresnel(device, cos_i, n1, n2):
    a = [wp.array(np.asarray(x, np.float32), dtype=float, device=device) for x in (cos_i, n1, n2)]
    exact = wp.zeros(len(cos_i), dtype=float, device=device)
    schlick = wp.zeros(len(cos_i), dtype=float, device=device)
    wp.launch(eval_fresnel, dim=len(cos_i), inputs=a, outputs=[exact, schlick], device=device)
    return exact.numpy().astype(np.float64), schlick.numpy().astype(np.float64)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_fresnel_normal_incidence(device):
    rng = np.random.default_rng(11)
    n1 = np.concatenate([[1.0, WATER_IOR], rng.uniform(1.0, 2.5, 30)])
    n2 = np.concatenate([[WATER_IOR, 1.0], rng.uniform(1.0, 2.5, 30)])
    exact, schlick = _fresnel(device, np.ones_like(n1), n1, n2)
    r0 = ((n1 - n2) / (n1 + n2)) ** 2  # eq. 2
    # float32 evaluation of a rational expression of O(1) numbers: 1e-6 absolute
    np.testing.assert_allclose(exact, r0, atol=1e-6)
    np.testing.assert_allclose(schlick, r0, atol=1e-6)
    assert exact[0] == pytest.approx(0.0204, abs=5e-5)  # air -> water


def test_fresnel_energy_conservation(device):
    """R (kernel) + T (float64 from the transmission amplitudes) = 1 away from TIR."""
    rng = np.random.default_rng(12)
    # the reference uses the same float32-rounded inputs as the kernel
    n1, n2, cos_i = (rng.uniform(lo, hi, 200).astype(np.float32).astype(np.float64)
                     for lo, hi in ((1.0, 2.0), (1.0, 2.0), (0.0, 1.0)))
    sin2_t = (n1 / n2) ** 2 * (1 - cos_i**2)
    keep = sin2_t < 0.99  # dR/d(cos_t) grows like 1/cos_t near the critical angle
    n1, n2, cos_i, sin2_t = n1[keep], n2[keep], cos_i[keep], sin2_t[keep]
    cos_t = np.sqrt(1 - sin2_t)
    ts = 2 * n1 * cos_i / (n1 * cos_i + n2 * cos_t)
    tp = 2 * n1 * cos_i / (n2 * cos_i + n1 * cos_t)
    t = (n2 * cos_t) / (n1 * cos_i) * 0.5 * (ts**2 + tp**2)
    exact, _ = _fresnel(device, cos_i, n1, n2)
    # float32 arithmetic on O(1) terms, amplified <= 10x by 1/cos_t (cos_t >= 0.1): 5e-6 absolute
    np.testing.assert_allclose(exact + t, 1.0, atol=5e-6)
    ref = np.array([np_fresnel(c, a, b) for c, a, b in zip(cos_i, n1, n2)])
    np.testing.assert_allclose(exact, ref, atol=5e-6)


def test_exact_and_schlick_agree_at_0_and_90_degrees(device):
    rng = np.random.default_rng(13)
    n2 = rng.uniform(1.05, 2.4, 20)
    n1 = np.ones_like(n2)
    e0, s0 = _fresnel(device, np.ones_like(n1), n1, n2)
    e90, s90 = _fresnel(device, np.zeros_like(n1), n1, n2)
    np.testing.assert_allclose(e0, s0, atol=1e-6)
    np.testing.assert_allclose(e90, 1.0, atol=1e-6)
    np.testing.assert_allclose(s90, 1.0, atol=1e-6)
    # in between they differ, but by less than ~0.06 for water (Schlick's known accuracy)
    c = np.linspace(0.0, 1.0, 41)
    e, s = _fresnel(device, c, np.ones_like(c), np.full_like(c, WATER_IOR))
    assert np.max(np.abs(e - s)) < 0.065
    assert np.max(np.abs(e - s)) > 1e-4  # they are genuinely different models


def test_total_internal_reflection_past_critical_angle(device):
    crit = math.asin(1.0 / WATER_IOR)
    assert math.degrees(crit) == pytest.approx(48.61, abs=0.01)
    theta = np.concatenate([np.linspace(0.0, crit - 2e-3, 20), np.linspace(crit + 2e-3, 0.5 * math.pi, 20)])
    cos_i = np.cos(theta)
    exact, schlick = _fresnel(device, cos_i, np.full_like(cos_i, WATER_IOR), np.ones_like(cos_i))
    below = theta < crit
    assert np.all(exact[~below] == 1.0) and np.all(schlick[~below] == 1.0)
    assert np.all(exact[below] < 1.0) and np.all(schlick[below] < 1.0)
    # refract() flags TIR on exactly the same set
    n = np.tile([0.0, 1.0, 0.0], (len(theta), 1))
    d = np.stack([np.sin(theta), np.cos(theta), np.zeros_like(theta)], 1)  # water -> air, going up
    t, ok, _ = _refract(device, d, n, np.full(len(theta), WATER_IOR))
    np.testing.assert_array_equal(ok.astype(bool), below)


def _refract(device, d, n, eta):
    m = len(d)
    dd = wp.array(d.astype(np.float32), dtype=wp.vec3, device=device)
    nn = wp.array(n.astype(np.float32), dtype=wp.vec3, device=device)
    ee = wp.array(eta.astype(np.float32), dtype=float, device=device)
    t = wp.zeros(m, dtype=wp.vec3, device=device)
    ok = wp.zeros(m, dtype=int, device=device)
    r = wp.zeros(m, dtype=wp.vec3, device=device)
    wp.launch(eval_refract, dim=m, inputs=[dd, nn, ee], outputs=[t, ok, r], device=device)
    return t.numpy().astype(np.float64), ok.numpy(), r.numpy().astype(np.float64)


def test_snell_random_directions(device):
    rng = np.random.default_rng(14)
    m = 400
    n = _unit(rng.normal(size=(m, 3)))
    d = _unit(rng.normal(size=(m, 3)))
    eta = rng.uniform(0.6, 1.6, m)
    t, ok, r = _refract(device, d, n, eta)
    n_inc = np.where((np.sum(d * n, 1) > 0)[:, None], -n, n)  # refract() flips n to the incident side
    n_tir = 0
    for k in range(m):
        ref = np_refract(d[k], n_inc[k], eta[k])
        if ref is None:
            assert ok[k] == 0
            n_tir += 1
            continue
        assert ok[k] == 1
        # float32 unit vectors: 2e-6 per component, x a few for the sqrt near grazing
        np.testing.assert_allclose(t[k], ref, atol=2e-5)
        # Snell's law itself: n1 sin(theta_i) = n2 sin(theta_t), and t stays in the (d, n) plane
        sin_i = np.linalg.norm(np.cross(d[k], n_inc[k]))
        sin_t = np.linalg.norm(np.cross(t[k], n_inc[k]))
        assert eta[k] * sin_i == pytest.approx(sin_t, abs=2e-5)
        assert abs(np.dot(np.cross(d[k], n_inc[k]), t[k])) < 2e-5
    assert 0 < n_tir < m  # both regimes exercised
    # mirror: normal component flips, tangential component kept
    dn = np.sum(d * n, 1)
    np.testing.assert_allclose(np.sum(r * n, 1), -dn, atol=2e-6)
    np.testing.assert_allclose(r - np.sum(r * n, 1)[:, None] * n, d - dn[:, None] * n, atol=2e-6)


def test_beer_lambert(device):
    rng = np.random.default_rng(15)
    sigma = rng.uniform(0.0, 2.0, (50, 3))
    dist = rng.uniform(0.0, 10.0, 50)
    sigma[0] = 0.0
    dist[0] = np.inf
    dist[1] = np.inf
    out = wp.zeros(50, dtype=wp.vec3, device=device)
    wp.launch(eval_beer, dim=50, device=device, outputs=[out],
              inputs=[wp.array(sigma.astype(np.float32), dtype=wp.vec3, device=device),
                      wp.array(dist.astype(np.float32), dtype=float, device=device)])
    got = out.numpy()
    np.testing.assert_array_equal(got[0], 1.0)  # no absorption over an infinite path
    np.testing.assert_array_equal(got[1], 0.0)
    ref = np.exp(-sigma[2:] * dist[2:, None])
    # float32 exp: relative 1e-6, plus the float32 rounding of sigma*d (<= 20) -> 3e-6
    np.testing.assert_allclose(got[2:], ref, rtol=5e-6, atol=1e-7)


def _np_ggx(n, v, l, rough, f0):
    """Independent float64 GGX: D G F / (4 nl nv)."""
    a = max(rough * rough, 1e-3)
    h = _unit(v + l)
    nh, nl, nv, vh = (np.sum(x * y, -1) for x, y in ((n, h), (n, l), (n, v), (v, h)))
    d = a * a / (np.pi * (nh * nh * (a * a - 1) + 1) ** 2)
    g1 = lambda c: 2 * c / (c + np.sqrt(a * a + (1 - a * a) * c * c))  # noqa: E731
    f = f0 + (1 - f0) * (1 - vh) ** 5
    out = d * g1(nv) * g1(nl) * f / (4 * nl * nv)
    return np.where((nl > 0) & (nv > 0), out, 0.0)


def _lobes(device, n, v, l, rough, p, f0):
    m = len(n)
    arrs = [wp.array(x.astype(np.float32), dtype=wp.vec3, device=device) for x in (n, v, l)]
    ggx = wp.zeros(m, dtype=float, device=device)
    bp = wp.zeros(m, dtype=float, device=device)
    wp.launch(eval_lobes, dim=m, inputs=[*arrs, rough, p, f0], outputs=[ggx, bp], device=device)
    return ggx.numpy().astype(np.float64), bp.numpy().astype(np.float64)


def test_ggx_and_blinn_phong_values(device):
    rng = np.random.default_rng(16)
    m = 300
    n = np.tile([0.0, 1.0, 0.0], (m, 1))
    v = _unit(rng.normal(size=(m, 3)) + [0, 1.5, 0])
    l = _unit(rng.normal(size=(m, 3)) + [0, 1.5, 0])
    rough = float(rng.uniform(0.2, 0.8))
    p = float(rng.uniform(5, 200))
    ggx, bp = _lobes(device, n, v, l, rough, p, 0.0204)
    ref = _np_ggx(n, v, l, rough, 0.0204)
    np.testing.assert_allclose(ggx, ref, rtol=2e-4, atol=1e-7)  # float32, exponent-5 and squares
    h = _unit(v + l)
    np.testing.assert_allclose(bp, np.maximum(np.sum(n * h, 1), 0) ** p, rtol=1e-4, atol=1e-7)  # eq. 3


def test_ggx_distribution_is_normalised(device):
    """int D(h) (n.h) dw_h = 1 over the hemisphere (projected-area normalisation)."""
    rng = np.random.default_rng(17)
    alpha = float(rng.uniform(0.1, 0.6))
    k = 20000
    theta = (np.arange(k) + 0.5) / k * (np.pi / 2)
    out = wp.zeros(k, dtype=float, device=device)
    wp.launch(eval_ggx_d, dim=k, inputs=[wp.array(np.cos(theta).astype(np.float32), dtype=float, device=device),
                                          alpha], outputs=[out], device=device)
    integral = np.sum(out.numpy() * np.cos(theta) * np.sin(theta)) * 2 * np.pi * (np.pi / 2 / k)
    assert integral == pytest.approx(1.0, abs=1e-3)  # midpoint rule on 2e4 nodes + float32


def test_specular_peak_at_mirror_direction(device):
    """Both lobes, scanned over light directions in the plane of incidence, peak at l = reflect(-v, n)."""
    rng = np.random.default_rng(18)
    theta_v = float(rng.uniform(0.2, 0.9))  # view angle from the normal [rad]
    phi = np.linspace(-np.pi / 2 + 0.01, np.pi / 2 - 0.01, 2001)  # light angle in the plane
    n = np.tile([0.0, 1.0, 0.0], (len(phi), 1))
    v = np.tile([-np.sin(theta_v), np.cos(theta_v), 0.0], (len(phi), 1))
    l = np.stack([np.sin(phi), np.cos(phi), np.zeros_like(phi)], 1)
    ggx, bp = _lobes(device, n, v, l, 0.15, 400.0, 1.0)
    step = phi[1] - phi[0]
    # the mirror direction is phi = +theta_v; the BRDF x cos peak may sit off-specular by O(alpha^2) only
    assert abs(phi[np.argmax(ggx * np.cos(phi))] - theta_v) <= 2 * step
    assert abs(phi[np.argmax(bp)] - theta_v) <= step
    assert np.max(bp) == pytest.approx(1.0, abs=1e-5)
